"""mpc_node with real rclpy: it answers odometry and a reference with commands, and closes the
loop with sim_node in lockstep."""
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from crazyflie_sim.params import hover_pwm
from crazyflie_sim.sim_node import SimNode
from mpc_tracker.mpc_node import MPCNode
from ros_common.node import reference_qos
from rosutil import Spinner, straight_reference, wait_for


def reference_msg(stamp_node: Node, start, end, duration=4.0, stamp=None):
    return straight_reference(stamp if stamp is not None else stamp_node.get_clock().now().to_msg(),
                              start, end, duration)


class Probe(Node):
    def __init__(self, context):
        super().__init__("mpc_probe", context=context)
        self.cmds, self.paths, self.diags, self.poses = [], [], [], []
        self.create_subscription(Twist, "/cf1/cmd_vel_legacy", self.cmds.append, 50)
        self.create_subscription(Path, "/cf1/mpc/predicted_path", self.paths.append, 10)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        self.create_subscription(PoseStamped, "/cf1/pose", self.poses.append, 50)
        self.odom = self.create_publisher(Odometry, "/cf1/odom", 10)
        self.ref = self.create_publisher(MultiDOFJointTrajectory, "/cf1/reference_trajectory", reference_qos(10))


def mpc_diag(probe):
    for msg in reversed(probe.diags):
        for st in msg.status:
            if st.name.endswith("mpc_node"):
                return {kv.key: kv.value for kv in st.values}
    return None


@pytest.mark.timeout(60)
def test_mpc_node_answers_a_reference_with_commands():
    with Spinner() as ros:
        ros.add(MPCNode(context=ros.context))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0 and probe.ref.get_subscription_count() > 0
                 and probe.cmds, 20, "discovery and the first command")
        assert probe.cmds[0].linear.z == 0.0                      # unlock first
        stop = threading.Event()

        def stream_odometry():
            while not stop.is_set():
                msg = Odometry()
                msg.header.stamp = probe.get_clock().now().to_msg()
                msg.header.frame_id, msg.child_frame_id = "world", "cf1"
                msg.pose.pose.position.z = 0.5
                msg.pose.pose.orientation.w = 1.0
                probe.odom.publish(msg)
                time.sleep(0.02)

        feeder = threading.Thread(target=stream_odometry, daemon=True)
        feeder.start()
        try:
            probe.ref.publish(reference_msg(probe, (0, 0, 0.5), (1.0, 0, 0.5)))
            wait_for(lambda: (mpc_diag(probe) or {}).get("mode") == "tracking", 10, "tracking")
            n = len(probe.cmds)
            wait_for(lambda: len(probe.cmds) > n + 10, 10, "more commands")
        finally:
            stop.set()
            feeder.join(2)
        cmd = probe.cmds[-1]
        assert cmd.linear.x > 0.5 and abs(cmd.linear.y) < 0.5     # pitch toward +x
        assert 0.8 * hover_pwm() < cmd.linear.z < 60000
        assert len(probe.paths[-1].poses) == 21 and probe.paths[-1].header.frame_id == "world"   # every 5th step
        diag = mpc_diag(probe)
        assert float(diag["solve_time_ms"]) > 0 and diag["solver_status"] == "solved"


@pytest.mark.timeout(90)
def test_mpc_flies_the_simulator_in_lockstep():
    with Spinner() as ros:
        sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
            Parameter("lockstep", value=True), Parameter("start_hovering", value=True),
            Parameter("initial_position", value=[0.0, 0.0, 0.5])]))
        ros.add(MPCNode(context=ros.context, parameter_overrides=[
            Parameter("run_on_odometry", value=True), Parameter("use_sim_time", value=True)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.ref.get_subscription_count() > 0 and probe.poses, 20, "discovery")
        from builtin_interfaces.msg import Time
        probe.ref.publish(reference_msg(probe, (0, 0, 0.5), (0.6, 0.3, 0.8), duration=4.0,
                                        stamp=Time(sec=0)))
        wait_for(lambda: probe.poses and probe.poses[-1].header.stamp.sec >= 7, 60, "7 s of flight")
        p = probe.poses[-1].pose.position
        assert np.linalg.norm([p.x - 0.6, p.y - 0.3, p.z - 0.8]) < 0.05
        assert sim.sim.controller.rejected == 0


@pytest.mark.timeout(60)
def test_the_last_command_goes_out_again_while_simulated_time_stands_still():
    """A simulator waiting for its first setpoint holds its clock, so the MPC's sim-time timer
    never fires: its one command (the unlock, on the first odometry) was all there was, and if
    it went out before the simulator heard it (or a fleet's clock held it back) the flight never
    started (seen: two vehicles in real time, separate processes). While odometry comes with the
    same stamp, the MPC sends its last command again."""
    with Spinner() as ros:
        ros.add(MPCNode(context=ros.context, parameter_overrides=[Parameter("use_sim_time", value=True)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0, 20, "discovery")
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = "world", "cf1"      # stamp 0: time stands still
        msg.pose.pose.position.z = 0.5
        msg.pose.pose.orientation.w = 1.0

        def answered(count):
            probe.odom.publish(msg)
            time.sleep(0.02)
            return len(probe.cmds) >= count

        wait_for(lambda: answered(5), 20, "a command per odometry while time stands still")
        assert {cmd.linear.z for cmd in probe.cmds} == {probe.cmds[0].linear.z}   # the same one again


def test_a_path_refilled_in_place_is_the_path_made_anew():
    """mpc_node refills its predicted path's poses every 5th tick instead of making 21 new ones:
    the same message, field by field and byte for byte; a path of another size is made anew."""
    from rclpy.serialization import serialize_message

    from ros_common.messages import poses_msg

    rng = np.random.default_rng(3)
    first = poses_msg(1.0, "world", 1.0 + 0.1 * np.arange(21), rng.normal(size=(21, 3)))
    times, positions = 2.5 + 0.1 * np.arange(21), rng.normal(size=(21, 3))
    again = poses_msg(2.5, "map", times, positions, reuse=first)
    fresh = poses_msg(2.5, "map", times, positions)
    assert again is first and again == fresh and serialize_message(again) == serialize_message(fresh)
    other = poses_msg(3.0, "world", [3.0, 3.1], np.zeros((2, 3)), reuse=first)
    assert other is not first and len(other.poses) == 2 and len(first.poses) == 21
