# Random search over push size, push start and muscle stiffness: 12 draws, reproducible by
# seed. Continuous ranges ({start, stop} without num/step) are drawn uniformly.
name: stance_push_random
base: ../stance_push.yaml
axes:
  external_forces.0.force: [[50.0, 0.0], [100.0, 0.0], [150.0, 0.0]]   # N
  external_forces.0.start: {start: 0.1, stop: 0.2}                      # s, continuous
  muscle.K: {start: 20000, stop: 40000, step: 5000}                     # N/m, one of 5
  simulation.stop_time: [0.4]                                           # s
mode: random
samples: 12
seed: 1
metrics: [peak_hip_deviation_m, peak_muscle_force_N, energy_J]
