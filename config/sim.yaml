# ROS 2 parameter file for crazyflie_sim's sim_node (ros2 run stl_planner sim_node --ros-args --params-file ...)
sim_node:
  ros__parameters:
    robot_name: cf1                 # topics /cf1/cmd_vel_legacy, /cf1/pose, /cf1/odom
    world_frame: world
    initial_position: [-1.5, -1.5, 0.5]
    start_hovering: true            # false: resting on the ground at initial_position (z = 0)
    physics_rate_hz: 1000.0         # >= 500; a whole multiple of the 500 Hz onboard controller
    publish_rate_hz: 100.0          # pose/odom in real-time mode (lockstep: once per control period)
    real_time_factor: 1.0
    lockstep: false
    control_period_s: 0.02          # lockstep: simulated time per received command
    lockstep_timeout_s: 0.5         # lockstep: wall time after which time advances without a command
    wait_for_first_command: true    # time stands still until the first setpoint
    position_noise: 0.0             # m, std (off by default)
    velocity_noise: 0.0             # m/s, std
    seed: 0
    motor_time_constant: 0.015      # s, first-order rpm lag (0: none)
    linear_drag: 0.0                # N per m/s
