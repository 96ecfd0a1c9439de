"""Two vehicles side by side in two namespaces (one process, rclpy): relative topic names, no
cross-talk; the default configuration keeps its /cf1/... topics."""
import pytest
from rclpy.node import Node

from crazyflie_sim.sim_node import SimNode
from mpc_tracker.mpc_node import MPCNode
from rosutil import Spinner, wait_for
from stl_planner.planner_node import PlannerNode

TOPICS = ("pose", "odom", "cmd_vel_legacy", "reference_trajectory", "mpc/predicted_path",
          "stl_plan/path", "stl_plan/markers", "stl_plan/mission", "stl_plan/mission_active",
          "stl_plan/mission_start")


def endpoints(node: Node, topic: str, kind: str) -> set:
    infos = (node.get_publishers_info_by_topic if kind == "pub" else node.get_subscriptions_info_by_topic)(topic)
    return {(i.node_namespace, i.node_name) for i in infos}


@pytest.mark.timeout(120)
def test_two_vehicles_in_two_namespaces():
    with Spinner() as sp:
        ctx = sp.context
        args = {"cf1": [], "cf2": ["--ros-args", "-r", "__ns:=/cf2"]}
        sims, mpcs, planners = {}, {}, {}
        for name, position in (("cf1", [0.0, 0.0, 0.0]), ("cf2", [1.0, -1.0, 0.0])):
            from rclpy.parameter import Parameter
            sims[name] = sp.add(SimNode(context=ctx, cli_args=args[name],
                                        parameter_overrides=[Parameter("initial_position", value=position)]))
            mpcs[name] = sp.add(MPCNode(context=ctx, cli_args=args[name]))
            planners[name] = sp.add(PlannerNode(context=ctx, cli_args=args[name], parameter_overrides=[
                Parameter("resume_wait_s", value=0.0), Parameter("replan_period_s", value=100.0)]))
        probe = sp.add(Node("ns_probe", context=ctx))
        # the default (root namespace, robot_name cf1) keeps the contract's topic names
        assert sims["cf1"].pose_pub.topic_name == "/cf1/pose"
        assert mpcs["cf1"].cmd_pub.topic_name == "/cf1/cmd_vel_legacy"
        assert planners["cf1"].ref_pub.topic_name == "/cf1/reference_trajectory"
        assert planners["cf1"].mission_pub.topic_name == "/cf1/stl_plan/mission_active"
        # in /cf2 with the default robot_name: the namespace's own topics, named after it
        assert sims["cf2"].pose_pub.topic_name == "/cf2/pose"
        assert sims["cf2"].odom_pub.topic_name == "/cf2/odom"
        assert mpcs["cf2"].path_pub.topic_name == "/cf2/mpc/predicted_path"
        assert planners["cf2"].marker_pub.topic_name == "/cf2/stl_plan/markers"
        assert (sims["cf2"].name, mpcs["cf2"].name, planners["cf2"].name) == ("cf2",) * 3
        assert sims["cf2"].clock_pub.topic_name == "/clock" and mpcs["cf2"].diag_pub.topic_name == "/diagnostics"

        # the graph: every vehicle topic has only its own namespace's nodes on it
        expected = {
            "odom": ({"sim_node"}, {"mpc_node", "planner_node"}),
            "cmd_vel_legacy": ({"mpc_node"}, {"sim_node"}),
            "reference_trajectory": ({"planner_node"}, {"mpc_node"}),
            "stl_plan/mission_start": ({"planner_node"}, {"mpc_node", "planner_node"}),
        }
        for name in ("cf1", "cf2"):
            for topic, (pubs, subs) in expected.items():
                full = f"/{name}/{topic}"
                want_p = {(f"/{name}" if name == "cf2" else "/", n) for n in pubs}
                want_s = {(f"/{name}" if name == "cf2" else "/", n) for n in subs}
                wait_for(lambda: endpoints(probe, full, "pub") == want_p
                         and endpoints(probe, full, "sub") == want_s, 20, f"the graph of {full}")
        # no node subscribes or publishes a doubled name
        assert not any(t.startswith(("/cf2/cf2", "/cf1/cf2", "/cf2/cf1")) for t, _ in probe.get_topic_names_and_types())

        # behaviour: each MPC hears its own simulator (its position), each sim its own MPC
        wait_for(lambda: all(m.state is not None for m in mpcs.values())
                 and all(s.commands > 0 for s in sims.values()), 20, "both loops closing")
        assert abs(mpcs["cf1"].state.position[0] - 0.0) < 0.2 and abs(mpcs["cf1"].state.position[1]) < 0.2
        assert abs(mpcs["cf2"].state.position[0] - 1.0) < 0.2 and abs(mpcs["cf2"].state.position[1] + 1.0) < 0.2
