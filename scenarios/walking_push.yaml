# Two legs walking four 0.5 s steps of 0.1 m, all nine muscles per leg, with a 20 N
# forward push on the hip during the third step (ramped over 20 ms, compensated).
# Stiff muscle springs (10x the paper's) and 48 V drives, as in stance_push.
name: walking_push
description: Two-leg walk, 4 steps, 20 N push from 1.1 s to 1.3 s
leg: walking
muscle:
  K: 30000
motor:
  V_max: 48
gait:
  step_length: 0.1
  step_period: 0.5
  n_steps: 4
external_forces:
  - force: [20.0, 0.0]
    start: 1.1
    end: 1.3
    ramp: 0.02
simulation:
  step: 0.001
  stop_time: 2.0
