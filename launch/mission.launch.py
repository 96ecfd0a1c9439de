"""The three nodes of a mission, with the parameter files of the installed share folder.

    ros2 launch stl_planner mission.launch.py [mission:=many_target_3d] [namespace:=...] \
        [lockstep:=true|false] [use_sim_time:=true|false]

What the README's three `ros2 run` lines do, from any folder: sim_node, mpc_node and planner_node
with share/stl_planner/config/{sim,mpc,planner}.yaml, and on top of them

- mission (default many_target_2d): the `mission` parameter of planner_node and of mpc_node (the
  MPC takes its workspace and limits from it), a file path or a name in config/missions;
- lockstep (default true): sim_node advances one control period per command (`lockstep`), the MPC
  ticks once per odometry message (`run_on_odometry`); false: the simulator runs in real time
  (`real_time_factor`, default 1.0, settable while running) and the MPC on its own timer;
- use_sim_time (default true): planner_node and mpc_node follow sim_node's /clock, in both time
  modes (sim_node stamps pose and odometry with its own time; with the nodes on the wall clock a
  real-time flight was violated);
- namespace (default empty): the namespace of the three nodes. Empty gives the node names
  /sim_node, /mpc_node, /planner_node and the topics of the README (/cf1/...).
"""
import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "stl_planner"


def file_parameters(path: str) -> dict:
    """The ros__parameters of a parameter file holding one node's entry (config/*.yaml)."""
    with open(path) as f:
        (entry,) = yaml.safe_load(f).values()
    return entry["ros__parameters"]


def generate_launch_description():
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    mission = LaunchConfiguration("mission")
    namespace = LaunchConfiguration("namespace")
    lockstep = ParameterValue(LaunchConfiguration("lockstep"), value_type=bool)
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    mission_name = ParameterValue(mission, value_type=str)

    def node(executable, overrides):
        # the node's file first, the launch arguments over it; the file's values are passed as a
        # dict, which launch_ros keys by the node's full name: the file's own key (`sim_node:`)
        # would not match the node in a namespace (/cf2/sim_node) and be ignored there
        return Node(package=PACKAGE, executable=executable, name=executable, namespace=namespace,
                    parameters=[file_parameters(os.path.join(config, f"{executable.removesuffix('_node')}.yaml")),
                                overrides],
                    output="screen")

    return LaunchDescription([
        DeclareLaunchArgument("mission", default_value="many_target_2d",
                              description="mission file, or the name of one in share/stl_planner/"
                                          "config/missions (planner_node and mpc_node)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the three nodes (empty: /sim_node, ...)"),
        DeclareLaunchArgument("lockstep", default_value="true", choices=["true", "false"],
                              description="true: the simulator advances one control period per "
                                          "command and the MPC ticks on odometry; false: real time"),
        DeclareLaunchArgument("use_sim_time", default_value="true", choices=["true", "false"],
                              description="planner_node and mpc_node follow the simulator's /clock "
                                          "(in both time modes: its pose and odometry carry its "
                                          "time; false only where they carry wall time)"),
        node("sim_node", {"lockstep": lockstep}),
        node("mpc_node", {"use_sim_time": use_sim_time, "run_on_odometry": lockstep,
                          "mission": mission_name}),
        node("planner_node", {"use_sim_time": use_sim_time, "mission": mission_name}),
    ])
