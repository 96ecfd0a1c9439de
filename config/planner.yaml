# ROS 2 parameter file for planner_node (ros2 run stl_planner planner_node --ros-args --params-file ...)
planner_node:
  ros__parameters:
    robot_name: cf1
    world_frame: world
    mission: many_target_2d         # a mission file path, or the name of one in config/missions
    spline: catmull_rom             # or rest_to_rest
    mode: robust                    # or boolean
    N: 0                            # control points; 0: the mission's planner.N hint, else 8
    k: 50.0                         # log-sum-exp sharpness
    gamma: 0.0                      # Catmull-Rom time scale (4.2); 0: from the mission's limits
    replan_period_s: 0.2
    solve_deadline_s: 0.1           # a replan slower than this is dropped, never published
    altitude_2d: 0.5                # 2D missions fly at this height
    safety_margin: 0.0              # extra clearance demanded from always-avoid hulls [m]
    deadline_margin_s: 2.0          # plan to meet 'eventually' deadlines this early (tracking lag)
    sample_period_s: 0.02           # reference_trajectory point spacing
