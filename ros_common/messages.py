"""Messages more than one node builds."""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from .stamps import time_parts, to_time


def poses_msg(stamp: float, frame: str, times, positions) -> Path:
    """A nav_msgs/Path of `positions` (K, 3) stamped at ROS `times` (K,) [s]. Each pose's fields
    are set on the objects its message was made with (no second Time per pose): a Path is built
    for every plan and every 5th MPC tick."""
    msg = Path()
    msg.header.stamp, msg.header.frame_id = to_time(stamp), frame
    poses = []
    for t, (x, y, z) in zip(np.asarray(times, float).tolist(), np.asarray(positions, float).tolist()):
        pose = PoseStamped()
        header = pose.header
        header.stamp.sec, header.stamp.nanosec = time_parts(t)
        header.frame_id = frame
        position = pose.pose.position
        position.x, position.y, position.z = x, y, z
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg
