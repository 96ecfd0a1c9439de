"""The package's nodes wait on no publisher QoS event handlers (rclpy's default warnings; the
subscription on the other side of a mismatch still warns), and the recorder on none at all."""
import pytest
from rclpy.event_handler import PublisherEventCallbacks
from std_msgs.msg import String

from rosutil import ros_context
from ros_common.node import NodeWithoutPublisherEvents


@pytest.mark.timeout(60)
def test_publishers_have_no_default_event_handlers_and_subscriptions_keep_theirs():
    with ros_context() as ctx:
        node = NodeWithoutPublisherEvents("events_probe", context=ctx)
        try:
            quiet = node.create_publisher(String, "quiet", 10)
            asked = node.create_publisher(String, "asked", 10,
                                          event_callbacks=PublisherEventCallbacks(matched=lambda event: None))
            sub = node.create_subscription(String, "heard", lambda msg: None, 10)
            assert quiet.event_handlers == []
            assert len(asked.event_handlers) == 3      # given callbacks are taken as given: rclpy's defaults too
            assert len(sub.event_handlers) == 2        # incompatible QoS and incompatible type
            assert all(not p.event_handlers for p in node.publishers if p is not asked)   # /parameter_events too
        finally:
            node.destroy_node()


@pytest.mark.timeout(120)
def test_the_flights_nodes_wait_on_no_publisher_event_handlers(tmp_path):
    from rclpy.parameter import Parameter

    from crazyflie_sim.sim_node import SimNode
    from mpc_tracker.mpc_node import MPCNode
    from stl_planner.fleet import FleetClock
    from stl_planner.mission_runner import planner_parameters
    from stl_planner.mission import resolve_mission
    from stl_planner.planner_node import PlannerNode
    from stl_planner.recorder import Recorder

    with ros_context() as ctx:
        path = resolve_mission("many_target_2d")
        nodes = [SimNode(context=ctx), MPCNode(context=ctx),
                 PlannerNode(context=ctx, parameter_overrides=[
                     Parameter(k, value=v) for k, v in planner_parameters(path, "catmull_rom", 0, 0.5).items()]),
                 FleetClock(context=ctx), Recorder(tmp_path / "bag", context=ctx)]
        try:
            for node in nodes:
                assert all(not p.event_handlers for p in node.publishers), node.get_name()
            recorder = nodes[-1]
            assert list(recorder.waitables) == [] and list(recorder.services) == []
            assert all(len(s.event_handlers) == 2 for s in nodes[1].subscriptions)   # mpc_node's keep theirs
        finally:
            nodes[-1].close()
            for node in nodes:
                node.destroy_node()
