# The paper's stance leg under its 100 N push at 0.3 s (as ../stance_push.yaml: K = 30000
# N/m, 48 V), actuated by muscles; the three files differ only in `actuation`.
name: stance_push_muscles
description: Stance leg, 100 N push at 0.3 s, actuation muscles
leg: stance
actuation: muscles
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
