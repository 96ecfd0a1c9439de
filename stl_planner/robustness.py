"""Exact (quantitative) robustness, Definition 2.1.4, of a densely sampled trajectory.

This is the ground truth every test and report uses: it knows nothing about splines or
encodings, only positions over time. The trajectory is sampled on a uniform grid of step `dt`
covering the formula's whole time bound (Definition 2.1.2) from `t0`; before its first sample a
trajectory holds its first position, after its last sample its last one (a plan hovers at its
final control point). Temporal windows [t+a, t+b] are taken on the grid; bounds that are
multiples of `dt` are exact, others are rounded inwards for F and outwards for G, so a window
edge never makes a trajectory look better than it is (an F window with no sample in it is -inf).
Until follows the robust semantics of Maler-Nickovic / Donze: rho(phi U[a,b] psi, t) =
max_{t' in [t+a, t+b]} min(rho(psi, t'), min_{t'' in [t, t']} rho(phi, t'')).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import spec as stl

DEFAULT_DT = 0.01


def box_robustness(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed depth inside an axis-aligned box: min over faces of the face distance (metres).

    Positive inside, negative outside; it is the min of the affine predicates x_j - lo_j and
    hi_j - x_j (each with unit normal), exactly as the encodings use it. One axis at a time: a
    min over the short last axis of an (n, 2 d) array took 8x longer for the same numbers, and
    this is most of the exact monitor's time (many_target T=50: 11 atoms at 5,000 samples).
    """
    points = np.atleast_2d(points)
    depth = np.minimum(points[:, 0] - lo[0], hi[0] - points[:, 0])
    for j in range(1, points.shape[1]):
        np.minimum(depth, np.minimum(points[:, j] - lo[j], hi[j] - points[:, j]), out=depth)
    return depth


def _grid_index(x: float, dt: float, inward_up: bool) -> int:
    r = x / dt
    if abs(r - round(r)) < 1e-6:
        return int(round(r))
    return math.ceil(r) if inward_up else math.floor(r)


def _held(x: np.ndarray, count: int) -> np.ndarray:
    """x (along its last axis) followed by `count` more samples holding its last value."""
    return np.concatenate([x, np.repeat(x[..., -1:], count, axis=-1)], axis=-1)


def _sliding(x: np.ndarray, width: int, op) -> np.ndarray:
    """out[..., j] = op over x[..., j .. j+width-1] for every full window (n - width + 1 of them,
    along the last axis), in O(n) whatever the width: van Herk / Gil-Werman, a forward and a
    backward running op in each block of `width` samples; window j is the backward scan of its
    first block from j joined with the forward scan of the next block up to j+width-1."""
    n = x.shape[-1]
    blocks = -(-n // width)
    # padding past the end only fills the last block: no full window reaches it
    xp = _held(x, blocks * width - n).reshape(x.shape[:-1] + (blocks, width))
    forward = op.accumulate(xp, axis=-1).reshape(x.shape[:-1] + (blocks * width,))
    backward = op.accumulate(xp[..., ::-1], axis=-1)[..., ::-1].reshape(x.shape[:-1] + (blocks * width,))
    return op(backward[..., :n - width + 1], forward[..., width - 1:n])


def _window(x: np.ndarray, lo: int, hi: int, op) -> np.ndarray:
    """out[..., j] = op (np.maximum or np.minimum) over x[..., j+lo .. j+hi] (the last axis);
    past the end the signal holds its last value."""
    n = x.shape[-1]
    hi = max(hi, lo)
    return _sliding(_held(x, hi + 1), hi - lo + 1, op)[..., lo:lo + n]


class SampledSignals(stl.Semantics):
    """The exact robustness signal of every operator on a trajectory sampled every dt.

    unknown_from: grid index from which the trajectory is not known yet; every atom is then taken
    as `unknown_value` there: with -inf a positive result means "satisfied whatever happens
    next", with +inf a negative one means "violated whatever happens next". Arrays of K indices
    and K values evaluate K such cases at once: every signal is then (K, samples), one row per
    case.
    """

    def __init__(self, positions: np.ndarray, dt: float, regions: dict,
                 unknown_from: int | None = None, unknown_value: float = -np.inf):
        self.positions, self.dt, self.regions = positions, dt, regions
        self.unknown_from, self.unknown_value = unknown_from, unknown_value
        self.atoms = {}     # an atom's signal, computed once however often the formula has it

    def atom(self, atom: stl.Atom) -> np.ndarray:
        key = (atom.region, atom.negated)
        if key not in self.atoms:
            box = self.regions[atom.region]
            rho = box_robustness(self.positions, box.lo, box.hi)
            self.atoms[key] = -rho if atom.negated else rho
        rho = self.atoms[key]
        if self.unknown_from is None:
            return rho.copy()
        # one index and value: (samples,); K of each: (K, samples), a row per case
        known = np.arange(len(rho)) < np.asarray(self.unknown_from)[..., None]
        return np.where(known, rho, np.asarray(self.unknown_value, float)[..., None])

    def conjunction(self, values: list) -> np.ndarray:
        return np.min(values, axis=0)

    def disjunction(self, values: list) -> np.ndarray:
        return np.max(values, axis=0)

    def eventually(self, a, b, value) -> np.ndarray:     # inward: [ceil(a), floor(b)]
        lo, hi = _grid_index(a, self.dt, True), _grid_index(b, self.dt, False)
        if hi < lo:      # a window narrower than the grid step holds no sample: never optimistic
            return np.full(np.shape(value), -np.inf)
        return _window(value, lo, hi, np.maximum)

    def always(self, a, b, value) -> np.ndarray:          # outward
        lo, hi = _grid_index(a, self.dt, False), _grid_index(b, self.dt, True)
        return _window(value, lo, hi, np.minimum)

    def until(self, a, b, left, right) -> np.ndarray:
        return _until(left, right, _grid_index(a, self.dt, True), _grid_index(b, self.dt, False))


def signal(phi: stl.Formula, positions: np.ndarray, dt: float, regions: dict,
           unknown_from: int | None = None, unknown_value: float = -np.inf) -> np.ndarray:
    """Robustness rho^phi(x, t_j) at every grid time t_j = t0 + j dt (see SampledSignals)."""
    return phi.evaluate(SampledSignals(positions, dt, regions, unknown_from, unknown_value))


def _until(left: np.ndarray, right: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """out[j] = max over k in [j+lo, j+hi] of min(right[k], min(left[j..k])), both signals held
    at their last value past the end. In O(n) whatever the window (Donze, Ferrere and Maler,
    "Efficient robust monitoring for STL", 2013): phi U[a,b] psi = G[0,a] phi & F[a,b] psi &
    (phi U psi) at t+a, the last an unbounded until, one backward pass. (A pair of k's, one in
    the window for psi, one anywhere after t+a for the until, is never better than the earlier
    of the two alone.) One vector operation per offset, O(n * hi), took 0.2 s for a U[0,54] at
    dt = 0.01, each time a plan of the doors family was checked. Signals of several cases, one
    per row (SampledSignals with arrays of unknowns), are taken a row at a time."""
    if np.ndim(left) == 2:
        return np.array([_until(l, r, lo, hi) for l, r in zip(left, right)]).reshape(np.shape(left))
    n = len(left)
    if hi < lo:
        return np.full(n, -np.inf)
    left_first = _window(left, 0, lo, np.minimum)          # G[0,a] left
    right_in_window = _window(right, lo, hi, np.maximum)   # F[a,b] right
    held_left, held_right = _held(left, lo), _held(right, lo)
    after = min(held_left[-1], held_right[-1])     # past the end a held signal's until is constant
    unbounded = _unbounded_until(held_left, held_right, after)
    return np.minimum(np.minimum(left_first, right_in_window), unbounded[lo:lo + n])


def _unbounded_until(left: np.ndarray, right: np.ndarray, after: float) -> np.ndarray:
    """U[s] = min(left[s], max(right[s], U[s+1])) with U[m] = after, for every s, without a
    Python loop: each step is the clamp of U[s+1] to [min(left[s], right[s]), left[s]], clamps
    compose into clamps ([a1, b1] after [a2, b2] is [clip(a2, a1, b1), clip(b2, a1, b1)]), so
    log2(m) vector steps compose every suffix (the loop took 1.6 ms of the door puzzle T=30's
    3,000 samples, eight times per plan). min and max are exact: the same numbers as the loop."""
    low, high = np.minimum(left, right), left.copy()
    m, span = len(left), 1
    while span < m:
        # suffixes [s, s + span) composed with [s + span, s + 2 span): inner first, outer after
        # (minimum(maximum(.)) rather than np.clip, which took twice the time here)
        inner_low, inner_high = low[span:], high[span:]
        outer_low, outer_high = low[:-span], high[:-span]
        low[:-span], high[:-span] = (np.minimum(np.maximum(inner_low, outer_low), outer_high),
                                     np.minimum(np.maximum(inner_high, outer_low), outer_high))
        span *= 2
    return np.minimum(np.maximum(after, low), high)


def grid(t0: float, bound: float, dt: float = DEFAULT_DT) -> np.ndarray:
    n = int(math.ceil(bound / dt - 1e-9)) + 1
    return t0 + dt * np.arange(n)


def robustness(phi: stl.Formula, sample: Callable[[np.ndarray], np.ndarray], regions: dict,
               t0: float = 0.0, dt: float = DEFAULT_DT) -> float:
    """rho^phi(x, t0) for a trajectory given as `sample(times) -> (len(times), d) positions`."""
    times = grid(t0, stl.time_bound(phi), dt)
    return float(signal(phi, sample(times), dt, regions)[0])


def robustness_bounds(phi: stl.Formula, sample, regions: dict, t_now: float, t0: float = 0.0,
                      dt: float = DEFAULT_DT) -> tuple[float, float]:
    """(worst, best) robustness of phi at t0 over every continuation of a trajectory known up
    to t_now: worst > 0 means satisfied whatever happens next, best < 0 violated whatever."""
    (worst, best), = robustness_bounds_along(phi, sample, regions, [t_now], t0, dt)
    return float(worst), float(best)


def robustness_bounds_along(phi: stl.Formula, sample, regions: dict, t_nows, t0: float = 0.0,
                            dt: float = DEFAULT_DT) -> np.ndarray:
    """robustness_bounds at each of t_nows, (len(t_nows), 2): the trajectory sampled once, and
    the formula evaluated once on signals of one row per (t_now, fill): stl-analyze's figure of
    a 50 s flight asked 202 evaluations of the whole formula, one per row (408 -> 180 ms)."""
    times = grid(t0, stl.time_bound(phi), dt)
    unknown = np.searchsorted(times, np.asarray(t_nows, float) + 1e-9)
    rows = SampledSignals(sample(times), dt, regions, np.repeat(unknown, 2),
                          np.tile([-np.inf, np.inf], len(unknown)))
    return phi.evaluate(rows)[:, 0].reshape(len(unknown), 2)


class _Ceiling(stl.Semantics):
    """The largest value each operator can take over positions in the workspace, ignoring
    dynamics and time: an atom's deepest point (half its box's shortest side), a negated one's
    farthest corner of the workspace; min/max combine them, and a temporal operator keeps its
    child's (until: its right side's, the whole requirement when t' = a)."""

    def __init__(self, regions: dict, workspace):
        self.regions, self.workspace = regions, workspace

    def atom(self, atom: stl.Atom) -> float:
        box = self.regions[atom.region]
        if atom.negated:
            return float(np.max(np.maximum(box.lo - self.workspace.lo, self.workspace.hi - box.hi)))
        return float(np.min(box.hi - box.lo)) / 2.0

    def conjunction(self, values: list) -> float:
        return min(values)

    def disjunction(self, values: list) -> float:
        return max(values)

    def eventually(self, a, b, value) -> float:
        return value

    def always(self, a, b, value) -> float:
        return value

    def until(self, a, b, left, right) -> float:
        return right


def robustness_ceiling(phi: stl.Formula, regions: dict, workspace) -> float:
    """An upper bound of phi's robustness over every trajectory inside the workspace."""
    return phi.evaluate(_Ceiling(regions, workspace))


class SampledTrajectory:
    """A recorded trajectory (e.g. flown poses): linear interpolation, held at both ends."""

    def __init__(self, times, positions):
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if times.ndim != 1 or positions.ndim != 2 or len(times) != len(positions) or not len(times):
            raise ValueError("need times (n,) and positions (n, d) with n >= 1")
        order = np.argsort(times, kind="stable")
        self.times, self.positions = times[order], positions[order]

    def __call__(self, query: np.ndarray) -> np.ndarray:
        query = np.asarray(query, dtype=float)
        return np.stack([np.interp(query, self.times, self.positions[:, j])
                         for j in range(self.positions.shape[1])], axis=1)
