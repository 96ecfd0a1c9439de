"""Read recorded flights back (no ROS needed) and compute the mission metrics from them.

`read_bag` opens a rosbag2 directory (metadata.yaml + .mcap) with rosbags' AnyReader, or a bare
.mcap file with the mcap reader, and deserialises with rosbags' ROS 2 Jazzy typestore.
`flight_metrics` computes the fields of the mission report from the recorded messages alone:
stl-mission writes its report with this same function, so `stl-analyze` on its bag gives the
same numbers.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import spec as stl
from .mission import Mission, mission_from_yaml
from .robustness import SampledTrajectory, box_robustness, robustness
from .ros_messages import to_seconds

RUN_INFO_TOPIC = "/{name}/stl_plan/run_info"   # std_msgs/String JSON written by stl-mission


class BagError(ValueError):
    """A bag that cannot be analysed: missing, truncated, or without the needed topics."""


@dataclass
class BagData:
    path: Path
    messages: dict = field(default_factory=dict)    # topic -> list of (log time ns, message)
    types: dict = field(default_factory=dict)       # topic -> message type name

    def get(self, topic: str) -> list:
        return self.messages.get(topic, [])

    def require(self, topic: str) -> list:
        msgs = self.get(topic)
        if not msgs:
            raise BagError(f"{self.path}: no messages on {topic}")
        return msgs


def read_bag(path, topics: set | None = None, first_only: set = frozenset()) -> BagData:
    """Messages of `topics` (all if None); of the topics in `first_only` only the first one."""
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    data = BagData(path)
    try:
        if path.is_dir() or (path.suffix == ".mcap" and (path.parent / "metadata.yaml").exists()):
            from rosbags.highlevel import AnyReader

            root = path if path.is_dir() else path.parent
            with AnyReader([root], default_typestore=typestore) as reader:
                conns = [c for c in reader.connections if topics is None or c.topic in topics]
                for conn in conns:
                    data.types[conn.topic] = conn.msgtype
                for conn, stamp, raw in reader.messages(connections=[c for c in conns if c.topic not in first_only]):
                    data.messages.setdefault(conn.topic, []).append((stamp, reader.deserialize(raw, conn.msgtype)))
                for conn in [c for c in conns if c.topic in first_only]:
                    for _, stamp, raw in reader.messages(connections=[conn]):
                        data.messages[conn.topic] = [(stamp, reader.deserialize(raw, conn.msgtype))]
                        break
        else:
            from mcap.reader import make_reader

            with open(path, "rb") as handle:
                for schema, channel, message in make_reader(handle).iter_messages(
                        topics=sorted(topics) if topics else None):
                    data.types[channel.topic] = schema.name
                    if channel.topic in first_only and channel.topic in data.messages:
                        continue
                    msg = typestore.deserialize_cdr(message.data, schema.name)
                    data.messages.setdefault(channel.topic, []).append((message.log_time, msg))
    except BagError:
        raise
    except Exception as err:  # a truncated or foreign file: one line, no traceback
        raise BagError(f"{path}: cannot read the bag ({type(err).__name__}: {err})") from None
    return data


def metric_topics(name: str = "cf1") -> tuple[set, set]:
    """What flight_metrics reads: (topics, topics of which the first message suffices)."""
    first = {f"/{name}/reference_trajectory"}
    return {f"/{name}/pose", "/diagnostics", f"/{name}/stl_plan/mission_active",
            RUN_INFO_TOPIC.format(name=name)} | first, first


def stamp_s(msg) -> float:
    return to_seconds(msg.header.stamp)


def mission_from_bag(data: BagData, name: str = "cf1") -> Mission:
    msgs = data.get(f"/{name}/stl_plan/mission_active")
    if not msgs:
        raise BagError(f"{data.path}: the bag holds no mission (/{name}/stl_plan/mission_active); "
                       "pass --mission FILE")
    return mission_from_yaml(msgs[-1][1].data, f"{data.path} (recorded mission)")


def diagnostics(data: BagData, node: str, name: str = "cf1") -> list[tuple[float, dict]]:
    """(stamp, key-value dict) of one node's DiagnosticStatus entries, in order."""
    out = []
    for _, msg in data.get("/diagnostics"):
        for st in msg.status:
            if st.name == f"{name}/{node}":
                out.append((stamp_s(msg), {kv.key: kv.value for kv in st.values}))
    return out


def mission_start(data: BagData, name: str = "cf1") -> float:
    """ROS time of mission time 0: the stamp of the first plan."""
    return stamp_s(data.require(f"/{name}/reference_trajectory")[0][1])


def flown_trajectory(data: BagData, mission: Mission, name: str = "cf1",
                     dims: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mission times and positions (the mission's dimensions, or `dims`) from /<name>/pose."""
    t0 = mission_start(data, name)
    poses = data.require(f"/{name}/pose")
    times = np.array([stamp_s(m) - t0 for _, m in poses])
    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in poses])
    keep = times >= -1e-9
    return times[keep], pos[keep, :dims or mission.dim]


def _stats(values) -> tuple:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if not len(v):
        return None, None, None
    return float(np.median(v)), float(np.percentile(v, 95)), float(v.max())


def flight_metrics(data: BagData, mission: Mission, name: str = "cf1") -> dict:
    """The mission report's fields, from the recorded messages alone."""
    times, pos = flown_trajectory(data, mission, name)
    rho = robustness(mission.formula, SampledTrajectory(times, pos), mission.regions)
    _, avoid = stl.split_avoidance(mission.fragment)
    obstacles = [mission.regions[a.region] for t in avoid for a in stl.atoms(t.state)]
    clearance = (float(min((-box_robustness(pos, b.lo, b.hi)).min() for b in obstacles))
                 if obstacles else None)
    planner = diagnostics(data, "planner_node", name)
    solves = [float(d["solve_time_ms"]) * 1e-3 for _, d in planner if "solve_time_ms" in d]
    replans = sum(d.get("accepted") == "True" for _, d in planner)
    dropped = sum(d.get("accepted") == "False" for _, d in planner)
    mpc = diagnostics(data, "mpc_node", name)
    mpc_solves = [float(d["solve_time_ms"]) * 1e-3 for _, d in mpc if d.get("solver_status")]
    errors = [float(d["tracking_error_m"]) for _, d in mpc
              if d.get("mode") in ("tracking", "reference_ended") and d.get("tracking_error_m") not in (None, "nan")]
    run = data.get(RUN_INFO_TOPIC.format(name=name))
    info = json.loads(run[-1][1].data) if run else {}
    p_med, p_95, p_max = _stats(solves)
    m_med, m_95, m_max = _stats(mpc_solves)
    return {
        "mission": mission.name, "satisfied": bool(rho > 0), "robustness": float(rho),
        "min_obstacle_clearance": clearance, "replans": int(replans), "dropped_replans": int(dropped),
        "planner_solve_time_median_s": p_med, "planner_solve_time_p95_s": p_95,
        "planner_solve_time_max_s": p_max,
        "mpc_solve_time_median_s": m_med, "mpc_solve_time_p95_s": m_95, "mpc_solve_time_max_s": m_max,
        "rms_tracking_error_m": float(np.sqrt(np.mean(np.square(errors)))) if errors else None,
        "flight_time_s": float(times[-1]) if len(times) else 0.0,
        "wall_time_s": info.get("wall_time_s"), "real_time_factor": info.get("real_time_factor"),
        "time_mode": info.get("time_mode"),
    }
