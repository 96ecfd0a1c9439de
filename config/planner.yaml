# planner_node's parameter file (ros2 run stl_planner planner_node --ros-args --params-file ...;
# the launch file passes the installed one). It holds only what this configuration sets
# differently from the node's defaults, which live in one place: PARAMETERS in
# stl_planner/planner_node.py. `ros2 param describe /planner_node <name>` (or `planner_node
# --help`) shows each parameter with its range and whether it can change while running
# (`mission` can: `ros2 param set /planner_node mission many_target_3d` switches missions).
# Add an override below as `name: value`; test/test_parameters.py refuses a key the node does not
# declare, a bad value, or one equal to the default.
planner_node:
  ros__parameters: {}
