<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>stl_planner</name>
  <version>0.1.0</version>
  <description>Signal Temporal Logic mission planning on Catmull-Rom and rest-to-rest splines for the
    Crazyflie 2.1, with online replanning, a QP MPC tracker and a rigid-body simulator.</description>
  <maintainer email="dev@stl-planner.local">stl_planner developers</maintainer>
  <license>MIT</license>

  <!-- ROS 2 packages the nodes import (rclpy, messages, parameter types) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <!-- launch/mission.launch.py (`ros2 launch stl_planner mission.launch.py`) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- Python libraries: keys of rosdistro's rosdep/python.yaml -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- casadi (with IPOPT and OSQP): rosdistro's rosdep/python.yaml key -->
  <exec_depend>casadi-pip</exec_depend>
  <!-- pip-only, no rosdep key upstream yet: the conventional python3-NAME-pip names (PyPI rosbags,
       mcap); a rosdep source with them is needed until they are added to python.yaml -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
