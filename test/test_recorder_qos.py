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
