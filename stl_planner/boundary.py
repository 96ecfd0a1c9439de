"""Checks at the package's boundaries, free of ROS: what a node accepts from outside, and why not.

Every function here either returns the accepted value or raises `Rejected` (a ValueError) whose
message is the one-line reason the node logs and publishes on /diagnostics; the nodes only wire
these to their subscriptions and timers.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np

from ros_common.boundary import MAX_START_RECORD_CHARS

from .mission import MissionError, load_mission, read_text, resolve_mission
from .separation import PeerPlan

VERDICTS = ("satisfied", "violated", "undecided")


class Rejected(ValueError):
    """An input refused at a boundary; str() is the reason."""


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):.6g}" for v in values) + ")"


def odometry_position(position, stamp: float, now: float, workspace_lo=None, workspace_hi=None,
                      margin: float = 1.0, max_ahead_s: float = 1.0) -> np.ndarray:
    """The position (3,) of an odometry message stamped `stamp`, received at `now`.

    Rejected: non-finite numbers, a stamp more than `max_ahead_s` in the future (a clock that is
    not ours), a position more than `margin` metres outside the workspace box (the mission's
    dimensions; a 2D mission bounds x and y only)."""
    p = np.asarray(position, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise Rejected(f"odometry position is not 3 finite numbers: {_fmt(p)}")
    if not math.isfinite(stamp):
        raise Rejected(f"odometry stamp is not finite: {stamp}")
    if stamp - now > max_ahead_s:
        raise Rejected(f"odometry stamped {stamp - now:.3g} s in the future (stamp {stamp:.3f} s, "
                       f"now {now:.3f} s)")
    if workspace_lo is not None:
        lo, hi = np.asarray(workspace_lo, float), np.asarray(workspace_hi, float)
        d = len(lo)
        outside = np.maximum(lo - p[:d], p[:d] - hi).max()
        if outside > margin:
            raise Rejected(f"odometry position {_fmt(p)} is {outside:.3g} m outside the workspace "
                           f"{_fmt(lo)}..{_fmt(hi)} (more than {margin:g} m)")
    return p


def read_mission_text(name_or_path) -> tuple[str, Path]:
    """The text of a mission file (path or shipped name) and its path; MissionError if it is
    missing, unreadable, or not UTF-8 text (the decoding of mission.load_mission)."""
    try:
        path = resolve_mission(name_or_path)
    except ValueError as err:            # e.g. an embedded NUL byte in the name
        raise MissionError(repr(str(name_or_path)), "(file)", f"not a usable file name: {err}") from None
    return read_text(path), path


# ---------------------------------------------------------------------------- the mission clock
# planner_node latches one record per mission start on /<name>/stl_plan/mission_start (JSON in a
# std_msgs/String): {"mission": name, "mission_sha256": digest of the YAML text, "seq", "start_s"}.
# mpc_node keeps the last one latched too, so a planner restarted after a kill finds it and
# resumes that mission's time instead of starting again at 0. The records' size limit,
# MAX_START_RECORD_CHARS, is ros_common.boundary's: mpc_node keeps records without this module.


def mission_digest(text: str) -> str:
    """What identifies a mission across planner restarts: the SHA-256 of its YAML text."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def start_record(name: str, digest: str, seq: int, start: float) -> str:
    """The record of a mission's time 0 (`digest`: mission_digest of its text)."""
    return json.dumps({"mission": name, "mission_sha256": digest, "seq": int(seq),
                       "start_s": float(start)})


def parse_start_record(data: str) -> dict:
    """A record from the topic, checked; Rejected with the reason if it is not one."""
    if not isinstance(data, str) or len(data) > MAX_START_RECORD_CHARS:
        raise Rejected("mission start record: not a short string")
    try:
        rec = json.loads(data)
    except json.JSONDecodeError as err:
        raise Rejected(f"mission start record: not JSON ({err.msg})") from None
    if not isinstance(rec, dict):
        raise Rejected("mission start record: not a JSON object")
    digest, start, seq, name = (rec.get(k) for k in ("mission_sha256", "start_s", "seq", "mission"))
    if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
        raise Rejected("mission start record: mission_sha256 is not a SHA-256 hex digest")
    if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start):
        raise Rejected(f"mission start record: start_s is not a finite number: {start!r}")
    if isinstance(seq, bool) or not isinstance(seq, int) or seq < 1:
        raise Rejected(f"mission start record: seq is not a positive integer: {seq!r}")
    if not isinstance(name, str):
        raise Rejected("mission start record: mission is not a name")
    return {"mission": name, "mission_sha256": digest, "seq": seq, "start_s": float(start)}


def resumed_start(records, digest: str, now: float, horizon: float = math.inf,
                  tolerance_s: float = 1e-6) -> float | None:
    """The mission time 0 to resume for the mission with this digest: the latest recorded start
    of that very text whose mission is still running at `now` (start <= now <= start + horizon;
    a start after now, or one a horizon or more ago, is another clock's or a finished run), or
    None."""
    starts = [r["start_s"] for r in records if r["mission_sha256"] == digest
              and r["start_s"] <= now + tolerance_s and now - r["start_s"] <= horizon]
    return max(starts) if starts else None


def whole_number_argument(name: str, low: int, accepts: str = "a whole number"):
    """An argparse type: a whole number >= low (`accepts` says what the argument takes)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {accepts}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{name} must be >= {low}, got {value}")
        return value
    return parse


def verdict(worst: float, best: float) -> str:
    """The verdict from the (worst, best) robustness over every continuation of what was flown:
    satisfied whatever comes next, violated whatever comes next, or not decided by the data."""
    if worst > 0:
        return "satisfied"
    if best <= 0:
        return "violated"
    return "undecided"


def mission_limits(name_or_path) -> dict:
    """What a node that flies a mission without planning it needs of it (mpc_node's `mission`,
    through the entry point ros_common.mission_limits): {"dim", "workspace_min",
    "workspace_max" (dim numbers each), "velocity", "acceleration" (m/s, m/s^2)};
    MissionError if it does not load."""
    m = load_mission(resolve_mission(name_or_path))
    return {"dim": m.dim, "workspace_min": m.workspace.lo.tolist(), "workspace_max": m.workspace.hi.tolist(),
            "velocity": float(m.limits.velocity), "acceleration": float(m.limits.acceleration)}


# --------------------------------------------------------------------------- fleets: peers' plans
PEER_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*\Z")
PEER_MAX_AHEAD_S = 1.0   # a peer's plan stamped further in the future is on another clock


def parse_peers(text: str, own: str = "") -> tuple[str, ...]:
    """The `peers` parameter: namespaces separated by commas or spaces ('cf2,cf3', '[cf2, cf3]'),
    each a ROS name without the leading slash; ParameterError naming a bad one, a repeated one,
    or the vehicle's own name."""
    names = [n.strip().strip("/") for n in text.strip().strip("[]").replace(",", " ").split()]
    for name in names:
        if not PEER_NAME.match(name):
            raise ValueError(f"parameter peers: {name!r} is not a namespace (letters, digits, _ and /)")
        if name == own:
            raise ValueError(f"parameter peers: {name!r} is this vehicle itself")
    if len(set(names)) != len(names):
        raise ValueError(f"parameter peers: a namespace is given twice in {text!r}")
    return tuple(names)


def peer_plan(name: str, frame_id: str, stamp: float, offsets, positions, frame: str,
              now: float | None = None, max_ahead_s: float = PEER_MAX_AHEAD_S) -> PeerPlan:
    """A peer's published plan as a PeerPlan on the shared clock: times stamp + time_from_start
    (ROS time, both on /clock), world positions (M, 3). in_mission_time() then shifts it to this
    planner's mission time. Rejected with the reason: another frame than ours, no points,
    non-finite numbers, times that do not increase, a stamp more than max_ahead_s after `now`
    (None: not judged, no clock yet)."""
    offsets = np.asarray(offsets, float).reshape(-1)
    positions = np.asarray(positions, float)
    if frame_id != frame:
        raise Rejected(f"peer {name}: plan in frame {frame_id!r}, expected {frame!r}")
    if offsets.size == 0:
        raise Rejected(f"peer {name}: plan without points")
    if not math.isfinite(stamp):
        raise Rejected(f"peer {name}: plan stamp is not finite: {stamp}")
    if now is not None and stamp - now > max_ahead_s:
        raise Rejected(f"peer {name}: plan stamped {stamp - now:.3g} s in the future (stamp {stamp:.3f} s, "
                       f"now {now:.3f} s)")
    try:
        return PeerPlan(name, stamp + offsets, positions)
    except ValueError as err:          # shape, non-finite values, unordered times
        raise Rejected(str(err)) from None


def in_mission_time(plan: PeerPlan, mission_start: float, dim: int) -> PeerPlan:
    """A peer's plan (ROS times, world 3D) in this planner's mission time and dimensions (a 2D
    mission compares in the plane it flies in)."""
    return PeerPlan(plan.name, plan.times - mission_start, plan.positions[:, :dim])
