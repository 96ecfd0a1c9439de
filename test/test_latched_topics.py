"""Latched plan and markers: an MPC started after the planner stopped publishing still gets the
plan (reference_trajectory is TRANSIENT_LOCAL); every MarkerArray starts with DELETEALL."""
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from mpc_tracker.mpc_node import MPCNode
from rosutil import Spinner, odometry_msg, wait_for
from stl_planner.planner_node import PlannerNode

SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


class Probe(Node):
    def __init__(self, context):
        super().__init__("latch_probe", context=context)
        self.refs, self.markers = [], []
        self.create_subscription(MultiDOFJointTrajectory, "/cf1/reference_trajectory", self.refs.append, 10)
        self.create_subscription(MarkerArray, "/cf1/stl_plan/markers", self.markers.append, 10)
        self.odom = self.create_publisher(Odometry, "/cf1/odom", 10)

    def send_odom(self, xyz):
        self.odom.publish(odometry_msg(self.get_clock().now().to_msg(), xyz))


@pytest.mark.timeout(60)
def test_late_mpc_gets_the_last_plan_and_markers_clear_first():
    with Spinner() as ros:
        planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(SHORT)), Parameter("replan_period_s", value=1000.0),
            Parameter("resume_wait_s", value=0.0)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0
                 and all(s.get_publisher_count() > 0 for s in probe.subscriptions), 20, "discovery")
        probe.send_odom((-1.0, -1.0, 0.5))
        wait_for(lambda: planner.position is not None, 10, "the odometry at the planner")
        planner.replan()        # its timer never fires in this test: the first plan, solved ...
        planner.replan()        # ... and published at mission time 0: the only plan
        assert planner.replans == 1
        wait_for(lambda: probe.refs and probe.markers, 10, "the plan at the probe")
        replans = planner.replans

        mpc = ros.add(MPCNode(context=ros.context, cli_args=["--ros-args", "-r", "__node:=late_mpc"]))
        wait_for(lambda: mpc.tracker.reference is not None, 20, "the latched plan at the late MPC")
        assert planner.replans == replans           # it came from the history, not a new plan
        assert mpc.rejected_references == 0

        for msg in probe.markers:                    # RViz drops the old regions first
            assert msg.markers[0].action == Marker.DELETEALL
            assert all(m.action == Marker.ADD for m in msg.markers[1:])
