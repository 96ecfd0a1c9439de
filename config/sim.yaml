# sim_node's parameter file (ros2 run stl_planner sim_node --ros-args --params-file ...; the launch
# file passes the installed one). It holds only what this configuration sets differently from the
# node's defaults: the defaults live in one place, PARAMETERS in crazyflie_sim/sim_node.py, and
# `ros2 param describe /sim_node <name>` (or `sim_node --help`) shows each one with its range and
# whether it can change while running. test/test_parameters.py refuses a key here that the node
# does not declare, a bad value, or one equal to the default.
sim_node:
  ros__parameters:
    initial_position: [-1.5, -1.5, 0.5]   # the start of the shipped many_target missions, in the air
    start_hovering: true                  # (default: resting on the ground, thrust locked)
    # Disturbances, all off by default and seeded (`seed`): uncomment to fly against them, or
    # pass them as `stl-mission MISSION --sim-param wind=[0.3,0,0] --sim-param seed=3`.
    # wind: [0.3, 0.0, 0.0]        # constant wind, world frame [m/s]
    # gust_rms: 0.2                # first-order Gauss-Markov gusts per axis [m/s]
    # gust_time_constant: 2.0      # [s]
    # motor_thrust_std: 0.03       # each motor's thrust factor drawn once around 1
    # payload_mass: 0.005          # [kg] the controller is not told about
    # pose_position_std: 0.002     # noise on the published position [m]
    # pose_latency: 0.02           # delay of pose and odometry [s]
    # seed: 3
