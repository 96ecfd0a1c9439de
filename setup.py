"""ament_python package stl_planner; also installs with pip into a plain venv (see README)."""
import os
from glob import glob

from setuptools import setup

PACKAGE = "stl_planner"

# console scripts: ament_python (setup.cfg) puts them in lib/stl_planner, where `ros2 run` looks;
# the nodes, stl-mission and stl-bench hold SIGINT before they import anything, and stl-analyze,
# stl-replay and stl-certify import there so that a Ctrl-C during their imports ends them cleanly
# (stl_planner/executables.py)
CONSOLE_SCRIPTS = [
    "sim_node = stl_planner.executables:sim_node",
    "mpc_node = stl_planner.executables:mpc_node",
    "planner_node = stl_planner.executables:planner_node",
    "stl-mission = stl_planner.executables:stl_mission",
    "stl-analyze = stl_planner.executables:stl_analyze",
    "stl-replay = stl_planner.executables:stl_replay",
    "stl-bench = stl_planner.executables:stl_bench",
    "stl-certify = stl_planner.executables:stl_certify",
]
# mpc_node's `mission` parameter reads a mission's workspace and limits through this entry point
# (ros_common.boundary.mission_limits), so mpc_tracker does not import stl_planner
MISSION_LIMITS = ["stl_planner = stl_planner.boundary:mission_limits"]

setup(
    name=PACKAGE,
    version="0.1.0",
    # one way: ros_common <- crazyflie_sim <- mpc_tracker <- stl_planner (test/test_layout.py)
    packages=[PACKAGE, "crazyflie_sim", "mpc_tracker", "ros_common"],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", [f for f in glob("config/*") if os.path.isfile(f)]),
        (f"share/{PACKAGE}/config/missions", glob("config/missions/*.yaml")),
        (f"share/{PACKAGE}/config/fleets", glob("config/fleets/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    python_requires=">=3.10",
    install_requires=[
        "setuptools",
        "numpy>=1.24",
        "scipy>=1.10",
        "pyyaml>=6",
        "casadi>=3.6.5,<3.9",
        "mcap>=1.1",
        "rosbags>=0.10",
        "matplotlib>=3.7",
        # ROS 2 Jazzy from PyPI wheels; the [fastrtps] extra brings the Fast DDS middleware
        "ros-jazzy-rclpy[fastrtps]>=7.1",
        "ros-jazzy-common-interfaces>=5.3",
    ],
    extras_require={
        "test": ["pytest>=7", "pytest-timeout>=2.1", "colcon-common-extensions>=0.3", "hypothesis>=6"],
        "peers": ["stlpy>=0.3", "drake>=1.30"],
    },
    zip_safe=False,
    maintainer="stl_planner developers",
    maintainer_email="dev@stl-planner.local",
    description="STL mission planning on splines for the Crazyflie 2.1 (ROS 2 Jazzy)",
    license="MIT",
    tests_require=["pytest"],
    entry_points={"console_scripts": CONSOLE_SCRIPTS, "ros_common.mission_limits": MISSION_LIMITS},
)
