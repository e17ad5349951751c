# The paper's F_ex = 100 N push on the hip from t = 0.3 s (fig. 7), compensated by the
# controller through -J^T F (eq. 12). With the paper's K = 3000 N/m the push needs
# ~0.2 m of spring stretch, twice the muscle length, and the 24 V drives saturate: the
# leg falls. Here the muscle springs are 10x stiffer and the supply is 48 V, so it holds.
name: stance_push
description: Paper stance leg with a 100 N forward push on the hip at 0.3 s
leg: stance
muscle:
  K: 30000        # N/m (paper: 3000)
motor:
  V_max: 48       # V (default 24)
external_forces:
  - force: [100.0, 0.0]   # N
    at: hip
    start: 0.3            # s
simulation:
  step: 0.001
  stop_time: 1.0
