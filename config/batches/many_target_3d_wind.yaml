# stl-mission --batch config/batches/many_target_3d_wind.yaml --jobs 2 [--report FILE]
# Many-Target 3D (config/missions/many_target_3d.yaml) against the simulator's seeded
# disturbances (sim_node parameters: `sim_node --help`): how often is it still satisfied?
# Undisturbed first; then five seeds of a moderate disturbance (a 0.6 m/s wind along +x with
# 0.3 m/s RMS gusts of 1 s correlation, motor thrust factors drawn with 5 % spread, 3 mm of noise
# on the published position) and five of a harsh one (1 m/s, 0.5 m/s gusts, 10 % motor spread).
# Lockstep waits for every replan anyway; a solve deadline of 1 s (not 0.1 s) keeps the verdicts
# those of the disturbances, not of how loaded the machine is while two runs share its cores.
- mission: many_target_3d
  planner_param: {solve_deadline_s: 1.0}
- mission: many_target_3d
  sim_param: {wind: [0.6, 0.0, 0.0], gust_rms: 0.3, gust_time_constant: 1.0, motor_thrust_std: 0.05,
              pose_position_std: 0.003}
  planner_param: {solve_deadline_s: 1.0}
  seeds: [1, 2, 3, 4, 5]
- mission: many_target_3d
  sim_param: {wind: [1.0, 0.0, 0.0], gust_rms: 0.5, gust_time_constant: 1.0, motor_thrust_std: 0.1,
              pose_position_std: 0.003}
  planner_param: {solve_deadline_s: 1.0}
  seeds: [1, 2, 3, 4, 5]
