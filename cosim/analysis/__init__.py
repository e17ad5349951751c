"""Capacity and stiffness analyses of the leg (plain numpy/scipy, no FMPy): end-point
force polytopes (the paper's fig. 3), end-point stiffness, their figures at any posture or
along a recorded run. Depends on `cosim.leg` only."""
