"""A reference trajectory indexed by time, as the planner publishes it (MultiDOFJointTrajectory).

The plan's points carry time_from_start relative to header.stamp (the time the plan starts), so
a plan that arrives late is still tracked from where the vehicle should be *now*. Before its
first point the reference is its first point; after its last point it holds the last position
with zero velocity and acceleration.

Between points the reference is interpolated as the planner's spline is made: positions by the
cubic Hermite curve through the points with their velocities as tangents, velocities likewise
with the accelerations as tangents, accelerations linearly. That is exact for a cubic between
two points (a Catmull-Rom segment; the planner puts a point on every control point's time), so
the points can be far apart (the planner sends one every 0.1 s, five MPC steps) and the MPC
still sees the plan itself. Points without velocities (or accelerations) are interpolated
linearly instead: a zero that was never sent is no tangent.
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
    velocities_given: bool = True       # the velocities are the positions' derivative (tangents)
    accelerations_given: bool = True    # the accelerations are the velocities' derivative
    frame: str = ""                     # header.frame_id, where the reader knows it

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
        """Positions, velocities, accelerations at absolute times (each (len(times), 3)); see the
        module docstring for the interpolation."""
        tau = np.asarray(times, float) - self.stamp
        n = len(tau)
        if len(self.offsets) == 1:
            p = np.repeat(self.positions, n, axis=0)
            after = (tau > self.offsets[0])[:, None]
            return (p, np.where(after, 0.0, np.repeat(self.velocities, n, axis=0)),
                    np.where(after, 0.0, np.repeat(self.accelerations, n, axis=0)))
        off = self.offsets
        k = np.clip(np.searchsorted(off, tau, side="right") - 1, 0, len(off) - 2)
        h = (off[k + 1] - off[k])[:, None]
        s = np.clip((tau - off[k])[:, None] / h, 0.0, 1.0)
        P, V, A = self.positions, self.velocities, self.accelerations
        P0, P1, V0, V1, A0, A1 = P[k], P[k + 1], V[k], V[k + 1], A[k], A[k + 1]
        a = A0 + s * (A1 - A0)
        basis = hermite_basis(s, h)
        v = hermite(V0, V1, A0, A1, basis) if self.accelerations_given else V0 + s * (V1 - V0)
        p = hermite(P0, P1, V0, V1, basis) if self.velocities_given else P0 + s * (P1 - P0)
        after = (tau > off[-1])[:, None]
        if after.any():
            return p, np.where(after, 0.0, v), np.where(after, 0.0, a)
        return p, v, a


def hermite_basis(s, h):
    """The cubic Hermite basis at fraction s of an interval of duration h (the tangent terms
    times h): for hermite()."""
    s2 = s * s
    s3 = s2 * s
    return 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, 3 * s2 - 2 * s3, (s3 - s2) * h


def hermite(y0, y1, m0, m1, basis):
    """The cubic Hermite curve from y0 to y1 with tangents m0, m1 (per second), with the basis
    of hermite_basis(s, h): at fraction s of an interval of duration h."""
    b0, b1, b2, b3 = basis
    return b0 * y0 + b1 * m0 + b2 * y1 + b3 * m1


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


# CDR (little-endian, XCDR1, as rmw_fastrtps writes it) of a MultiDOFJointTrajectoryPoint with
# one transform, one velocity and one acceleration, starting 8-aligned: offsets in the point
_POINT = {"n_transforms": 0, "translation": 8, "n_velocities": 64, "velocity": 72,
          "n_accelerations": 120, "acceleration": 128, "sec": 176, "nanosec": 180}
_POINT_SIZE = 184


def reference_from_cdr(raw) -> Reference | None:
    """The reference in a serialised trajectory_msgs/MultiDOFJointTrajectory, read with numpy
    without building a Python object per point (~50 ms for a 2,500-point plan through rclpy's
    deserialisation, in the control thread: a missed tick per replan). Only the layout the
    planner publishes is read here (one transform, velocity and acceleration per point, little
    endian); for anything else, or bytes that do not hold a whole message, None: the caller then
    deserialises the message the ordinary way, which also names what is wrong with it.
    ValueError (from Reference) for non-finite values or unordered times."""
    raw = bytes(raw)
    if len(raw) < 8 or raw[0] != 0 or raw[1] != 1:       # encapsulation: CDR, little endian
        return None
    body = memoryview(raw)[4:]                             # alignment counts from here
    size = len(body)

    def align(offset, n):
        return (offset + n - 1) // n * n

    def u32(offset):
        if offset + 4 > size:
            raise IndexError(offset)
        return int.from_bytes(body[offset:offset + 4], "little")

    try:
        sec = int.from_bytes(body[0:4], "little", signed=True)
        nanosec = u32(4)
        frame_size = u32(8)                                # frame_id: length (with its NUL), bytes
        offset = 12 + frame_size
        offset = align(offset, 4)
        n_joints, offset = u32(offset), offset + 4
        for _ in range(n_joints):
            offset = align(offset, 4)
            offset += 4 + u32(offset)
        offset = align(offset, 4)
        n_points, offset = u32(offset), offset + 4
    except IndexError:
        return None
    if n_points == 0:
        return None
    # every point after the first starts 8-aligned and is _POINT_SIZE bytes long; a first point
    # starting 4 bytes off alignment has no padding after its count, so it is the same as an
    # aligned point starting 4 bytes earlier, except for where its count is
    first = offset - offset % 8
    if first + n_points * _POINT_SIZE > size:
        return None
    u4 = np.frombuffer(body, dtype="<u4", count=size // 4)
    f8 = np.frombuffer(body, dtype="<f8", count=size // 8)
    i4 = u4.view("<i4")
    starts = first + _POINT_SIZE * np.arange(n_points)
    cols = {name: starts + off for name, off in _POINT.items()}
    cols["n_transforms"][0] = offset
    counts = np.stack([u4[cols["n_transforms"] // 4], u4[cols["n_velocities"] // 4],
                       u4[cols["n_accelerations"] // 4]])
    if np.any(counts != 1):
        return None

    def triples(field):
        idx = cols[field] // 8
        return np.stack([f8[idx], f8[idx + 1], f8[idx + 2]], axis=1)

    offsets = i4[cols["sec"] // 4].astype(float) + u4[cols["nanosec"] // 4] * 1e-9
    frame = bytes(body[12:12 + max(frame_size - 1, 0)]).decode("utf-8", "replace")
    return Reference(sec + nanosec * 1e-9, offsets, triples("translation"), triples("velocity"),
                     triples("acceleration"), frame=frame)
