# The biped (trunk, thighs, shanks, feet; compliant heel/toe contact) walking eight
# 0.5 s steps of 0.08 m on all nine muscles per leg (18 muscles, 36 FMUs). Trunk, feet and
# contact take their defaults (README "The biped"); stiff muscle springs (10x the paper's)
# and 48 V drives, as in stance_push.
name: walking
description: Biped walk, 8 steps of 0.08 m in 0.5 s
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
simulation:
  step: 0.001
  stop_time: 4.0
