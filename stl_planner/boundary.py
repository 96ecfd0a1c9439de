"""Checks at the package's boundaries, free of ROS: what a node accepts from outside, and why not.

Every function here either returns the accepted value or raises `Rejected` (a ValueError) whose
message is the one-line reason the node logs and publishes on /diagnostics; the nodes only wire
these to their subscriptions and timers.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .mission import MissionError, read_text, resolve_mission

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
# resumes that mission's time instead of starting again at 0.
MAX_START_RECORD_CHARS = 4096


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


def verdict(worst: float, best: float) -> str:
    """The verdict from the (worst, best) robustness over every continuation of what was flown:
    satisfied whatever comes next, violated whatever comes next, or not decided by the data."""
    if worst > 0:
        return "satisfied"
    if best <= 0:
        return "violated"
    return "undecided"


class Watchdog:
    """Says when a value that should keep changing (the simulated clock, a message count) has not
    changed for `timeout_s` of wall time. Nothing is stalled while the value is still at `rest`
    (0: a simulator holds its clock at 0 until the first setpoint; that is not a stopped one)."""

    def __init__(self, timeout_s: float = 1.0, rest=0):
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"watchdog timeout must be a positive number of seconds, got {timeout_s}")
        self.timeout = float(timeout_s)
        self.rest = rest
        self.value = None
        self.changed_at: float | None = None     # wall time of the last change
        self.started = False
        self.reported = False                    # the current stall has been reported

    def feed(self, value, wall: float) -> bool:
        """The watched value at wall time `wall`; True if it moves again after a reported stall."""
        if self.value is None:
            self.value, self.changed_at = value, wall
            self.started = value != self.rest
            return False
        if value == self.value:
            return False
        self.started = True
        self.value, self.changed_at = value, wall
        resumed, self.reported = self.reported, False
        return resumed

    def stalled_for(self, wall: float) -> float | None:
        """Seconds of wall time without a change, if more than the timeout; else None."""
        if not self.started or self.changed_at is None:
            return None
        idle = wall - self.changed_at
        return idle if idle > self.timeout else None
