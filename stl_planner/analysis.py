"""Read recorded flights back (no ROS needed) and compute the mission metrics from them.

`read_bag` opens a rosbag2 directory (metadata.yaml + .mcap) with rosbags' AnyReader, or a bare
.mcap file with the mcap reader, and keeps each message's bytes: a message is deserialised (with
rosbags' ROS 2 Jazzy typestore) when it is first looked at, so what no metric or figure reads
(odometry, /clock, the MPC's predicted paths, all markers but one) costs nothing. A bag
whose file was cut short (a full disk, a killed recorder: no summary at its end) is read
sequentially instead, chunk by chunk, up to its last complete chunk: `BagData.truncated` then
says where the data stops, and the report (`bag_truncated_after_s`) judges only what was read.
`flight_metrics` computes the fields of the mission report from the recorded messages alone:
stl-mission writes its report with this same function, so `stl-analyze` on its bag gives the
same numbers.

What a report claims:
* `verdict` is "satisfied" or "violated" only when the flown data settles it: the worst (best)
  robustness over every continuation of the flight after its last recorded pose is > 0 (<= 0),
  `robustness_worst` / `robustness_best` (null: unbounded). A flight that did not reach the
  formula's time bound (`time_bound_s`) and is not settled is "undecided". `satisfied` is true
  only for a settled "satisfied". `robustness` is the robustness of the flight held at its last
  pose to the end of the formula (what the flight would score if it hovered there).
* Missions switched while flying (each one on the latched mission_active topic): each mission
  is judged from its own start (mission time 0, the replan after its first plan was solved, as the
  planner's diagnostics record it in mission_start_s) until the next one took over; `missions`
  lists them in order, and the top-level mission fields (mission, verdict, satisfied,
  robustness*, flight_time_s, min_obstacle_clearance) are those of the last one, the mission
  being flown when the data ends. Solve times, replans and tracking are over the whole run.
* A run that ended before the first plan says so: `planned` false, verdict "undecided",
  robustness null, and a `note`.
"""
from __future__ import annotations

import contextlib
import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ros_common.stamps import to_seconds

from ros_common.naming import DEFAULT_ROBOT_NAME

from . import spec as stl
from .boundary import verdict as verdict_of
from .mission import Mission, mission_from_yaml
from .robustness import SampledTrajectory, box_robustness, robustness, robustness_bounds

RUN_INFO_TOPIC = "/{name}/stl_plan/run_info"   # std_msgs/String JSON written by stl-mission
STAMP_TOLERANCE_S = 1e-6   # a flight whose last pose is this close to the time bound reached it


class BagError(ValueError):
    """A bag that cannot be analysed: missing, truncated, or without the needed topics."""


class Messages(Sequence):
    """One topic's recorded messages: a sequence of (log time ns, message), each message
    deserialised when it is first looked at (and kept); `raw(k)` and `stamps()` read nothing."""

    def __init__(self, msgtype: str, types: "Types", where: str = ""):
        self.msgtype, self._types, self.where = msgtype, types, where     # where: bag and topic
        self._stamps: list[int] = []
        self._raw: list[bytes] = []
        self._msgs: dict[int, object] = {}

    def __getstate__(self) -> dict:
        # pickled (stl-analyze reads a bag in another process) without what was deserialised:
        # the messages' classes are made by the typestore, and exist in this process only
        return {**self.__dict__, "_msgs": {}}

    def add(self, stamp: int, raw) -> None:
        self._stamps.append(stamp)
        self._raw.append(raw if isinstance(raw, bytes) else bytes(raw))

    def __len__(self) -> int:
        return len(self._stamps)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        k = range(len(self))[k]
        msg = self._msgs.get(k)
        if msg is None:
            msg = self._msgs[k] = self._types.deserialize(
                self._raw[k], self.msgtype, f"{self.where}: message {k + 1} of {len(self)}")
        return self._stamps[k], msg

    def raw(self, k: int) -> bytes:
        return self._raw[k]

    def mentioning(self, text: str) -> list:
        """(log time, message) of the messages whose serialised bytes hold `text` (UTF-8), the
        others never deserialised: CDR stores a string's bytes as they are, so a message
        without them cannot hold that string in any field."""
        needle = text.encode()
        return [self[k] for k, raw in enumerate(self._raw) if needle in raw]

    def stamps(self) -> np.ndarray:
        """Log times [ns]."""
        return np.asarray(self._stamps, dtype=np.int64)

    def sort(self) -> None:
        order = sorted(range(len(self)), key=self._stamps.__getitem__)
        self._stamps = [self._stamps[k] for k in order]
        self._raw = [self._raw[k] for k in order]
        self._msgs = {}


class Types:
    """A rosbags typestore that pickles as its message definitions: its generated
    (de)serialisers do not, and are made again where it is unpickled (once, as every topic of a
    bag shares one)."""

    def __init__(self, store):
        self.store = store

    def deserialize(self, raw: bytes, msgtype: str, what: str):
        """The msgtype message in raw; BagError naming `what` for bytes that hold none (a
        corrupted bag: rosbags' writer stores no CRCs, so nothing noticed before)."""
        from rosbags.serde import SerdeError

        try:
            return self.store.deserialize_cdr(raw, msgtype)
        except SerdeError as err:
            raise BagError(f"{what} cannot be deserialised as {msgtype} ({err})") from None

    def __getstate__(self) -> dict:
        return self.store.fielddefs

    def __setstate__(self, fielddefs: dict) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.EMPTY)
        self.store.register(fielddefs)


@dataclass
class BagData:
    path: Path
    messages: dict = field(default_factory=dict)    # topic -> Messages: (log time ns, message)
    types: dict = field(default_factory=dict)       # topic -> message type name
    # None, or the bag ends early: {"after_s": last log time read [s], "file": the .mcap,
    # "size_bytes", "readable_bytes": up to the end of its last complete chunk, "reason"}
    truncated: dict | None = None
    cache: dict = field(default_factory=dict, repr=False, compare=False)   # derived tables
    _types: dict = field(default_factory=dict, repr=False, compare=False)  # id(typestore) -> Types

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_types": {}}     # its ids name objects of this process

    def get(self, topic: str) -> Sequence:
        return self.messages.get(topic, ())

    def add(self, topic: str, msgtype: str, stamp: int, raw, typestore) -> None:
        if topic not in self.messages:
            types = self._types.setdefault(id(typestore), Types(typestore))   # it holds the store
            self.messages[topic] = Messages(msgtype, types, f"{self.path}: {topic}")
        self.messages[topic].add(stamp, raw)

    def require(self, topic: str) -> list:
        msgs = self.get(topic)
        if not msgs:
            raise BagError(f"{self.path}: no messages on {topic}")
        return msgs


def read_bag(path, topics: set | None = None, first_only: set = frozenset()) -> BagData:
    """Messages of `topics` (all if None); of the topics in `first_only` only the first one."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    data = BagData(path)
    try:
        if path.is_dir() or (path.suffix == ".mcap" and (path.parent / "metadata.yaml").exists()):
            root = path if path.is_dir() else path.parent
            with _any_reader(root) as reader:
                conns = [c for c in reader.connections if topics is None or c.topic in topics]
                for conn in conns:
                    data.types[conn.topic] = conn.msgtype
                for conn, stamp, raw in reader.messages(connections=[c for c in conns if c.topic not in first_only]):
                    data.add(conn.topic, conn.msgtype, stamp, bytes(raw), reader.typestore)
                for conn in [c for c in conns if c.topic in first_only]:
                    for _, stamp, raw in reader.messages(connections=[conn]):
                        data.add(conn.topic, conn.msgtype, stamp, bytes(raw), reader.typestore)
                        break
        else:
            with open(path, "rb") as handle:
                for schema, channel, message in _mcap_messages(handle, topics):
                    data.types[channel.topic] = schema.name
                    if channel.topic in first_only and channel.topic in data.messages:
                        continue
                    data.add(channel.topic, schema.name, message.log_time, message.data, jazzy_typestore())
    except bag_read_errors() as err:   # a truncated or foreign file: one line, no traceback
        mcap = _mcap_file(path)
        if mcap is None:
            raise BagError(f"{path}: cannot read the bag ({type(err).__name__}: {err})") from None
        recovered = read_mcap_stream(mcap, topics, first_only, BagData(path), jazzy_typestore())
        if not recovered.messages:
            raise BagError(f"{path}: cannot read the bag ({type(err).__name__}: {err}; "
                           f"no complete chunk either)") from None
        return recovered
    return data


@functools.cache
def jazzy_typestore():
    """rosbags' ROS 2 Jazzy message types (building it is 0.2 s: only where a bag brings no
    definitions of its own, or is read without rosbag2's metadata)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@contextlib.contextmanager
def _any_reader(root: Path):
    """An open AnyReader of a rosbag2 directory, deserialising with the definitions the bag
    carries (every MCAP rosbag2 writes has them) or, where it has none, with the Jazzy types."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    reader = AnyReader([root])
    try:
        reader.open()
    except AnyReaderError:       # e.g. no type definitions in the bag: once more with ours
        reader = AnyReader([root], default_typestore=jazzy_typestore())
        reader.open()
    try:
        yield reader
    finally:
        reader.close()


def _mcap_messages(handle, topics):
    """mcap's reader over a file, what its parsing raises for corrupted bytes in a chunk (an
    unknown channel id: KeyError; a record length past any file: OverflowError) raised as an
    McapError, so that the file is read as a cut one, up to that chunk. (rosbags' writer stores
    no CRCs, so a CRC check seldom sees the corruption first.)"""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    messages = make_reader(handle, validate_crcs=True).iter_messages(topics=sorted(topics) if topics else None)
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except (KeyError, OverflowError) as err:      # (only mcap's own code runs in next())
            raise McapError(f"a corrupted chunk ({type(err).__name__}: {err})") from None
        yield item


def _mcap_file(path: Path) -> Path | None:
    if path.is_file() and path.suffix == ".mcap":
        return path
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    return files[0] if len(files) == 1 else None


def read_mcap_stream(mcap: Path, topics, first_only, data: BagData, typestore) -> BagData:
    """Read an MCAP file front to back without its summary (which a cut file has lost), keeping
    every message of the complete chunks (CRC-checked) up to the first record that cannot be
    read; `data.truncated` says where that was (None if the whole data section was read)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Channel, DataEnd, Message, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader

    schemas, channels = {}, {}
    size = mcap.stat().st_size
    last_ns, readable, reason, complete = None, 0, "", False
    with open(mcap, "rb") as handle:
        reader = StreamReader(handle, validate_crcs=True, record_size_limit=size)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, rec.schema_id)
                elif isinstance(rec, Message):
                    if rec.channel_id not in channels or channels[rec.channel_id][1] not in schemas:
                        reason = f"a message of unknown channel {rec.channel_id}"
                        break
                    topic, schema_id = channels[rec.channel_id]
                    last_ns = rec.log_time if last_ns is None else max(last_ns, rec.log_time)
                    if (topics is not None and topic not in topics) or (topic in first_only and topic in data.messages):
                        continue
                    msgtype = schemas[schema_id]
                    data.types[topic] = msgtype
                    data.add(topic, msgtype, rec.log_time, rec.data, typestore)
                elif isinstance(rec, DataEnd):
                    complete = True
                    break
                readable = handle.tell()
        except (McapError, CRCValidationError, struct.error, EOFError, OverflowError) as err:
            # (OverflowError: a corrupted record length, past any file)
            reason = f"{type(err).__name__} {err}".strip()
    for msgs in data.messages.values():
        msgs.sort()
    if not complete and last_ns is not None:
        data.truncated = {"after_s": last_ns * 1e-9, "file": str(mcap), "size_bytes": size,
                          "readable_bytes": readable, "reason": reason or "no end of data"}
    return data


def truncation_warning(data: BagData, start: float | None = None) -> str | None:
    """One line saying a bag was cut short and what is lost, or None."""
    t = data.truncated
    if t is None:
        return None
    mission = f" (mission time {t['after_s'] - start:.1f} s)" if start is not None else ""
    return (f"warning: {data.path} is truncated after t = {t['after_s']:.3f} s{mission}: its last "
            f"{t['size_bytes'] - t['readable_bytes']} of {t['size_bytes']} bytes (what was recorded "
            f"after that, and the summary) are lost; the metrics are from what was read")


def bag_read_errors() -> tuple:
    """What the readers raise for a file that is not a (complete) bag; anything else is a bug."""
    import struct

    from mcap.exceptions import McapError
    from mcap.stream_reader import CRCValidationError
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (McapError, CRCValidationError, AnyReaderError, ReaderError, SerdeError, TypesysError, OSError,
            EOFError, struct.error, UnicodeDecodeError)



def metric_topics(name: str = DEFAULT_ROBOT_NAME) -> tuple[set, set]:
    """What flight_metrics reads: (topics, topics of which the first message suffices)."""
    first = {f"/{name}/reference_trajectory"}
    return {f"/{name}/pose", "/diagnostics", f"/{name}/stl_plan/mission_active", f"/{name}/cmd_vel_legacy",
            RUN_INFO_TOPIC.format(name=name)} | first, first


def tick_intervals(data: BagData, since: float | None = None, name: str = DEFAULT_ROBOT_NAME) -> np.ndarray:
    """Seconds between consecutive MPC commands, from their bag stamps (the recorder's clock:
    simulated time), counting commands from `since` (ROS time) on."""
    msgs = data.get(f"/{name}/cmd_vel_legacy")
    stamps = (msgs.stamps() if len(msgs) else np.zeros(0)).astype(float) * 1e-9
    if since is not None:
        stamps = stamps[stamps >= since - STAMP_TOLERANCE_S]
    return np.diff(np.sort(stamps))


def stamp_s(msg) -> float:
    return to_seconds(msg.header.stamp)


def mission_from_bag(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> Mission:
    msgs = data.get(f"/{name}/stl_plan/mission_active")
    if not msgs:
        raise BagError(f"{data.path}: the bag holds no mission (/{name}/stl_plan/mission_active); "
                       "pass --mission FILE")
    return _parsed_mission(data, msgs[-1][1].data, f"{data.path} (recorded mission)")


def _parsed_mission(data: BagData, text: str, source: str) -> Mission:
    """mission_from_yaml, once per text and source of a bag (every metric and figure asks)."""
    key = ("mission", text, source)
    if key not in data.cache:
        data.cache[key] = mission_from_yaml(text, source)
    return data.cache[key]


class StatusValues(dict):
    """One recorded DiagnosticStatus's values, key -> string, that know where they were read."""

    def __init__(self, values, where: str):
        super().__init__(values)
        self.where = where

    def number(self, key: str) -> float:
        """The value of `key` as a float ("nan" is one); BagError naming the bag, the status and
        the key if it is not a number (a damaged bag, or another tool's status of the same name)."""
        value = self[key]
        try:
            return float(value)
        except ValueError:
            raise BagError(f"{self.where}: {key} = {value!r} is not a number") from None


def diagnostics(data: BagData, node: str, name: str = DEFAULT_ROBOT_NAME) -> list[tuple[float, StatusValues]]:
    """(stamp, values) of one node's DiagnosticStatus entries, in order (read once per bag: every
    metric and figure asks again)."""
    key = ("diagnostics", node, name)
    if key not in data.cache:
        out, status_name = [], f"{name}/{node}"
        # (the MPC's status every tick is most of the topic: a node's own are a fraction)
        arrays = data.get("/diagnostics")
        for _, msg in arrays.mentioning(status_name) if arrays else ():
            for st in msg.status:
                if st.name == status_name:
                    stamp = stamp_s(msg)
                    out.append((stamp, StatusValues(((kv.key, kv.value) for kv in st.values),
                                                    f"{data.path}: /diagnostics: {status_name} at {stamp:.3f} s")))
        data.cache[key] = out
    return list(data.cache[key])


@dataclass(frozen=True)
class Segment:
    """One mission of a flight: from its own mission time 0 until another one took over."""
    mission: Mission
    start: float | None          # ROS time of mission time 0; None: never started
    end: float | None = None     # ROS time the next mission started; None: to the end of the data
    seq: int | None = None       # the planner's mission_seq (None: a bag without it)


def mission_segments(data: BagData, name: str = DEFAULT_ROBOT_NAME, mission: Mission | None = None,
                     fallback: Mission | None = None) -> list[Segment]:
    """The missions flown, in order, each with its own start (see the module docstring).

    mission: judge the last one against this mission instead of the recorded one; fallback: the
    mission if the bag records none. Bags without the planner's mission_seq/mission_start_s give
    one segment starting at the first plan."""
    actives = data.get(f"/{name}/stl_plan/mission_active")
    starts, last_seq = {}, 0
    for _, d in diagnostics(data, "planner_node", name):
        if d.get("mission_seq", "").isdigit():
            seq = int(d["mission_seq"])
            last_seq = max(last_seq, seq)
            if d.get("mission_start_s"):
                starts.setdefault(seq, d.number("mission_start_s"))
    if actives and 0 < len(actives) <= last_seq:
        # the recorded mission_active messages are the last len(actives) missions accepted
        first_seq = last_seq - len(actives) + 1
        segments = [Segment(_parsed_mission(data, msg.data, f"{data.path} (recorded mission {k + 1})"),
                            starts.get(first_seq + k), None, first_seq + k)
                    for k, (_, msg) in enumerate(actives)]
    else:
        refs = data.get(f"/{name}/reference_trajectory")
        if mission is None and not actives and fallback is not None:
            mission = fallback
        segments = [Segment(mission if mission is not None else mission_from_bag(data, name),
                            stamp_s(refs[0][1]) if refs else None)]
    started = [k for k, seg in enumerate(segments) if seg.start is not None]
    for a, b in zip(started, started[1:]):
        segments[a] = replace(segments[a], end=segments[b].start)
    if mission is not None:
        segments[-1] = replace(segments[-1], mission=mission)
    return segments


def last_segment(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> Segment:
    return mission_segments(data, name)[-1]


def mission_start(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> float:
    """ROS time of mission time 0 of the mission flown last (the first plan in older bags)."""
    start = last_segment(data, name).start
    if start is None:
        raise BagError(f"{data.path}: nothing was planned (no mission start recorded)")
    return start


def segment_poses(data: BagData, segment: Segment, name: str = DEFAULT_ROBOT_NAME,
                  dims: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mission times and positions of one segment's poses (from its start to its end)."""
    poses = data.get(f"/{name}/pose")
    d = dims or segment.mission.dim
    if segment.start is None or not poses:
        return np.zeros(0), np.zeros((0, d))
    stamps, pos = pose_table(data, name)
    times = stamps - segment.start
    keep = times >= -1e-9
    if segment.end is not None:
        keep &= stamps < segment.end
    return times[keep], pos[keep, :d]


def pose_table(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> tuple[np.ndarray, np.ndarray]:
    """Header stamps [s] and positions (M, 3) of every recorded /<name>/pose (read once per bag)."""
    key = ("poses", name)
    if key not in data.cache:
        poses = data.get(f"/{name}/pose")
        data.cache[key] = (np.array([stamp_s(m) for _, m in poses]),
                           np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                                     for _, m in poses]).reshape(len(poses), 3))
    return data.cache[key]


def flown_trajectory(data: BagData, mission: Mission, name: str = DEFAULT_ROBOT_NAME,
                     dims: int | None = None, segment: Segment | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mission times and positions (the mission's dimensions, or `dims`) from /<name>/pose, of
    `segment` (default: the mission flown last)."""
    data.require(f"/{name}/pose")
    seg = segment or last_segment(data, name)
    if seg.start is None:
        raise BagError(f"{data.path}: nothing was planned (no mission start recorded)")
    return segment_poses(data, seg, name, dims or mission.dim)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def segment_replans(data: BagData, segment: Segment, name: str = DEFAULT_ROBOT_NAME) -> int:
    """How many plans of this mission were accepted (in a bag without mission_seq: at least 1
    if any reference was recorded)."""
    seq = segment.seq
    replans = sum(d.get("accepted") == "True" for _, d in diagnostics(data, "planner_node", name)
                  if seq is None or d.get("mission_seq") == str(seq))
    if seq is None:
        replans = max(replans, len(data.get(f"/{name}/reference_trajectory")[:1]))
    return replans


def judge(data: BagData, segment: Segment, name: str = DEFAULT_ROBOT_NAME) -> dict:
    """The verdict on one mission from what was flown of it (see the module docstring)."""
    m = segment.mission
    bound = stl.time_bound(m.formula)
    replans = segment_replans(data, segment, name)
    out = {"mission": m.name, "verdict": "undecided", "satisfied": False, "robustness": None,
           "robustness_worst": None, "robustness_best": None, "time_bound_s": float(bound),
           "start_s": segment.start, "end_s": segment.end, "flight_time_s": 0.0,
           "planned": replans > 0, "replans": int(replans), "min_obstacle_clearance": None}
    times, pos = segment_poses(data, segment, name)
    if not len(times):
        out["note"] = ("nothing was planned: the run ended before the first plan" if not replans
                       else "no pose was recorded after the mission started")
        return out
    flown = SampledTrajectory(times, pos)
    flown_to = float(times[-1])
    known = bound if flown_to >= bound - STAMP_TOLERANCE_S else flown_to
    rho = robustness(m.formula, flown, m.regions)
    worst, best = robustness_bounds(m.formula, flown, m.regions, known)
    v = verdict_of(worst, best)
    _, avoid = stl.split_avoidance(m.fragment)
    obstacles = [m.regions[a.region] for t in avoid for a in stl.atoms(t.state)]
    out.update(verdict=v, satisfied=v == "satisfied", robustness=float(rho),
               robustness_worst=_finite_or_none(worst), robustness_best=_finite_or_none(best),
               flight_time_s=flown_to,
               min_obstacle_clearance=(float(min((-box_robustness(pos, b.lo, b.hi)).min() for b in obstacles))
                                       if obstacles else None))
    if not replans:
        out["note"] = "nothing was planned: the run ended before the first plan"
    return out


def _stats(values) -> tuple:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if not len(v):
        return None, None, None
    return float(np.median(v)), float(np.percentile(v, 95)), float(v.max())


REPORT_MISSION_FIELDS = ("mission", "verdict", "satisfied", "robustness", "robustness_worst",
                         "robustness_best", "time_bound_s", "min_obstacle_clearance", "flight_time_s",
                         "planned")


def flight_metrics(data: BagData, mission: Mission | None = None, name: str = DEFAULT_ROBOT_NAME,
                   fallback: Mission | None = None) -> dict:
    """The mission report's fields, from the recorded messages alone (see the module docstring).

    mission: judge the mission flown last against this one instead of the recorded one;
    fallback: the mission to judge if the bag records none (a run interrupted that early)."""
    segments = mission_segments(data, name, mission, fallback)
    missions = [judge(data, seg, name) for seg in segments]
    last = missions[-1]
    started = [seg.start for seg in segments if seg.start is not None]
    ticks = tick_intervals(data, started[0] if started else None, name)
    planner = diagnostics(data, "planner_node", name)
    solves = [d.number("solve_time_ms") * 1e-3 for _, d in planner if "solve_time_ms" in d]
    replans = sum(d.get("accepted") == "True" for _, d in planner)
    dropped = sum(d.get("accepted") == "False" for _, d in planner)
    mpc = diagnostics(data, "mpc_node", name)
    mpc_solves = [d.number("solve_time_ms") * 1e-3 for _, d in mpc if d.get("solver_status")]
    errors = [d.number("tracking_error_m") for _, d in mpc
              if d.get("mode") in ("tracking", "reference_ended") and d.get("tracking_error_m") not in (None, "nan")]
    run = data.get(RUN_INFO_TOPIC.format(name=name))
    info = json.loads(run[-1][1].data) if run else {}
    p_med, p_95, p_max = _stats(solves)
    m_med, m_95, m_max = _stats(mpc_solves)
    report = {k: last[k] for k in REPORT_MISSION_FIELDS}
    report.update({
        "replans": int(replans), "dropped_replans": int(dropped),
        "planner_solve_time_median_s": p_med, "planner_solve_time_p95_s": p_95,
        "planner_solve_time_max_s": p_max,
        "mpc_solve_time_median_s": m_med, "mpc_solve_time_p95_s": m_95, "mpc_solve_time_max_s": m_max,
        "mpc_tick_interval_p99_s": float(np.percentile(ticks, 99)) if len(ticks) else None,
        "mpc_tick_interval_max_s": float(ticks.max()) if len(ticks) else None,
        "rms_tracking_error_m": float(np.sqrt(np.mean(np.square(errors)))) if errors else None,
        "wall_time_s": info.get("wall_time_s"), "real_time_factor": info.get("real_time_factor"),
        "time_mode": info.get("time_mode"), "planner_executor": info.get("planner_executor"),
        "executor": info.get("executor"),
        "disturbances": info.get("disturbances"),
        "bag_truncated_after_s": data.truncated["after_s"] if data.truncated else None,
        "missions": missions,
    })
    if "note" in last:
        report["note"] = last["note"]
    return report
