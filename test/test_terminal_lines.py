"""The terminal says when a reference ended (mpc_node, once per reference) and when the mission
settled (planner_node, once)."""
import subprocess
import sys
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from mpc_tracker.mpc_node import MPCNode
from rosutil import Spinner, domain_id, straight_reference, wait_for
from stl_planner.planner_node import settled_line
from ros_common.node import reference_qos


class Spy:
    """A logger that keeps the INFO lines and passes everything on."""

    def __init__(self, logger):
        self.logger, self.infos = logger, []

    def info(self, msg, **kw):
        self.infos.append(msg)
        return self.logger.info(msg, **kw)

    def __getattr__(self, name):
        return getattr(self.logger, name)


def stamp(t):
    return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


@pytest.mark.timeout(60)
def test_mpc_says_once_per_reference_that_it_ended():
    with Spinner() as ros:
        mpc = ros.add(MPCNode(context=ros.context, parameter_overrides=[Parameter("run_on_odometry", value=True)]))
        spy = Spy(mpc.get_logger())
        mpc.get_logger = lambda: spy
        probe = ros.add(Node("end_probe", context=ros.context))
        diags = []
        probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
        odom = probe.create_publisher(Odometry, "/cf1/odom", 10)
        ref = probe.create_publisher(MultiDOFJointTrajectory, "/cf1/reference_trajectory", reference_qos(10))
        wait_for(lambda: odom.get_subscription_count() > 0 and ref.get_subscription_count() > 0, 20, "discovery")

        def fly(t0, t1):
            for k in range(int(round((t1 - t0) / 0.02)) + 1):
                msg = Odometry()
                msg.header.stamp, msg.header.frame_id = stamp(t0 + 0.02 * k), "world"
                msg.pose.pose.position.z = 0.5
                msg.pose.pose.orientation.w = 1.0
                odom.publish(msg)
            wait_for(lambda: mpc.state is not None and abs(mpc.state.time - t1) < 1e-6,
                     20, f"odometry up to {t1}")

        def ended_lines():
            return [m for m in spy.infos if m.startswith("reference ended")]

        fly(100.0, 100.0)
        for n, t0 in ((1, 100.0), (2, 102.0)):
            ref.publish(straight_reference(stamp(t0), (0.0, 0.0, 0.5), (0.1, 0.0, 0.5), duration=0.4))
            wait_for(lambda: mpc.tracker.reference is not None and mpc.tracker.reference.stamp == t0, 10, "the reference")
            fly(t0, t0 + 1.0)          # past its end: the MPC holds the last point
            wait_for(lambda: len(ended_lines()) >= n, 10, "the reference-ended line")
            fly(t0 + 1.0, t0 + 1.5)    # still ended: no second line for the same reference
            assert len(ended_lines()) == n
        assert "holding its last point" in ended_lines()[0]


def test_settled_line():
    assert settled_line("m", 12.3, {"F[0,10] A": "satisfied", "G[0,24] !O": "satisfied"}) == \
        "mission settled: satisfied 'm' at mission time 12.30 s (all 2 conjuncts)"
    line = settled_line("m", 5.0, {"F[0,10] A": "violated", "G[0,24] !O": "satisfied"})
    assert line.startswith("mission settled: violated 'm'") and "1 of 2 conjuncts violated: F[0,10] A" in line


@pytest.mark.timeout(240)
def test_planner_says_once_that_the_mission_settled(tmp_path):
    out = subprocess.run([str(Path(sys.executable).parent / "stl-mission"),
                          str(Path(__file__).parent / "data" / "short_mission.yaml"), "--lockstep"],
                         capture_output=True, text=True, timeout=200,
                         env={**__import__("os").environ, "ROS_DOMAIN_ID": str(domain_id())})
    lines = [line for line in (out.stdout + out.stderr).splitlines() if "mission settled:" in line]
    assert out.returncode == 0, out.stderr[-2000:]
    assert len(lines) == 1 and "mission settled: satisfied 'short_mission'" in lines[0], lines
