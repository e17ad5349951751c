# The biped walk of walking.yaml with an unannounced 25 N forward push on the hip during the
# fourth step's single support (1.6 s to 1.7 s, 20 ms ramps). The stance foot cannot hold
# it: the predicted centre of pressure reaches the toe margin (the controller cuts the hip's
# deceleration there, `cop_limited`), and the swing foot still lands on its foothold in the
# world (README "Push recovery").
name: walking_push
description: Biped walk, 8 steps of 0.08 m, 25 N push from 1.6 s to 1.7 s, held at the toe
leg: walking
muscle:
  K: 30000
motor:
  V_max: 48
gait:
  step_length: 0.08
  hip_height: 0.39
  step_period: 0.5
  n_steps: 8
external_forces:
  - force: [25.0, 0.0]
    start: 1.6
    end: 1.7
    ramp: 0.02
    compensated: false
simulation:
  step: 0.001
  stop_time: 4.0
