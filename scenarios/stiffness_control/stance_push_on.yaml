# Stiffness control under an unknown push (the paper's future work): the stance leg with
# progressive muscle springs (K = 30000 N/m, K3 = 1e9 N/m^3: 11x stiffer at 1 cm of
# stretch), 48 V, and a 100 N forward push on the hip from 0.3 to 0.6 s that the controller
# is not told about (compensated: false). The push is estimated from the residual of the
# leg's equations of motion and the pairs that resist it co-contract (gain 1; the twin file
# differs only in the gain: up to 600 N). Cable
# references are taken about the planned posture in both, so the muscles' stiffness acts.
name: stance_push_stiffness_on
description: Stance leg, unknown 100 N push 0.3-0.6 s, stiffness control on
leg: stance
muscle:
  K: 30000        # N/m
  K3: 1.0e9       # N/m^3
motor:
  V_max: 48       # V
external_forces:
  - force: [100.0, 0.0]   # N
    at: hip
    start: 0.3            # s
    end: 0.6              # s
    compensated: false
stiffness_control:
  gain: 1        # pretension per newton of pair force the push's joint torque needs
  max_pretension: 600.0   # N
  rise_time: 0.005        # s
  fall_time: 0.1          # s
simulation:
  step: 0.001
  stop_time: 1.0
