"""stl-replay: publish a recorded bag back onto its topics with its original timing and /clock.

    stl-replay runs/mt2d                    # everything, at the recorded pace
    stl-replay runs/mt2d --rate 5 --topics /cf1/pose /cf1/stl_plan/markers

For RViz, Foxglove or a node under test (ros2 bag play is not on PyPI). Messages go out as the
recorded CDR bytes, untouched. /clock comes from the bag when it holds one and it is replayed;
otherwise it is published from the recording timestamps. Latched topics are re-published latched.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .analysis import BagError, bag_read_errors
from .executables import interrupted
from .recorder import is_latched, message_class
from ros_common.node import shutdown


def raw_messages(bag, topics=None):
    """(log time ns, topic, msgtype, raw CDR) in recording order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(bag)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    root = path if path.is_dir() else path.parent
    try:
        with AnyReader([root], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            if topics is not None and not conns:
                raise BagError(f"{path}: none of {', '.join(topics)} is in the bag")
            for conn, stamp, raw in reader.messages(connections=conns):
                yield stamp, conn.topic, conn.msgtype, bytes(raw)
    except bag_read_errors() as err:    # a truncated or foreign file; anything else is a bug
        raise BagError(f"{path}: cannot read the bag ({type(err).__name__}: {err})") from None


class Replayer(Node):
    def __init__(self, **kwargs):
        super().__init__("stl_replay", **kwargs)
        self.pubs = {}

    def publisher(self, topic: str, msgtype: str):
        if topic not in self.pubs:
            latched = is_latched(topic)
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            self.pubs[topic] = self.create_publisher(message_class(msgtype), topic, qos)
        return self.pubs[topic]


def replay(bag, rate: float = 1.0, topics=None, context=None, wait_for_subscribers: float = 0.0) -> dict:
    """Publish the bag; returns the number of messages published per topic."""
    from rosgraph_msgs.msg import Clock

    messages = list(raw_messages(bag, set(topics) if topics else None))
    if not messages:
        raise BagError(f"{bag}: nothing to replay")
    node = Replayer(context=context)
    has_clock = any(topic == "/clock" for _, topic, _, _ in messages)
    clock_pub = None if has_clock else node.create_publisher(Clock, "/clock", 10)
    for _, topic, msgtype, _ in messages:
        node.publisher(topic, msgtype)
    deadline = time.monotonic() + wait_for_subscribers
    while time.monotonic() < deadline and not all(p.get_subscription_count() for p in node.pubs.values()):
        time.sleep(0.01)
    counts: dict[str, int] = {}
    t_bag0, t_wall0 = messages[0][0], time.monotonic()
    try:
        for stamp, topic, msgtype, raw in messages:
            delay = t_wall0 + (stamp - t_bag0) * 1e-9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None:
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
                clock_pub.publish(clock)
            node.pubs[topic].publish(raw)
            counts[topic] = counts.get(topic, 0) + 1
    finally:
        node.destroy_node()
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    ap.add_argument("--topics", nargs="+", action="extend", help="only these topics (repeatable)")
    args = ap.parse_args(argv)
    if args.rate <= 0:
        ap.error("--rate must be positive")
    rclpy.init()
    try:
        counts = replay(args.bag, args.rate, args.topics, wait_for_subscribers=1.0)
    except BagError as err:
        print(f"stl-replay: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):    # (rclpy's SIGINT handler: the latter)
        return interrupted("stl-replay")
    finally:
        shutdown()
    print("replayed " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
