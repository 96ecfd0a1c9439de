"""Checks at the package's boundaries, free of ROS: what a node accepts from outside, and why not.

Every function here either returns the accepted value or raises `Rejected` (a ValueError) whose
message is the one-line reason the node logs and publishes on /diagnostics; the nodes only wire
these to their subscriptions and timers.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .mission import MissionError, resolve_mission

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
    missing, unreadable, or not UTF-8 text."""
    try:
        path = resolve_mission(name_or_path)
        data = path.read_bytes()
    except OSError as err:
        raise MissionError(str(name_or_path), "(file)", f"cannot read: {err.strerror or err}") from None
    except ValueError as err:            # e.g. an embedded NUL byte in the name
        raise MissionError(repr(str(name_or_path)), "(file)", f"not a usable file name: {err}") from None
    try:
        return data.decode("utf-8"), path
    except UnicodeDecodeError as err:
        raise MissionError(str(path), "(file)", f"not UTF-8 text (byte 0x{data[err.start]:02x} at "
                                                f"offset {err.start})") from None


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
