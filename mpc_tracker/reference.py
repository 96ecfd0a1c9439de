"""A reference trajectory indexed by time, as the planner publishes it (MultiDOFJointTrajectory).

The plan's points carry time_from_start relative to header.stamp (the time the plan starts), so
a plan that arrives late is still tracked from where the vehicle should be *now*. Before its
first point the reference is its first point; after its last point it holds the last position
with zero velocity and acceleration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reference:
    stamp: float                 # s, mission/ROS time of time_from_start = 0
    offsets: np.ndarray          # (M,) time_from_start, strictly increasing
    positions: np.ndarray        # (M, 3)
    velocities: np.ndarray       # (M, 3)
    accelerations: np.ndarray    # (M, 3)

    def __post_init__(self):
        M = len(self.offsets)
        if M == 0 or any(a.shape != (M, 3) for a in (self.positions, self.velocities, self.accelerations)):
            raise ValueError("a reference needs M >= 1 points with 3D position, velocity, acceleration")
        if not math.isfinite(self.stamp):
            raise ValueError(f"reference stamp is not finite: {self.stamp}")
        for what, data in (("time_from_start", self.offsets), ("position", self.positions),
                           ("velocity", self.velocities), ("acceleration", self.accelerations)):
            bad = np.flatnonzero(~np.isfinite(data.reshape(M, -1)).all(axis=1))
            if len(bad):
                raise ValueError(f"reference contains non-finite values: {what} of point {int(bad[0])} "
                                 f"({len(bad)} of {M} points)")
        if M > 1 and np.any(np.diff(self.offsets) <= 0):
            raise ValueError("time_from_start must be strictly increasing")

    @classmethod
    def hold(cls, position, stamp: float = 0.0) -> "Reference":
        p = np.asarray(position, float).reshape(1, 3)
        z = np.zeros((1, 3))
        return cls(stamp, np.zeros(1), p, z, z)

    @property
    def end_time(self) -> float:
        return self.stamp + float(self.offsets[-1])

    def sample(self, times: np.ndarray):
        """Positions, velocities, accelerations at absolute times (each (len(times), 3))."""
        tau = np.asarray(times, float) - self.stamp
        after = tau > self.offsets[-1]

        def interp(data):
            return np.stack([np.interp(tau, self.offsets, data[:, j]) for j in range(3)], axis=1)

        p = interp(self.positions)
        v = np.where(after[:, None], 0.0, interp(self.velocities))
        a = np.where(after[:, None], 0.0, interp(self.accelerations))
        return p, v, a


class ReferenceRejected(ValueError):
    """A reference the MPC refuses to fly; str() is the reason."""


def check_reference(ref: Reference, now: float | None, workspace_min, workspace_max, velocity, acceleration,
                    margin_m: float = 0.5, limit_factor: float = 5.0, max_ahead_s: float = 60.0,
                    stale_after_s: float = 1.0) -> Reference:
    """`ref` if it is plausible at time `now`, else ReferenceRejected with the reason.

    Refused: a start more than `max_ahead_s` in the future; a reference that ended more than
    `stale_after_s` before now (older than its own duration: it could only ever be held);
    any point more than `margin_m` outside the workspace box; a velocity or acceleration above
    `limit_factor` times the per-axis limit (plans may exceed the limits briefly, never by that).
    Non-finite values and unordered times are refused by Reference itself. now=None (no clock
    yet, e.g. sim time before the first /clock): stamps are not judged."""
    lo = np.asarray(workspace_min, float) - margin_m
    hi = np.asarray(workspace_max, float) + margin_m
    ahead = -math.inf if now is None else ref.stamp - now
    if ahead > max_ahead_s:
        raise ReferenceRejected(f"reference starts {ahead:.3g} s in the future (stamp {ref.stamp:.3f} s, "
                                f"now {now:.3f} s; at most {max_ahead_s:g} s ahead)")
    if now is not None and now - ref.end_time > stale_after_s:
        raise ReferenceRejected(f"reference ended {now - ref.end_time:.3g} s ago (stamp {ref.stamp:.3f} s, "
                                f"{ref.offsets[-1]:.3g} s long, now {now:.3f} s)")
    outside = np.flatnonzero(np.any((ref.positions < lo) | (ref.positions > hi), axis=1))
    if len(outside):
        k = int(outside[0])
        raise ReferenceRejected(f"reference point {k} at {_fmt(ref.positions[k])} is outside the workspace "
                                f"{_fmt(workspace_min)}..{_fmt(workspace_max)} + {margin_m:g} m "
                                f"({len(outside)} of {len(ref.offsets)} points)")
    for what, data, limit in (("velocity", ref.velocities, velocity), ("acceleration", ref.accelerations, acceleration)):
        bound = limit_factor * np.asarray(limit, float)
        bad = np.flatnonzero(np.any(np.abs(data) > bound, axis=1))
        if len(bad):
            k = int(bad[0])
            raise ReferenceRejected(f"reference point {k} has {what} {_fmt(data[k])}, more than {limit_factor:g}x "
                                    f"the limit {_fmt(limit)}")
    return ref


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"
