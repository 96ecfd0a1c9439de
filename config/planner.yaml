# ROS 2 parameter file for planner_node (ros2 run stl_planner planner_node --ros-args --params-file ...)
planner_node:
  ros__parameters:
    robot_name: cf1
    world_frame: world
    mission: many_target_2d         # a mission file path, or the name of one in config/missions
    spline: catmull_rom             # or rest_to_rest
    mode: robust                    # or boolean
    timing: ""                      # free or centripetal; "": the mission's planner.timing hint, else free
    N: 0                            # control points; 0: the mission's planner.N hint, else automatic
    k: 0.0                          # log-sum-exp sharpness; 0: the mission's planner.k hint, else 50
    gamma: 0.0                      # Catmull-Rom time scale (4.2); 0: the mission's planner.gamma hint, else from its limits
    replan_period_s: 0.2
    solve_deadline_s: 0.1           # a replan slower than this is dropped, never published; IPOPT's max_wall_time
    altitude_2d: 0.5                # 2D missions fly at this height
    safety_margin: 0.0              # extra clearance demanded from always-avoid hulls [m]
    deadline_margin_s: 2.0          # plan to meet 'eventually' deadlines this early (tracking lag)
    sample_period_s: 0.02           # reference_trajectory point spacing
    clock_timeout_s: 1.0            # use_sim_time: report a /clock stopped this long (wall) as an ERROR
    odometry_margin_m: 1.0          # odometry further than this outside the workspace is rejected
    resume_wait_s: 1.0              # before the first plan, wait this long for a recorded start of the same mission (restarts)
