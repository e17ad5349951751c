# Stance leg with 20 N of pretension on the knee (2) and ankle (4) pairs: the joint
# torques are unchanged, but both cables of each pair stay taut (no slack), which is
# what makes the paper's gains track. With linear springs the joint stiffness does not
# change (see notes); set muscle.K3 > 0 for a progressive spring.
name: co_contraction
description: Stance leg with 20 N co-contraction of pairs 2 and 4
leg: stance
co_contraction: [0.0, 20.0, 0.0, 20.0]   # N, pairs 1..4
simulation:
  step: 0.001
  stop_time: 1.0
