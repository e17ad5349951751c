# The paper's stance leg (legon, figs. 5, 6, 8-10): hip moved forward 0.1 m in 1 s,
# muscles e2, f2, e4, f4, e5 with the paper's K = 3000 N/m and motor gains, no push.
name: stance
description: Paper stance leg, no external force
leg: stance
distribution: qp
simulation:
  step: 0.001
  stop_time: 1.0
  algorithm: jacobi
