"""Messages more than one node builds."""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from .stamps import time_parts


def poses_msg(stamp: float, frame: str, times, positions, reuse: Path | None = None) -> Path:
    """A nav_msgs/Path of `positions` (K, 3) stamped at ROS `times` (K,) [s]. Each pose's fields
    are set on the objects its message was made with (no second Time per pose): a Path is built
    for every plan and every 5th MPC tick. `reuse`: a Path made here before, refilled in place
    when it holds K poses (the MPC's, the same size every time; publish() has copied it out)."""
    times, positions = np.asarray(times, float).tolist(), np.asarray(positions, float).tolist()
    if reuse is not None and len(reuse.poses) == len(times):
        msg, poses = reuse, reuse.poses
    else:
        msg, poses = Path(), [PoseStamped() for _ in times]
        for pose in poses:
            pose.pose.orientation.w = 1.0
    msg.header.stamp.sec, msg.header.stamp.nanosec = time_parts(stamp)
    msg.header.frame_id = frame
    for pose, t, (x, y, z) in zip(poses, times, positions):
        header = pose.header
        header.stamp.sec, header.stamp.nanosec = time_parts(t)
        header.frame_id = frame
        position = pose.pose.position
        position.x, position.y, position.z = x, y, z
    if msg is not reuse:
        msg.poses = poses
    return msg
