"""The spline classes the planner places control points on (numpy; no solver involved).

Each is defined by control points q_0..q_{N-1} and their time stamps t_0..t_{N-1} (a Hermite
spline also by its tangents), so anyone can rebuild a plan from those arrays. Before t_0 and
after t_{N-1} a spline holds its end position with zero velocity (the vehicle hovers there).

* `CatmullRomSpline`: centripetal Catmull-Rom (section 2.4.2), segment i interpolates q_i, q_{i+1}
  on [t_i, t_{i+1}]. The virtual end points mirror their neighbours, P_-1 = 2 q_0 - q_1 and
  P_N = 2 q_{N-1} - q_{N-2}; their knots follow the same centripetal rule, and since a mirrored
  point is as far away as its neighbour, t_-1 = 2 t_0 - t_1 and t_N = 2 t_{N-1} - t_{N-2}.
  With `start_velocity`/`end_velocity` given, the end tangents are those velocities instead
  (a replan starts at the vehicle's velocity; a free-timing plan comes to rest at its end).
* `HermiteSpline`: the cubic Hermite spline with given tangents at the control points (the
  free-tangent timing's plans; Catmull-Rom is the special case whose tangents follow from
  the points).
* `RestToRestSpline`: minimum-jerk rest-to-rest primitives (section 2.3.1, (2.31) with (2.33)).

Each spline knows a sound container of every segment, `segment_hulls()`: the Bezier control
polygon of a cubic Hermite segment contains it for any timing (convex-hull property), and a
rest-to-rest segment is its chord. The thesis's L/4 hypercubes (2.48) hold only for centripetal
timing (4.2), so the planner uses them only there.
"""
from __future__ import annotations

import numpy as np

# (4.2) with beta = 1/2. The thesis's (4.17b) writes the exponent as 1.5, which is neither the
# centripetal parametrisation of (2.40) nor what (4.2) says; we use 0.5.
CENTRIPETAL_BETA = 0.5
# Coincident control points would make ||q_{i+1} - q_i||^0.5 non-differentiable and a knot
# interval zero; the smoothed norm sqrt(d.d + delta^2) keeps both finite (it only ever lengthens
# a segment's duration and its hull, which is the conservative side).
DEFAULT_DELTA = 1e-3


def smoothed_lengths(points: np.ndarray, delta: float = DEFAULT_DELTA) -> np.ndarray:
    d = np.diff(np.asarray(points, dtype=float), axis=0)
    return np.sqrt((d * d).sum(axis=1) + delta ** 2)


def centripetal_times(points: np.ndarray, t0: float, gamma: float,
                      delta: float = DEFAULT_DELTA) -> np.ndarray:
    """(4.2): t_{i+1} = t_i + gamma * ||q_{i+1} - q_i||^0.5 (smoothed norm)."""
    return t0 + np.concatenate([[0.0], np.cumsum(gamma * smoothed_lengths(points, delta) ** CENTRIPETAL_BETA)])


def hull_halfwidths(points: np.ndarray, delta: float = DEFAULT_DELTA) -> np.ndarray:
    """(2.48): segment i stays within h_i = ||q_{i+1} - q_i|| / 4 of its chord.

    Used through the hypercubes of (4.1): the convex hull of the cubes of half-side h_i centred on
    q_i and q_{i+1} contains every point within h_i of the chord.
    """
    return smoothed_lengths(points, delta) / 4.0


class _PiecewiseSpline:
    def __init__(self, points, times):
        self.points = np.atleast_2d(np.asarray(points, dtype=float))
        self.times = np.asarray(times, dtype=float)
        if len(self.points) < 2 or len(self.times) != len(self.points):
            raise ValueError("a spline needs N >= 2 control points and N time stamps")
        if np.any(np.diff(self.times) <= 0):
            raise ValueError("time stamps must be strictly increasing")
        self.dim = self.points.shape[1]

    @property
    def t_start(self) -> float:
        return float(self.times[0])

    @property
    def t_end(self) -> float:
        return float(self.times[-1])

    def __call__(self, t) -> np.ndarray:
        return self.evaluate(t)[0]

    def evaluate(self, t):
        """Position, velocity and acceleration at times t: three (len(t), d) arrays."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        h = self.times[seg + 1] - self.times[seg]
        s = np.clip((t - self.times[seg]) / h, 0.0, 1.0)
        p, v, a = self._segment(seg, s[:, None], h[:, None])
        outside = ((t < self.times[0]) | (t > self.times[-1]))[:, None]
        p = np.where(t[:, None] < self.times[0], self.points[0], p)
        p = np.where(t[:, None] > self.times[-1], self.points[-1], p)
        return p, np.where(outside, 0.0, v), np.where(outside, 0.0, a)

    def max_abs_derivatives(self, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Largest |velocity| and |acceleration| per axis over the spline (for reports)."""
        t = np.arange(self.t_start, self.t_end + dt, dt)
        _, v, a = self.evaluate(t)
        return np.abs(v).max(axis=0), np.abs(a).max(axis=0)


def hermite_bezier(p1, p2, m1, m2, h):
    """Bezier control points of the cubic Hermite segment (p1, p2, tangents m1, m2 per second,
    duration h): p1, p1 + m1 h/3, p2 - m2 h/3, p2. Works on numpy arrays and CasADi symbols."""
    return [p1, p1 + m1 * (h / 3.0), p2 - m2 * (h / 3.0), p2]


def hermite_point(p1, p2, m1, m2, h, s):
    """The cubic Hermite segment (p1, p2, tangents m1, m2 per second, duration h) at fraction s
    of its duration. Works on numpy arrays and CasADi symbols."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p1 + (s3 - 2 * s2 + s) * h * m1 + (3 * s2 - 2 * s3) * p2
            + (s3 - s2) * h * m2)


def minimum_jerk_point(p1, p2, s):
    """A rest-to-rest minimum-jerk segment from p1 to p2 at fraction s of its duration."""
    return p1 + (p2 - p1) * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)


def catmull_rom_tangents(P, t, start_velocity=None, end_velocity=None):
    """Tangent at every control point (velocity, m/s): the Barry-Goldman form of (2.41)-(2.46)
    with mirrored virtual end points, or the given end velocities. P: list of points, t: times;
    numpy or CasADi alike (only arithmetic)."""
    n = len(P)
    out = []
    for i in range(n):
        if i == 0 and start_velocity is not None:
            out.append(start_velocity)
            continue
        if i == n - 1 and end_velocity is not None:
            out.append(end_velocity)
            continue
        p0 = P[i - 1] if i > 0 else 2 * P[0] - P[1]
        t0 = t[i - 1] if i > 0 else 2 * t[0] - t[1]
        p2 = P[i + 1] if i < n - 1 else 2 * P[-1] - P[-2]
        t2 = t[i + 1] if i < n - 1 else 2 * t[-1] - t[-2]
        p1, t1 = P[i], t[i]
        out.append((p1 - p0) / (t1 - t0) - (p2 - p0) / (t2 - t0) + (p2 - p1) / (t2 - t1))
    return out


class HermiteSpline(_PiecewiseSpline):
    """The C1 cubic Hermite spline through the control points at the given time stamps with the
    given tangents (velocities, m/s, one per control point); the free-tangent timing's plans."""

    def __init__(self, points, times, tangents):
        super().__init__(points, times)
        self.tangents = np.asarray(tangents, dtype=float).reshape(self.points.shape)

    def segment_hulls(self) -> np.ndarray:
        """(N-1, 4, d): each segment's Bezier control polygon, which contains the segment."""
        h = np.diff(self.times)[:, None]
        P, m = self.points, self.tangents
        return np.stack(hermite_bezier(P[:-1], P[1:], m[:-1], m[1:], h), axis=1)

    def _segment(self, seg, s, h):
        P1, P2 = self.points[seg], self.points[seg + 1]
        M1, M2 = self.tangents[seg] * h, self.tangents[seg + 1] * h
        s2 = s * s
        p = hermite_point(P1, P2, self.tangents[seg], self.tangents[seg + 1], h, s)
        v = ((6 * s2 - 6 * s) * P1 + (3 * s2 - 4 * s + 1) * M1 + (6 * s - 6 * s2) * P2
             + (3 * s2 - 2 * s) * M2) / h
        a = ((12 * s - 6) * P1 + (6 * s - 4) * M1 + (6 - 12 * s) * P2 + (6 * s - 2) * M2) / (h * h)
        return p, v, a


class CatmullRomSpline(HermiteSpline):
    """Centripetal Catmull-Rom through the control points at the given time stamps.

    Evaluated as the cubic Hermite form of the Barry-Goldman pyramid (2.41)-(2.46): on
    [t_1, t_2] the pyramid is the cubic with P(t_1) = P_1, P(t_2) = P_2 and end tangents
    m_1 = (P_1-P_0)/(t_1-t_0) - (P_2-P_0)/(t_2-t_0) + (P_2-P_1)/(t_2-t_1) (and likewise m_2);
    the tests check the two forms agree, with (2.41)'s second weight read as (t-t_1)/(t_2-t_1).
    """

    def __init__(self, points, times, start_velocity=None, end_velocity=None):
        _PiecewiseSpline.__init__(self, points, times)      # (its tangents follow from the points)
        as_vec = (lambda v: None if v is None else np.asarray(v, dtype=float).reshape(self.dim))
        self.start_velocity, self.end_velocity = as_vec(start_velocity), as_vec(end_velocity)
        self.tangents = np.array(catmull_rom_tangents(list(self.points), list(self.times),
                                                      self.start_velocity, self.end_velocity))


class RestToRestSpline(_PiecewiseSpline):
    """Minimum-jerk rest-to-rest primitives: a straight line per segment, at rest at every q_i."""

    def segment_hulls(self) -> np.ndarray:
        """(N-1, 2, d): a straight segment is its own chord (Proposition 2.3.1)."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)

    def _segment(self, seg, s, h):
        dp = self.points[seg + 1] - self.points[seg]
        p = minimum_jerk_point(self.points[seg], self.points[seg + 1], s)
        v = dp * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / h
        a = dp * (60 * s - 180 * s ** 2 + 120 * s ** 3) / (h * h)
        return p, v, a


SPLINES = {"catmull_rom": CatmullRomSpline, "hermite": HermiteSpline, "rest_to_rest": RestToRestSpline}


def make_spline(kind: str, points, times, **boundary) -> _PiecewiseSpline:
    """boundary: start_velocity / end_velocity for Catmull-Rom (None: mirrored end points),
    tangents for Hermite."""
    try:
        cls = SPLINES[kind]
    except KeyError:
        raise ValueError(f"unknown spline {kind!r}; choose one of {', '.join(SPLINES)}") from None
    return cls(points, times, **{k: v for k, v in boundary.items() if v is not None})
