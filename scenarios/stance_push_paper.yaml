# The paper's own values under its 100 N push (fig. 7): K = 3000 N/m and 24 V drives. The push
# needs about twice the muscle's length of spring stretch and more force than the drives can
# give: the leg falls, the hip goes through the floor, and the run says so in its health
# warnings (exit 0, or 3 with `cosim run --strict`). `stance_push.yaml` is the variant that holds.
name: stance_push_paper
description: Paper stance leg, paper values (K = 3000 N/m, 24 V), 100 N push at 0.3 s; fails physically
leg: stance
muscle:
  K: 3000         # N/m (paper)
motor:
  V_max: 24       # V (paper's supply)
external_forces:
  - force: [100.0, 0.0]   # N
    at: hip
    start: 0.3            # s
simulation:
  step: 0.001
  stop_time: 1.0
