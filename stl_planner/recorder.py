"""Record topics to a rosbag2 bag in MCAP storage (ros2msg schemas, CDR), with rosbags' writer.

Messages are taken raw (already CDR-serialised by rclpy) and written as they are. Each one's log
time is the simulated time: the stamp of the last /clock the recorder recorded (0 before the
first), which is what the node's clock said under use_sim_time, without a second /clock
subscription for that clock (a fleet of vehicle processes: each vehicle's own time, Recorder's
vehicle_time). `ros2 bag info/play` and Foxglove open it.

The recorder spins beside the flight's nodes (stl-mission: on the same executor), and every
entity of every node is waited on at every spin, so it has only what it needs: its
subscriptions, without QoS event handlers, parameter services, a type description service or
a time source. An executor serves each subscription once per wait, and several nodes of a fleet
publish on /diagnostics between two waits, so each callback also takes whatever else is queued
on its topic.
"""
from __future__ import annotations

from pathlib import Path

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ros_common.naming import DEFAULT_ROBOT_NAME
from ros_common.node import NodeWithoutPublisherEvents

# topic name (with {name} for the robot) -> message type
RECORDED_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/{name}/pose": "geometry_msgs/msg/PoseStamped",
    "/{name}/odom": "nav_msgs/msg/Odometry",
    "/{name}/cmd_vel_legacy": "geometry_msgs/msg/Twist",
    "/{name}/reference_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/{name}/mpc/predicted_path": "nav_msgs/msg/Path",
    "/{name}/stl_plan/path": "nav_msgs/msg/Path",
    "/{name}/stl_plan/markers": "visualization_msgs/msg/MarkerArray",
    "/{name}/stl_plan/mission": "std_msgs/msg/String",
    "/{name}/stl_plan/mission_active": "std_msgs/msg/String",
    "/{name}/stl_plan/mission_start": "std_msgs/msg/String",
}
LATCHED_TOPICS = {"/{name}/stl_plan/mission_active", "/{name}/stl_plan/mission_start"}


# what the package's publishers of each topic offer (depth, durability); every one is reliable
# and keep-last. Written as the bag's offered_qos_profiles, so `ros2 bag play` latches again
# what was latched (mission_active, mission_start, reference_trajectory).
OFFERED_QOS = {pattern: (10, "volatile") for pattern in RECORDED_TOPICS}
OFFERED_QOS.update({pattern: (1, "transient_local") for pattern in LATCHED_TOPICS})
OFFERED_QOS["/{name}/reference_trajectory"] = (1, "transient_local")   # ros_common.node.reference_qos
_INFINITE = QosTime(sec=9223372036, nsec=854775807)    # RMW_DURATION_INFINITE, as rosbag2 writes it


def offered_qos(pattern: str) -> Qos:
    depth, durability = OFFERED_QOS[pattern]
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=QosReliability.RELIABLE,
               durability=QosDurability[durability.upper()], deadline=_INFINITE, lifespan=_INFINITE,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
               avoid_ros_namespace_conventions=False)


def is_latched(topic: str) -> bool:
    return any(topic.endswith(pattern.split("}", 1)[1]) for pattern in LATCHED_TOPICS)


def message_class(msgtype: str):
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def leading_time(raw: bytes) -> tuple[int, int]:
    """(sec, nanosec) of the builtin_interfaces/Time a serialised message starts with (a
    std_msgs/Header's stamp, a rosgraph_msgs/Clock's clock): CDR, little endian, after the
    4-byte encapsulation, sec int32 and nanosec uint32."""
    return int.from_bytes(raw[4:8], "little", signed=True), int.from_bytes(raw[8:12], "little")


def header_stamp(raw: bytes) -> float:
    """header.stamp [s] of a serialised message that starts with a std_msgs/Header."""
    sec, nanosec = leading_time(raw)
    return sec + nanosec * 1e-9


CLOCK_TOPIC = "/clock"


class Recorder(NodeWithoutPublisherEvents):
    """track_stamps: topics (with {name}) whose last header stamp is kept in `last_stamp` [s]
    (a runner ends a flight once the recorded poses cover the mission). `now_ns` is the log time
    of the next message: the last recorded /clock (see the module docstring)."""

    def __init__(self, bag: Path, robot_name=DEFAULT_ROBOT_NAME, track_stamps=("/{name}/pose",),
                 vehicle_time: bool = False, **kwargs):
        """robot_name: one vehicle's name, or several (a fleet: every vehicle's topics, /clock
        and /diagnostics once, in one bag). vehicle_time: a fleet whose vehicles run in
        processes of their own, each a round of the lockstep barrier ahead of the fleet's
        /clock (the earliest of them) at times: a vehicle's topics are logged at that vehicle's
        own time, the stamp of its last recorded pose, if that is later (its sim_node publishes
        the pose before anything of that step is computed from it), so that its commands are
        logged one control period apart as they were sent. That needs the messages written in
        the order they came: a callback then writes its own message only, not whatever else is
        queued on its topic (on an EventsExecutor each message is an event of its own)."""
        kwargs.setdefault("start_parameter_services", False)
        kwargs["parameter_overrides"] = list(kwargs.get("parameter_overrides") or []) + [
            Parameter("start_type_description_service", value=False)]
        super().__init__("recorder", **kwargs)
        names = (robot_name,) if isinstance(robot_name, str) else tuple(robot_name)
        self.bag = Path(bag)
        self.last_stamp: dict[str, float] = {}
        # topics whose messages start with a std_msgs/Header: its stamp is their first 8 bytes (after the encapsulation)
        self._stamped = {pattern.format(name=name) for pattern in track_stamps for name in names}
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.bag, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.counts: dict[str, int] = {}
        self.now_ns = 0
        self.closed = False
        self._subscriptions_by_topic: dict = {}
        # topic -> its vehicle's pose topic, and each pose topic's last stamp [ns] (vehicle_time)
        self._pose_of = {pattern.format(name=name): f"/{name}/pose" for pattern in RECORDED_TOPICS
                         for name in names if "{name}" in pattern} if vehicle_time else {}
        self._vehicle_ns: dict[str, int] = {}
        for pattern, msgtype in RECORDED_TOPICS.items():
            for topic in dict.fromkeys(pattern.format(name=name) for name in names):
                self._record(pattern, msgtype, topic)

    def _record(self, pattern: str, msgtype: str, topic: str):
        conn = self.writer.add_connection(topic, msgtype, typestore=self.typestore,
                                          offered_qos_profiles=[offered_qos(pattern)])
        latched = pattern in LATCHED_TOPICS
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        self.counts[topic] = 0
        self._subscriptions_by_topic[topic] = self.create_subscription(
            message_class(msgtype), topic, lambda data, c=conn, t=topic: self._record_queued(c, t, data), qos,
            raw=True, event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))

    def _record_queued(self, conn, topic: str, data: bytes):
        """Write `data`, then every message still queued on `topic` (see the module docstring)."""
        subscription = self._subscriptions_by_topic[topic]
        while data is not None and not self.closed:
            self._write(conn, topic, data)
            if self._pose_of:          # vehicle_time: in the order they came (see __init__)
                return
            with subscription.handle:
                taken = subscription.handle.take_message(subscription.msg_type, True)
            data = None if taken is None else taken[0]

    def _write(self, conn, topic: str, data: bytes):
        if topic == CLOCK_TOPIC:
            sec, nanosec = leading_time(data)
            self.now_ns = sec * 1_000_000_000 + nanosec
        log_ns = self.now_ns
        pose = self._pose_of.get(topic)
        if pose is not None:
            if topic == pose:
                sec, nanosec = leading_time(data)
                self._vehicle_ns[pose] = sec * 1_000_000_000 + nanosec
            log_ns = max(log_ns, self._vehicle_ns.get(pose, 0))
        self.writer.write(conn, log_ns, data)
        self.counts[topic] += 1
        if topic in self._stamped:
            self.last_stamp[topic] = header_stamp(data)

    def write_unpublished(self, topic: str, msgtype: str, raw: bytes):
        """A message that was never published (a run's summary) written into the bag at now_ns."""
        conn = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
        self.writer.write(conn, self.now_ns, raw)

    def close(self, custom: dict | None = None):
        """Finish the bag (metadata.yaml and the MCAP summary); safe to call twice."""
        if self.closed:
            return
        for key, value in (custom or {}).items():
            self.writer.set_custom_data(key, str(value))
        self.closed = True
        self.writer.close()
