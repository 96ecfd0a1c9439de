"""A fleet: the three nodes of every vehicle in its own namespace, one /clock for all of them.

    ros2 launch stl_planner fleet.launch.py [fleet:=three_many_target] [lockstep:=true|false] \
        [use_sim_time:=true|false]

fleet (default three_many_target): a fleet file (stl_planner/fleet.py: namespace, mission and
start of every vehicle, separation_m), a path or the name of one in share/stl_planner/config/
fleets. Per vehicle, in namespace /<ns>: sim_node (sim.yaml, starting at the vehicle's start; 2D
missions at planner.yaml's altitude_2d), mpc_node (mpc.yaml, the vehicle's mission) and
planner_node (planner.yaml, the vehicle's mission, `peers` the other namespaces, the fleet's
`separation_m`), as mission.launch.py starts them for one vehicle. No sim_node publishes /clock:
each one's is remapped to /<ns>/sim_clock, and fleet_clock (python -m stl_planner.fleet)
publishes /clock as the earliest of them; it also lets the MPCs' commands through to the
simulators (/<ns>/fleet/cmd_vel_legacy) only once every vehicle has sent its own: in lockstep
every round, so all of them advance together; in real time the first round, so the simulators'
clocks start together however far apart the nodes came up. In lockstep each sim_node also hears
its MPC's own commands (sim_node's lockstep_barrier), so that it does not advance on its
timeout while the barrier waits for another vehicle. lockstep and use_sim_time as in
mission.launch.py.
"""
import os
import sys

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "stl_planner"


def file_parameters(path: str) -> dict:
    """The ros__parameters of a parameter file holding one node's entry (config/*.yaml)."""
    with open(path) as f:
        (entry,) = yaml.safe_load(f).values()
    return entry["ros__parameters"]


def fleet_nodes(context):
    from stl_planner.fleet import load_fleet, sim_remappings
    from stl_planner.mission_runner import world_start
    from stl_planner.planner_node import PARAMETERS as PLANNER

    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    name = LaunchConfiguration("fleet").perform(context)
    lockstep = LaunchConfiguration("lockstep").perform(context) == "true"
    use_sim_time = LaunchConfiguration("use_sim_time").perform(context) == "true"
    path = name if os.path.exists(name) or name.endswith((".yaml", ".yml")) \
        else os.path.join(config, "fleets", f"{name}.yaml")
    files = {n: file_parameters(os.path.join(config, f"{n}.yaml")) for n in ("sim", "mpc", "planner")}
    altitude = files["planner"].get("altitude_2d", PLANNER["altitude_2d"].default)
    fleet = load_fleet(path, altitude)          # a bad file: the launch stops with the reason
    actions = []
    for v in fleet.vehicles:
        ns = v.namespace
        remaps = sim_remappings(ns)
        mission = str(v.mission_path)
        peers = ",".join(p for p in fleet.namespaces if p != ns)
        for executable, overrides, remappings in (
                ("sim_node", {"lockstep": lockstep, "lockstep_barrier": lockstep,
                              "initial_position": world_start(v.mission.start, altitude)}, remaps),
                ("mpc_node", {"use_sim_time": use_sim_time, "run_on_odometry": lockstep, "mission": mission}, []),
                ("planner_node", {"use_sim_time": use_sim_time, "mission": mission, "peers": peers,
                                  "separation_m": fleet.separation_m}, [])):
            # the file's values as a dict (see mission.launch.py: keyed by the node's full name)
            actions.append(Node(package=PACKAGE, executable=executable, name=executable, namespace=ns,
                                parameters=[files[executable.removesuffix("_node")], overrides],
                                remappings=remappings, output="screen"))
    actions.append(ExecuteProcess(
        cmd=[sys.executable, "-m", "stl_planner.fleet", "--ros-args", "-r", "__node:=fleet_clock",
             "-p", f"namespaces:={','.join(fleet.namespaces)}", "-p", f"lockstep:={str(lockstep).lower()}"],
        name="fleet_clock", output="screen"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("fleet", default_value="three_many_target",
                              description="fleet file, or the name of one in share/stl_planner/config/fleets"),
        DeclareLaunchArgument("lockstep", default_value="true", choices=["true", "false"],
                              description="true: the simulators advance together, one control period per "
                                          "round of commands; false: real time"),
        DeclareLaunchArgument("use_sim_time", default_value="true", choices=["true", "false"],
                              description="planner_node and mpc_node follow /clock (fleet_clock's), in "
                                          "both time modes, as in mission.launch.py"),
        OpaqueFunction(function=fleet_nodes),
    ])
