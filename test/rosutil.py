"""Helpers for tests that spin real rclpy nodes: an isolated context and a background executor."""
from __future__ import annotations

import contextlib
import os
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

# localhost-only discovery; every test process gets a ROS domain of its own (0-232)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def domain_id() -> int:
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return (base + os.getpid()) % 200 + 20


@contextlib.contextmanager
def ros_context():
    """An rclpy context of this test's own ROS domain, shut down on the way out."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


class Spinner:
    """rclpy context + SingleThreadedExecutor spinning in a thread; use as a context manager."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id())
        self.executor = SingleThreadedExecutor(context=self.context)
        self._stop = threading.Event()
        self._spinning = threading.Lock()    # held while a callback may run
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            with self._spinning:
                self.executor.spin_once(timeout_sec=0.01)

    def add(self, node):
        self.executor.add_node(node)
        return node

    def destroy(self, node):
        """Take a node out and destroy it between two callbacks (a node destroyed while one of
        its callbacks runs makes that callback fail, and the executor's next wait with it)."""
        with self._spinning:
            self.executor.remove_node(node)
            node.destroy_node()

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5)
        for node in list(self.executor.get_nodes()):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.002)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def straight_reference(stamp, start, end, duration=4.0, transforms=True):
    """A trajectory_msgs/MultiDOFJointTrajectory from start to end at constant speed, 20 ms points
    (what the planner publishes, in shape); transforms=False leaves the points without poses."""
    import numpy as np
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    msg = MultiDOFJointTrajectory()
    msg.header.stamp, msg.header.frame_id = stamp, "world"
    start, end = np.asarray(start, float), np.asarray(end, float)
    for t in np.arange(0.0, duration + 1e-9, 0.02):
        s = min(t / duration, 1.0)
        pt = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = map(float, start + s * (end - start))
        tf.rotation.w = 1.0
        vel = Twist()
        vel.linear.x, vel.linear.y, vel.linear.z = map(float, (end - start) / duration)
        pt.transforms = [tf] if transforms else []
        pt.velocities, pt.accelerations = [vel], [Twist()]
        pt.time_from_start = Duration(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
        msg.points.append(pt)
    return msg


def odometry_msg(stamp, xyz):
    """A nav_msgs/Odometry in `world` for vehicle cf1 at position xyz, level, at rest."""
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id, msg.child_frame_id = "world", "cf1"
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = map(float, xyz)
    msg.pose.pose.orientation.w = 1.0
    return msg


def interrupt_after_mpc_ticks(monkeypatch, ticks: int):
    """SIGINT to this process right after the MPC's `ticks`-th control tick: an interrupt at a
    chosen moment of a run, never at a lucky one."""
    import signal

    from mpc_tracker.tracker import Tracker

    tick, calls = Tracker.tick, [0]

    def tick_then_interrupt(self, *args, **kwargs):
        result = tick(self, *args, **kwargs)
        calls[0] += 1
        if calls[0] == ticks:
            signal.raise_signal(signal.SIGINT)
        return result

    monkeypatch.setattr(Tracker, "tick", tick_then_interrupt)
