# ROS 2 parameter file for mpc_tracker's mpc_node (ros2 run stl_planner mpc_node --ros-args --params-file ...)
mpc_node:
  ros__parameters:
    robot_name: cf1
    world_frame: world
    rate_hz: 50.0                   # timer rate (follows /clock with use_sim_time)
    run_on_odometry: false          # true: one tick per odometry message (simulator lockstep)
    dt: 0.02                        # s, ZOH discretisation of the double integrator (2.30)
    horizon_steps: 100              # 2 s
    q_position: 10.0
    q_velocity: 1.0
    r_input: 0.5                    # on u - a_ref (the plan's feed-forward)
    r_rate: 2.0                     # on u_k - u_{k-1}
    terminal_weight: 10.0
    solver: osqp                    # any CasADi conic plugin; see README for the measured alternatives
    # (5.7)-(5.8); a mission file's limits take precedence when the planner sends them
    workspace_min: [-1.5, -1.5, 0.0]
    workspace_max: [1.5, 1.5, 2.0]
    max_velocity: [0.5, 0.5, 0.5]
    max_acceleration: [0.25, 0.25, 0.25]
    mass: 0.034                     # kg, as the simulator (Crazyswarm2's value with mocap deck)
    max_angle_deg: 20.0
    thrust_trim: 0.0                # PWM added to the model's hover thrust
    tilt_compensation: true
    command_lookahead_s: 0.0        # send the input planned this far ahead (delay compensation)
    yaw_gain: 2.0                   # yaw-rate [deg/s] per deg of yaw error, yaw reference 0
    odom_timeout_s: 0.25
    reference_timeout_s: 1.0        # hold position once the reference ended this long ago
    max_replay_ticks: 10            # solver failure: replay the previous solution this many ticks
    path_every_ticks: 5             # publish the predicted path every 5th tick (10 Hz)
    mission: ""                     # a mission file (or shipped name): its workspace and limits win
