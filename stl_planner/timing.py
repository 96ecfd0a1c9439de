"""How a plan's control points get their time stamps: one object per spline kind and timing.

The planner asks each of these the same four things (thesis chapter 4 and section 3.2):
its decision variables, the segment durations, a sound container ("hull") of every segment for
the always-encodings (4.11)-(4.13), and the constraints that keep the spline within the
mission's per-axis velocity and acceleration limits.

* `CentripetalTiming` (Catmull-Rom, the thesis's method): durations by (4.2) with one fixed gamma,
  hulls of half-width L/4 around the chord (2.48), no limit constraints (gamma is chosen from
  the limits, so they hold only statistically).
* `FreeTiming` (Catmull-Rom, our default): the N-1 segment durations are variables, pulled
  lightly towards a reference; every
  segment's Bezier control polygon is its hull (sound for any timing); the spline starts at the
  given velocity and comes to rest at its last point; velocity is bounded on the control points
  of the derivative's Bezier form split in two (a sound bound) and acceleration at both ends of
  each segment (exact: it is linear along a cubic segment).
* `HermiteTiming` (free tangents): as `FreeTiming`, and the velocities at the interior control
  points are variables too, so the spline is a cubic Hermite spline rather than Catmull-Rom
  (whose tangents are fixed by the neighbouring points and their times). Its hulls and limit
  rows are FreeTiming's, on its own tangents. A segment can then start and end at the speeds a
  tight deadline needs; Catmull-Rom's tangents are its starting point.
* `RestToRestTiming`: durations are variables, segments are straight (their chords are their
  hulls), limits by (2.34)/(2.35).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .splines import CENTRIPETAL_BETA, catmull_rom_tangents, hermite_bezier, hermite_point, minimum_jerk_point

MIN_DURATION_S = 0.1    # (3.30d): the shortest segment a plan may have


@dataclass(frozen=True)
class SegmentHull:
    """A convex set containing one segment: conv(points) grown by `inflate` metres per axis."""
    points: list
    inflate: object = 0.0


@dataclass
class Constraint:
    expr: object
    lower: float
    upper: float


class Timing:
    name = ""
    spline = ""
    has_duration_variables = True
    keeps_first_arrival = False    # online: reuse the previous plan's arrival at the next point
    tight_hulls = False            # hulls close to the segment: then safety joins the objective

    def __init__(self, limits, delta: float):
        self.limits, self.delta = limits, delta

    def durations(self, q, lengths, T, first_dt, fix_first) -> list:
        return [T[i] for i in range(len(q) - 1)]

    def variable_bounds(self, count: int, horizon: float):
        return np.full(count, MIN_DURATION_S), np.full(count, horizon)

    def regularization(self, T, T_ref):
        return 0.0

    def hulls(self, q, times, durations, lengths, v0) -> list[SegmentHull]:
        raise NotImplementedError

    def limit_constraints(self, q, durations, v0) -> list[Constraint]:
        return []

    def boundary(self, start_velocity):
        """(start_velocity, end_velocity) of the numeric spline (None: mirrored end points)."""
        return None, None

    def tangent_variables(self, d: int, count: int):
        """The tangent decision variables (d x count, count = N - 2 interior control points);
        none unless the tangents are free."""
        return ca.SX.sym("M", d, 0)

    def initial_tangents(self, points, durations, v0) -> np.ndarray:
        """Starting values of `tangent_variables` for a guess, column by column."""
        return np.zeros(0)

    def contained_tangents(self, points, durations, tangents, lo, hi) -> np.ndarray:
        """`tangents` (the values of `tangent_variables`) moved as little as they need for every
        inner Bezier point of the segments to lie in the box [lo, hi]; unchanged where the
        tangents are not free."""
        return tangents

    def scale_guess(self, points, durations, v0) -> np.ndarray:
        return durations

    def limit_ratios(self, spline) -> np.ndarray | None:
        """Per segment, how far the numeric spline is outside the limits as its limit rows
        bound them (<= 1: within), for slowing down an iterate just outside them; None if this
        timing cannot say."""
        return None

    def positions(self, q, times, durations, v0, fractions) -> list:
        """[(time, position)] of the spline at each fraction of every segment (symbolic): where
        fleets check their separation from other vehicles' plans (separation.py)."""
        return [(times[i] + s * durations[i], self._point(q, times, durations, v0, i, s))
                for i in range(len(q) - 1) for s in fractions]

    def _point(self, q, times, durations, v0, i, s):
        raise NotImplementedError


class CentripetalTiming(Timing):
    name, spline = "centripetal", "catmull_rom"
    has_duration_variables = False
    keeps_first_arrival = True

    def __init__(self, limits, delta: float, gamma: float):
        super().__init__(limits, delta)
        self.gamma = gamma

    def durations(self, q, lengths, T, first_dt, fix_first) -> list:
        out = [self.gamma * L ** CENTRIPETAL_BETA for L in lengths]      # (4.2)
        # an online replan keeps the previous plan's arrival time at the next point: re-timing
        # the partly flown segment by (4.2) would give gamma*sqrt(L - x), more than the time left
        out[0] = fix_first * first_dt + (1 - fix_first) * out[0]
        return out

    def hulls(self, q, times, durations, lengths, v0) -> list[SegmentHull]:
        return [SegmentHull([q[i], q[i + 1]], lengths[i] / 4.0) for i in range(len(q) - 1)]   # (2.48)

    def _point(self, q, times, durations, v0, i, s):
        m = catmull_rom_tangents(q[max(i - 1, 0):i + 3], times[max(i - 1, 0):i + 3])
        j = 1 if i > 0 else 0          # (mirrored end points, as the numeric spline)
        return hermite_point(q[i], q[i + 1], m[j], m[j + 1], durations[i], s)


class FreeTiming(Timing):
    """Segment durations are variables. The robustness is nearly flat in them wherever no
    deadline is close, and IPOPT then wanders along those flat directions (measured: plans
    three times slower than their guess); a light pull of every duration towards a reference
    (the guess's, or the previous plan's) keeps the problem well posed, so time stamps move only
    where the formula or the limits ask for it."""
    name, spline = "free", "catmull_rom"
    tight_hulls = True
    REGULARIZATION = 1e-3     # objective weight of mean((T_i/T_ref_i - 1)^2), metres

    def regularization(self, T, T_ref):
        return self.REGULARIZATION * ca.sumsqr(T / T_ref - 1) / max(T.numel(), 1)

    def _tangents(self, q, durations, v0):
        times = [0.0]
        for dur in durations:
            times.append(times[-1] + dur)
        return catmull_rom_tangents(q, times, v0, ca.DM.zeros(q[0].shape[0]))

    def hulls(self, q, times, durations, lengths, v0) -> list[SegmentHull]:
        m = self._tangents(q, durations, v0)
        return [SegmentHull(hermite_bezier(q[i], q[i + 1], m[i], m[i + 1], durations[i]))
                for i in range(len(q) - 1)]

    def positions(self, q, times, durations, v0, fractions) -> list:
        m = self._tangents(q, durations, v0)
        return [(times[i] + s * durations[i], hermite_point(q[i], q[i + 1], m[i], m[i + 1], durations[i], s))
                for i in range(len(q) - 1) for s in fractions]

    def limit_constraints(self, q, durations, v0) -> list[Constraint]:
        v, a = self.limits.velocity, self.limits.acceleration
        m = self._tangents(q, durations, v0)
        rows = []
        for i in range(len(q) - 1):
            T, dq = durations[i], q[i + 1] - q[i]
            # the velocity is a quadratic Bezier with control points m_i, 3 dq/T - m_i - m_{i+1},
            # m_{i+1}; split at s = 1/2 its two control polygons bound it soundly and 4x tighter
            # (exactly, for a segment that starts and ends at rest)
            speeds = ([m[i]] if i > 0 else []) + halved_quadratic(m[i], 3 * dq / T - m[i] - m[i + 1], m[i + 1])
            accels = [6 * dq / T ** 2 - (4 * m[i] + 2 * m[i + 1]) / T,
                      -6 * dq / T ** 2 + (2 * m[i] + 4 * m[i + 1]) / T]
            rows += [Constraint(e, -v, v) for e in speeds]
            rows += [Constraint(e, -a, a) for e in accels]
        return rows

    def boundary(self, start_velocity):
        return start_velocity, np.zeros_like(start_velocity)

    def limit_ratios(self, spline) -> np.ndarray:
        return segment_limit_ratios(spline, self.limits)

    def scale_guess(self, points, durations, v0) -> np.ndarray:
        """Stretch each segment of the guess until the spline is within the limits (speeds
        scale with 1/s and accelerations with 1/s^2; tangents couple neighbours, so repeat)."""
        from .splines import CatmullRomSpline

        durations = np.array(durations, float)
        for _ in range(8):
            times = np.concatenate([[0.0], np.cumsum(durations)])
            ratios = segment_limit_ratios(CatmullRomSpline(points, times, v0, np.zeros_like(v0)), self.limits)
            if np.all(ratios <= 1.0):
                break
            durations *= np.maximum(ratios * 1.02, 1.0)
        return durations


class HermiteTiming(FreeTiming):
    """FreeTiming whose interior tangents are decision variables (see the module docstring).
    The spline still starts at the given velocity and comes to rest at its last point."""
    name, spline = "hermite", "hermite"

    def __init__(self, limits, delta: float):
        super().__init__(limits, delta)
        self._M = None

    def tangent_variables(self, d: int, count: int):
        self._M = ca.SX.sym("M", d, count)
        return self._M

    def _tangents(self, q, durations, v0):
        d = q[0].shape[0]
        return [v0] + [self._M[:, i] for i in range(len(q) - 2)] + [ca.DM.zeros(d)]

    def initial_tangents(self, points, durations, v0) -> np.ndarray:
        times = np.concatenate([[0.0], np.cumsum(durations)])
        m = catmull_rom_tangents(list(points), list(times), v0, np.zeros_like(v0))
        return np.array(m[1:-1], float).ravel()      # column by column: knot after knot

    def contained_tangents(self, points, durations, tangents, lo, hi) -> np.ndarray:
        # knot j's tangent m_j places p_j - m_j T_{j-1}/3 (segment j-1) and p_j + m_j T_j/3
        # (segment j) in the Hermite segments' Bezier polygons: one interval per axis holds
        # both inside the box, and it holds 0 when p_j is inside
        p = np.asarray(points, float)[1:-1]
        before, after = np.asarray(durations, float)[:-1, None], np.asarray(durations, float)[1:, None]
        m = np.asarray(tangents, float).reshape(len(p), -1)
        low = np.maximum(3 * (lo - p) / after, 3 * (p - hi) / before)
        high = np.minimum(3 * (hi - p) / after, 3 * (p - lo) / before)
        fits = low <= high          # (not where p_j itself is outside the box)
        return np.where(fits, np.clip(m, low, high), m).ravel()


def halved_quadratic(c0, c1, c2) -> list:
    """The interior control points of a quadratic Bezier split at s = 1/2 (de Casteljau); with
    c0 and c2 they contain the curve."""
    return [(c0 + c1) / 2, (c0 + 2 * c1 + c2) / 4, (c1 + c2) / 2]


def segment_limit_ratios(spline, limits) -> np.ndarray:
    """Per segment: max over axes of |speed|/v_max and sqrt(|acceleration|/a_max), bounded the
    way `FreeTiming.limit_constraints` bounds them (>= the sampled peaks)."""
    hulls = spline.segment_hulls()                       # (n, 4, d)
    h = np.diff(spline.times)[:, None, None]
    c = 3 * np.diff(hulls, axis=1) / h                   # (n, 3, d): the velocity's Bezier form
    vel = np.concatenate([c[:, :1], *[x[:, None] for x in halved_quadratic(c[:, 0], c[:, 1], c[:, 2])],
                          c[:, 2:]], axis=1)
    acc = 6 * np.diff(hulls, n=2, axis=1) / h ** 2       # (n, 2, d)
    return np.maximum(np.abs(vel).max(axis=(1, 2)) / limits.velocity,
                      np.sqrt(np.abs(acc).max(axis=(1, 2)) / limits.acceleration))


class RestToRestTiming(Timing):
    name, spline = "rest_to_rest", "rest_to_rest"

    def hulls(self, q, times, durations, lengths, v0) -> list[SegmentHull]:
        return [SegmentHull([q[i], q[i + 1]]) for i in range(len(q) - 1)]   # Proposition 2.3.1

    def _point(self, q, times, durations, v0, i, s):
        return minimum_jerk_point(q[i], q[i + 1], s)

    def limit_constraints(self, q, durations, v0) -> list[Constraint]:
        cv = 8.0 / 15.0 * self.limits.velocity                                 # (2.34): |dp| <= 8/15 v T
        cacc = 3.0 / (10.0 * math.sqrt(3.0)) * self.limits.acceleration        # (2.35): |dp| <= 3a T^2/(10 sqrt3)
        rows = []
        for i in range(len(q) - 1):
            dp, T = q[i + 1] - q[i], durations[i]
            for j in range(dp.shape[0]):
                rows += [Constraint(dp[j] - cv * T, -ca.inf, 0.0), Constraint(-dp[j] - cv * T, -ca.inf, 0.0),
                         Constraint(dp[j] - cacc * T ** 2, -ca.inf, 0.0),
                         Constraint(-dp[j] - cacc * T ** 2, -ca.inf, 0.0)]
        return rows


TIMINGS = ("free", "centripetal", "hermite")
