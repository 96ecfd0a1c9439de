"""Where a vehicle's topics live (no rclpy: stl-analyze reads bags by these names without ROS)."""
from __future__ import annotations

# the vehicle of the default configuration (topics /cf1/...): every node's robot_name default
DEFAULT_ROBOT_NAME = "cf1"
DEFAULT_WORLD_FRAME = "world"


def robot_scope(node, robot_name: str) -> tuple[str, str]:
    """(the vehicle's name, the prefix of its topics), relative to the node's namespace.

    In the root namespace the topics are `<robot_name>/...` (the default cf1: /cf1/pose, as
    always). In another namespace with robot_name at its default the topics are the namespace's
    own (`__ns:=/cf2`: /cf2/pose) and the vehicle is named after the namespace's last part (cf2:
    odometry child_frame_id, diagnostics names); a robot_name set to anything else is a
    sub-namespace there (`__ns:=/swarm -p robot_name:=cf3`: /swarm/cf3/pose). The names stay
    relative, so `-r pose:=...` style remapping applies; /clock and /diagnostics are absolute."""
    namespace = node.get_namespace()
    if namespace != "/" and robot_name == DEFAULT_ROBOT_NAME:
        return namespace.rstrip("/").rsplit("/", 1)[-1], ""
    return robot_name, f"{robot_name}/"
