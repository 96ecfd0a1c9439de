"""What the package's three ROS shells share, and nothing else: typed parameters with descriptors
(`params`), starting, spinning and ending a node (`node`), stamps (`stamps`) and the ROS-free
input checks the nodes of every package need (`boundary`).

Dependencies point one way: crazyflie_sim imports only ros_common; mpc_tracker imports
crazyflie_sim (the vehicle's parameters) and ros_common; stl_planner may import all three.
ros_common imports none of them (test/test_layout.py checks it).
"""
