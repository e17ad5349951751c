# The three actuations under a growing forward push (the paper's stance leg, push at 0.3 s,
# K = 30000 N/m, 48 V): 3 x 5 = 15 runs of 1 s.
# `cosim actuations scenarios/sweeps/actuation_push.yaml -o results/actuation` writes the
# comparison table and figure.
name: actuation_push
description: Muscles, monoarticular muscles and one motor per joint under the same pushes
base: ../actuation/stance_push_muscles.yaml
axes:
  actuation: [muscles, monoarticular, conventional]
  external_forces.0.force: [[25.0, 0.0], [50.0, 0.0], [75.0, 0.0], [100.0, 0.0], [125.0, 0.0]]   # N
mode: grid
