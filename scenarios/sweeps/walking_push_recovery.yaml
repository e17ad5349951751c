# Push recovery of the biped walk (walking_push.yaml): the unannounced forward push on the
# hip in the fourth step's single support (1.6-1.7 s, 20 ms ramps) from 20 N to 55 N, under
# four foot-placement strategies (README "Push recovery"): 8 x 4 = 32 runs of 4 s, under
# two minutes on two workers.
#   {}                           the defaults: swing foot placed in the world (world_footholds),
#                                any contact from 80 % of the swing is a touchdown, footholds
#                                on the plan (capture_gain 0)
#   {capture_gain: 1}            the same with capture-point stepping
#   world_footholds false, ...   the controller before: the swing leg steered from the planned
#                                hip, touchdown only on 20 N (or once due), with and without
#                                capture-point stepping
# A run has recovered when its trunk stayed within 0.1 rad of upright (max/min:leg.pitch) and
# its hip ended within 20 mm of the plan (recovery_time_20mm_s finite); the unpushed walk's
# hip strays up to 15 mm, so the 10 mm of recovery_time_s is no criterion here.
# `cosim sweep scenarios/sweeps/walking_push_recovery.yaml -o out/walking_push_recovery`
name: walking_push_recovery
description: Biped walk under forward pushes of 20-55 N, four foot-placement strategies
base: ../walking_push.yaml
axes:
  external_forces.0.force: [[20.0, 0.0], [25.0, 0.0], [30.0, 0.0], [35.0, 0.0], [40.0, 0.0], [45.0, 0.0],
                            [50.0, 0.0], [55.0, 0.0]]   # N
  walking_control:
    - {}
    - {capture_gain: 1.0}
    - {world_footholds: false, touchdown_progress: 1.0, capture_gain: 1.0}
    - {world_footholds: false, touchdown_progress: 1.0, capture_gain: 0.0}
mode: grid
metrics: [peak_hip_deviation_m, recovery_time_20mm_s, peak_current_A, "max:leg.pitch", "min:leg.pitch",
          "min:leg.lowest_z", "final:leg.hip_deviation", "final:leg.hip_x"]
