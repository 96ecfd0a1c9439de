"""The bag's metadata.yaml names the QoS the publishers offer: latched topics transient_local."""
import pytest
import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from rosutil import Spinner, wait_for
from stl_planner.recorder import Recorder


@pytest.mark.timeout(60)
def test_bag_metadata_has_the_offered_qos(tmp_path):
    with Spinner() as ros:
        rec = ros.add(Recorder(tmp_path / "bag", context=ros.context))
        pub_node = ros.add(Node("qos_pub", context=ros.context))
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = pub_node.create_publisher(String, "/cf1/stl_plan/mission_active", latched)
        pub.publish(String(data="mission"))
        wait_for(lambda: rec.counts["/cf1/stl_plan/mission_active"] == 1, 10, "the recorded message")
        rec.close()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    for topic in ("/cf1/stl_plan/mission_active", "/cf1/stl_plan/mission_start", "/cf1/reference_trajectory"):
        assert [(q["durability"], q["reliability"], q["depth"]) for q in qos[topic]] == [("transient_local", "reliable", 1)]
    assert qos["/cf1/pose"][0]["durability"] == "volatile" and qos["/clock"][0]["reliability"] == "reliable"

    from rosbags.rosbag2 import Reader           # and the bag reads back with them
    with Reader(tmp_path / "bag") as reader:
        conn = next(c for c in reader.connections if c.topic == "/cf1/stl_plan/mission_active")
        assert conn.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"


@pytest.mark.timeout(60)
def test_a_burst_is_recorded_whole_at_the_time_of_the_last_recorded_clock(tmp_path):
    """An executor serves a subscription once per wait; the recorder takes everything queued on
    the topic in that one callback (a fleet's nodes publish several /diagnostics between two
    waits). Log times are the last /clock recorded, not the recorder's own clock."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from rosbags.highlevel import AnyReader

    from rosutil import ros_context

    burst = 25
    with ros_context() as ctx:
        rec = Recorder(tmp_path / "bag", context=ctx)
        pub_node = Node("burst_pub", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(rec)
        try:
            clock = pub_node.create_publisher(Clock, "/clock", 10)
            diag = pub_node.create_publisher(DiagnosticArray, "/diagnostics", burst)
            wait_for(lambda: clock.get_subscription_count() and diag.get_subscription_count(), 10, "the recorder")
            tick = Clock()
            tick.clock.sec, tick.clock.nanosec = 7, 250_000_000
            clock.publish(tick)
            assert clock.wait_for_all_acked(Duration(seconds=10))      # in the recorder's queue
            spins = 0
            while rec.counts["/clock"] < 1 and spins < 10:
                executor.spin_once(timeout_sec=1.0)
                spins += 1
            assert rec.counts["/clock"] == 1
            for k in range(burst):
                diag.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"probe {k}")]))
            assert diag.wait_for_all_acked(Duration(seconds=10))       # all queued before the spin
            executor.spin_once(timeout_sec=1.0)                        # one wait, one callback
            assert rec.counts["/diagnostics"] == burst
        finally:
            executor.shutdown()
            rec.close()
            pub_node.destroy_node()
            rec.destroy_node()
    with AnyReader([tmp_path / "bag"]) as reader:
        times = {(conn.topic, t) for conn, t, _ in reader.messages()}
    assert times == {("/clock", 7_250_000_000), ("/diagnostics", 7_250_000_000)}
