"""A fleet's flight judged from its bag alone (stl-analyze of a fleet bag; the report of
stl-mission --fleet): each vehicle's report, the smallest distance between any two of them,
and the fleet report combining them (see stl_planner.fleet for its fields). No rclpy here, so
that stl-analyze does not start ROS's threads (analyze.beside forks)."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from .analysis import BagData, BagError, diagnostics, flight_metrics, metric_topics, pose_table, read_bag
from .separation import DEFAULT_SEPARATION_M

FLEET_INFO_TOPIC = "/stl_fleet/run_info"      # std_msgs/String JSON: namespaces, separation_m
VERDICT_ORDER = ("satisfied", "undecided", "violated")      # worst last


def vehicle_poses(data: BagData, ns: str) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [s] (increasing) and world positions (K, 3) of /<ns>/pose."""
    if not data.get(f"/{ns}/pose"):
        return np.zeros(0), np.zeros((0, 3))
    t, p = pose_table(data, ns)           # (decoded once per bag: each vehicle's analysis reads them too)
    order = np.argsort(t, kind="stable")
    return t[order], p[order]


def min_separation(data: BagData, namespaces) -> tuple[float | None, tuple | None, float | None]:
    """(the smallest distance between any two vehicles' recorded positions at the same moment,
    that pair, that time [s]); each pair compared at both vehicles' pose stamps within the time
    they both flew, the other one's position joined linearly between its samples. (None, None,
    None) with fewer than two vehicles recorded."""
    tracks = {ns: vehicle_poses(data, ns) for ns in namespaces}
    tracks = {ns: tp for ns, tp in tracks.items() if len(tp[0])}
    best, pair, when = math.inf, None, None
    names = list(tracks)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (ta, pa), (tb, pb) = tracks[a], tracks[b]
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            if hi < lo:
                continue
            for (t1, p1), (t2, p2) in (((ta, pa), (tb, pb)), ((tb, pb), (ta, pa))):
                keep = (t1 >= lo) & (t1 <= hi)
                if not keep.any():
                    continue
                ts = t1[keep]
                other = np.stack([np.interp(ts, t2, p2[:, j]) for j in range(3)], axis=1)
                d = np.linalg.norm(p1[keep] - other, axis=1)
                k = int(np.argmin(d))
                if d[k] < best:
                    best, pair, when = float(d[k]), (a, b), float(ts[k])
    return (best, pair, when) if pair is not None else (None, None, None)


def fleet_topics(namespaces) -> tuple[set, set]:
    topics, first = set(), set()
    for ns in namespaces:
        t, f = metric_topics(ns)
        topics |= t
        first |= f
    return topics | {FLEET_INFO_TOPIC}, first


def _worst(values, pick=min):
    values = [v for v in values if v is not None]
    return pick(values) if values else None


def recorded_separation(data: BagData, namespaces) -> tuple[float, str]:
    """(the separation a fleet flew with, where it comes from) for a bag without the fleet's
    run_info (ros2 bag record of fleet.launch.py, or a bag cut short): the largest separation_m
    its planners report in their diagnostics, else planner_node's default, said as such."""
    reported = []
    for ns in namespaces:
        last = next((d for _, d in reversed(diagnostics(data, "planner_node", ns)) if "separation_m" in d), None)
        if last is None:
            continue
        value = last.number("separation_m")
        if not (math.isfinite(value) and value > 0):    # (planner_node's parameter is > 0)
            raise BagError(f"{last.where}: separation_m = {last['separation_m']!r} is not a distance > 0")
        reported.append(value)
    if reported:
        return max(reported), "planner diagnostics"
    return DEFAULT_SEPARATION_M, "planner_node default (not recorded)"


def combine(vehicles: list, name: str, separation_m: float, min_sep,
            separation_source: str = "run_info") -> dict:
    """The fleet report from the vehicles' reports (see the module docstring)."""
    d_min, pair, when = min_sep
    separation_ok = None if d_min is None else bool(d_min >= separation_m)
    verdict = max((v["verdict"] for v in vehicles), key=VERDICT_ORDER.index)
    if separation_ok is False:
        verdict = "violated"       # G (distance >= separation) broken: whatever comes next
    first = vehicles[0]
    report = {
        "mission": name, "verdict": verdict,
        "satisfied": all(v["satisfied"] for v in vehicles) and separation_ok is not False,
        "robustness": _worst(v["robustness"] for v in vehicles),
        "robustness_worst": _worst(v["robustness_worst"] for v in vehicles),
        "robustness_best": _worst(v["robustness_best"] for v in vehicles),
        "time_bound_s": _worst((v["time_bound_s"] for v in vehicles), max),
        "min_obstacle_clearance": _worst(v["min_obstacle_clearance"] for v in vehicles),
        "flight_time_s": _worst(v["flight_time_s"] for v in vehicles),
        "planned": all(v["planned"] for v in vehicles),
        "replans": sum(v["replans"] for v in vehicles),
        "dropped_replans": sum(v["dropped_replans"] for v in vehicles),
    }
    for key in ("planner_solve_time_median_s", "planner_solve_time_p95_s", "planner_solve_time_max_s",
                "mpc_solve_time_median_s", "mpc_solve_time_p95_s", "mpc_solve_time_max_s",
                "mpc_tick_interval_p99_s", "mpc_tick_interval_max_s", "rms_tracking_error_m"):
        report[key] = _worst((v.get(key) for v in vehicles), max)
    for key in ("wall_time_s", "real_time_factor", "time_mode", "planner_executor", "executor", "disturbances",
                "bag_truncated_after_s"):
        report[key] = first.get(key)
    report["missions"] = [{"namespace": v["namespace"], **m} for v in vehicles for m in v["missions"]]
    notes = [f"{v['namespace']}: {v['note']}" for v in vehicles if v.get("note")]
    if notes:
        report["note"] = "; ".join(notes)
    report.update({"separation_m": float(separation_m), "separation_source": separation_source,
                   "min_separation_m": d_min,
                   "min_separation_pair": list(pair) if pair else None, "min_separation_time_s": when,
                   "separation_ok": separation_ok, "vehicles": vehicles})
    return report


def fleet_metrics(data: BagData, namespaces, separation_m: float, name: str = "fleet",
                  fallbacks: dict | None = None) -> dict:
    """The fleet report from the recorded messages alone."""
    vehicles = [{"namespace": ns, **flight_metrics(data, name=ns, fallback=(fallbacks or {}).get(ns))}
                for ns in namespaces]
    return combine(vehicles, name, separation_m, min_separation(data, namespaces))


def bag_topics(path) -> set:
    """The topics of a bag, from its metadata.yaml or its MCAP summary, without reading messages;
    if neither is there (the recorder killed before it wrote them, at its close), the topics of
    the messages that can be read (read_bag's recovery of a cut file); empty if none can."""
    path = Path(path)
    root = path if path.is_dir() else path.parent
    meta = root / "metadata.yaml"
    if meta.exists():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            return {t["topic_metadata"]["name"] for t in info.get("topics_with_message_count", [])}
        except (OSError, yaml.YAMLError, KeyError, TypeError):
            pass
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    topics = set()
    for mcap in ([path] if path.is_file() else sorted(root.glob("*.mcap"))):
        try:
            with open(mcap, "rb") as handle:
                summary = make_reader(handle).get_summary()
        except (OSError, McapError):
            continue
        if summary is not None:
            topics |= {c.topic for c in summary.channels.values()}
    if not topics:
        try:
            topics = set(read_bag(path).messages)
        except BagError:
            pass
    return topics


def recorded_fleet(path) -> dict | None:
    """The fleet recorded in a bag ({"name", "namespaces", "separation_m"}), or None for a bag of
    one vehicle: a bag stl-mission --fleet wrote (its FLEET_INFO_TOPIC), or one with the
    mission_active topic of several namespaces (e.g. ros2 bag record of fleet.launch.py, or a
    fleet's bag cut short before its FLEET_INFO_TOPIC, written at the end; separation_m is then
    None: the analysis takes it from the planners' diagnostics, recorded_separation)."""
    topics = bag_topics(path)
    if FLEET_INFO_TOPIC in topics:
        try:
            info = read_bag(path, {FLEET_INFO_TOPIC}).get(FLEET_INFO_TOPIC)
        except BagError:     # cut short before it (it is written at the end): the topics say who flew
            info = None
        if info:
            return json.loads(info[-1][1].data)
    namespaces = sorted(t.split("/")[1] for t in topics
                        if t.count("/") == 3 and t.endswith("/stl_plan/mission_active"))
    if len(namespaces) < 2:
        return None
    root = Path(path) if Path(path).is_dir() else Path(path).parent
    return {"name": root.name, "namespaces": namespaces, "separation_m": None}    # (recorded_separation)


def print_fleet_summary(r: dict, out=None):
    from .analyze import verdict_line
    from .mission_runner import print_summary

    out = out or sys.stdout
    print_summary({**r, "missions": []}, out)
    d = r["min_separation_m"]
    if d is None:
        print(f"  separation: - (fewer than two vehicles recorded), required {r['separation_m']:g} m{_source(r)}",
              file=out)
    else:
        print(f"  separation: min {d:.3f} m between {' and '.join(r['min_separation_pair'])} at "
              f"{r['min_separation_time_s']:.2f} s (required {r['separation_m']:g} m{_source(r)}: "
              f"{'ok' if r['separation_ok'] else 'VIOLATED'})", file=out)
    for v in r["vehicles"]:
        print(f"  {v['namespace']}: {verdict_line(v)}; {v['replans']} replans, min obstacle clearance "
              f"{'-' if v['min_obstacle_clearance'] is None else format(v['min_obstacle_clearance'], '.3f') + ' m'}",
              file=out)


def _source(r: dict) -> str:
    """Where a report's required separation came from, unless the run's own record."""
    source = r.get("separation_source", "run_info")
    return "" if source == "run_info" else f", {source}"


def analyze_fleet(bag, out=None, fleet: dict | None = None, stream=None) -> dict:
    """stl-analyze of a fleet bag: each vehicle's figures and metrics.json in <out>/<namespace>,
    the fleet's metrics.json in <out>; the fleet report, fleet_metrics' from the same messages.
    The bag is read once for every vehicle (analyze.read_for_analysis), and the fleet report
    combines the reports their analyses computed."""
    from .analyze import analyze, read_for_analysis

    fleet = fleet or recorded_fleet(bag)
    namespaces = fleet["namespaces"]
    out = Path(out) if out else (Path(bag) if Path(bag).is_dir() else Path(bag).parent) / "analysis"
    data = read_for_analysis(bag, namespaces)
    vehicles = [{"namespace": ns, **analyze(bag, None, out / ns, name=ns, data=data)} for ns in namespaces]
    if fleet.get("separation_m") is not None:
        separation_m, source = fleet["separation_m"], "run_info"
    else:
        separation_m, source = recorded_separation(data, namespaces)
    metrics = combine(vehicles, fleet.get("name", "fleet"), separation_m, min_separation(data, namespaces), source)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    print_fleet_summary(metrics, stream)
    print(f"  each vehicle's figures and metrics.json in {out}/<namespace>, the fleet's metrics.json in {out}",
          file=stream or sys.stdout)
    return metrics
