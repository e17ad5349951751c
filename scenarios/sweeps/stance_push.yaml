# The stance leg under a forward push of growing size, with three muscle stiffnesses:
# 3 x 3 = 9 runs of 0.3 s (push from 0.1 s). `cosim sweep scenarios/sweeps/stance_push.yaml`
name: stance_push
description: Peak hip deviation, muscle force and energy against push size and muscle stiffness
base: ../stance_push.yaml
axes:
  external_forces.0.force: [[50.0, 0.0], [100.0, 0.0], [150.0, 0.0]]   # N
  muscle.K: {start: 20000, stop: 40000, num: 3}                           # N/m
  external_forces.0.start: [0.1]                                          # s
  simulation.stop_time: [0.3]                                             # s
mode: grid
