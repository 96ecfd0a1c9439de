"""Messages more than one node builds."""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from .stamps import to_time


def poses_msg(stamp: float, frame: str, times, positions) -> Path:
    """A nav_msgs/Path of `positions` (K, 3) stamped at ROS `times` (K,) [s]."""
    msg = Path()
    msg.header.stamp, msg.header.frame_id = to_time(stamp), frame
    for t, q in zip(times, positions):
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = to_time(float(t)), frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, q)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg
