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
    # seeded disturbances (crazyflie_sim/disturbances.py), all off; `seed` makes a disturbed run repeat
    wind: [0.0, 0.0, 0.0]           # m/s, constant, world frame
    gust_rms: 0.0                   # m/s per axis, first-order Gauss-Markov gusts
    gust_time_constant: 1.0         # s
    wind_drag_coefficient: 0.00746  # N s/m (Foerster 2015's drag factor at hover rotor speed)
    motor_thrust_std: 0.0           # per-motor thrust factor drawn once from N(1, std)
    motor_thrust_factors: [1.0, 1.0, 1.0, 1.0]   # explicit M1..M4 (all 1: none)
    payload_mass: 0.0               # kg the controller is not told about
    payload_offset: 0.0             # m below the centre of mass
    pose_position_std: 0.0          # m, noise on the published position
    pose_velocity_std: 0.0          # m/s
    pose_yaw_std: 0.0               # rad
    pose_latency: 0.0               # s, delay of pose and odometry
