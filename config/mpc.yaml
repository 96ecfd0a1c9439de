# mpc_node's parameter file (ros2 run stl_planner mpc_node --ros-args --params-file ...; the launch
# file passes the installed one). It holds only what this configuration sets differently from the
# node's defaults, which live in one place: PARAMETERS in mpc_tracker/mpc_node.py (taking the
# MPC's and tracker's own defaults). `ros2 param describe /mpc_node <name>` (or `mpc_node --help`)
# shows each parameter with its range and whether it can change while running (the QP weights
# q_position, q_velocity, r_input, r_rate, terminal_weight can: the next solve uses them).
# Add an override below as `name: value`; test/test_parameters.py refuses a key the node does not
# declare, a bad value, or one equal to the default.
mpc_node:
  ros__parameters: {}
