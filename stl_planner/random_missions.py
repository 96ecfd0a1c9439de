"""Seeded random missions with a certificate of feasibility (issue 9).

    python -m stl_planner.random_missions --count 12 --seed 0            # a table
    python -m stl_planner.random_missions --family sequenced --seed 7 --yaml   # one document
    python -m stl_planner.random_missions --count 30 --seed 0 --out DIR  # DIR/<name>.yaml

Six families of 2D missions in a 10 m x 10 m workspace with the limits of stlpy's benchmarks
(1 m/s, 0.5 m/s^2 per axis), at most 10 targets:

* multitarget: k = 2..4 groups of m = 1..3 targets, 1-3 obstacles: reach one target of every
  group within T, never enter an obstacle.
* sequenced: 2..5 targets T1..Tn with deadlines `F[0,d_i] Ti` (or windows `F[a_i,d_i] Ti`) that
  the witness meets in order, 1-3 obstacles.
* obstacle_field: 3-8 obstacles between the start and a goal G: `F[0,T] G` (or the dwell
  `F[0,T-5] G[0,3] G`) and `G[0,T] (!O1 & ...)`.
* doors (until, after stlpy's door puzzle): 1-2 doors D_i that may be entered only once their
  key K_i has been visited, `(!D_i U[0,T] K_i)`, the first one across the straight line from the
  start to a goal G (`F[0,T] G`), and 1-2 obstacles. The witness visits the keys in order, each
  door an obstacle until its key.
* stopover (only when named: `--family stopover`; not in a default batch): 1-2 stopovers, each
  a dwell `F[0,d] (G[0,w] S_1 | G[0,w] S_2)` of w = 2-5 s in one of 1-2 regions, then a goal
  `F[0,T] G`, 1-3 obstacles: stlpy's either-or in general, a dwell in the middle of the mission.
* patrol (only when named): a watch over a region P from a to b, the hold `G[a,b] P` or the
  recurrence `G[a,b] F[0,tau] P` (tau = 1-3 s), then a goal `F[0,T] G`, perhaps a first visit
  `F[0,d] E` before the watch, 1-2 obstacles; the conjuncts in a random order. The witness
  stays at P's centre from PATROL_MARGIN before a to PATROL_MARGIN after b.

Every mission comes with a *witness*: a rest-to-rest minimum-jerk spline that satisfies it within
the limits, checked with the exact monitor (robustness.py), so a planner that fails on one of
these missions has failed on a feasible problem. The witness is a shortest-time route on the
visibility graph of obstacle corners (pushed out by CORNER_OFFSET): straight segments whose two
ends lie beyond one common face of every obstacle box by more than CLEARANCE (so the whole segment
does: the planner's own safety condition), at rest at every vertex, each segment as fast as the
limits allow (see `segment_time`); it stops at the centre of each target it visits. Horizons
and deadlines are the witness's times plus a random slack. Its vertices and durations are a
feasible point of the rest-to-rest planner's NLP (control points inside the workspace, durations
within (2.34)/(2.35), every segment on the safe side of a face of every obstacle). The
documents carry no planner hints: like a user's mission, the planner chooses N itself.

Determinism: mission (family, seed) is drawn from numpy Generators seeded by
SeedSequence([crc32(family), seed, attempt]); a draw that fails a check (no route, too long, too
many waypoints, witness below the margin) is redrawn with the next attempt, at most MAX_ATTEMPTS
times. No global random state is read or written.
"""
from __future__ import annotations

import argparse
import heapq
import itertools
import json
import math
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .boundary import whole_number_argument
from .initial_guess import _segment_hits_box
from .mission import Box, Mission, mission_from_dict
from .robustness import robustness
from .splines import RestToRestSpline

FAMILIES = ("multitarget", "sequenced", "obstacle_field", "doors")
# families only a --family names: a batch of the default FAMILIES stays the batch it was
EXTRA_FAMILIES = ("stopover", "patrol")
ALL_FAMILIES = FAMILIES + EXTRA_FAMILIES

# stlpy benchmark settings
WORKSPACE_LO = (0.0, 0.0)
WORKSPACE_HI = (10.0, 10.0)
VELOCITY = 1.0          # m/s per axis
ACCELERATION = 0.5      # m/s^2 per axis

TARGET_SIZE = (0.6, 1.5)      # side lengths of target / goal boxes, metres
OBSTACLE_SIZE = (1.0, 2.5)    # side lengths of obstacle boxes
MAX_TARGETS = 10
HORIZON_RANGE = (15.0, 60.0)
MAX_WITNESS_POINTS = 16       # start included

CLEARANCE = 0.3               # every witness segment keeps this (Chebyshev) from every obstacle
CORNER_OFFSET = 0.4           # detour vertices sit at obstacle corners pushed out this far
START_GAP = 0.8               # start to obstacle boxes (and 0.5 to targets)
TARGET_OBSTACLE_GAP = 0.5     # target boxes to obstacle boxes
TARGET_GAP = 0.3              # between target boxes
OBSTACLE_GAP = 0.25           # between obstacle boxes (the witness goes round gaps < 2 CLEARANCE)
EDGE_MARGIN = 0.05            # detour vertices at least this far inside the workspace
WITNESS_MARGIN = 0.05         # the witness's exact robustness must exceed this
TIME_STEP = 0.01              # witness segment durations are rounded up to this grid
MAX_ATTEMPTS = 200
PLACE_TRIES = 300             # rejection-sampling tries per box
STOPOVER_MARGIN = 1.0         # the stopover witness stays this much longer than the dwell
PATROL_MARGIN = 1.0           # the patrol witness arrives this much before the watch and leaves this much after


@dataclass(frozen=True)
class RandomMission:
    family: str
    seed: int
    document: dict              # a mission document (README "Mission files")
    mission: Mission            # mission_from_dict(document, source=f"random:{family}:{seed}")
    witness: RestToRestSpline   # satisfies the mission within its limits
    witness_robustness: float   # exact robustness of the witness, > WITNESS_MARGIN
    attempt: int = 0            # how many draws were rejected before this one

    @property
    def n_targets(self) -> int:
        return sum(1 for name in self.document["regions"] if not _is_obstacle(name))

    @property
    def n_obstacles(self) -> int:
        return sum(1 for name in self.document["regions"] if _is_obstacle(name))

    def to_yaml(self) -> str:
        """The document in the style of config/missions (one line per region)."""
        doc = self.document
        lines = [f"# Random mission {self.family}:{self.seed} (stl_planner.random_missions); "
                 f"witness: {self.witness.t_end:.2f} s, robustness {self.witness_robustness:.3f}"]
        for key, value in doc.items():
            if key == "regions":
                lines.append("regions:")
                lines += [f"  {name}: {_flow(box)}" for name, box in value.items()]
            else:
                lines.append(f"{key}: {_flow(value)}")
        return "\n".join(lines) + "\n"


def _flow(value) -> str:
    """YAML flow style for the document's values (strings double-quoted as JSON)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


class _Redraw(Exception):
    """This draw cannot be used; try the next attempt."""


def _is_obstacle(name: str) -> bool:
    return name.startswith("O")


# --------------------------------------------------------------------------- geometry

def segment_time(p, q, velocity: float = VELOCITY, acceleration: float = ACCELERATION) -> float:
    """Shortest duration of a min-jerk rest-to-rest segment p -> q within per-axis limits.

    With D the largest per-axis displacement, the primitive's peak speed is 15/8 D/T and its peak
    acceleration 10 sqrt(3)/3 D/T^2, so T = max(15/8 D/v, sqrt(10 sqrt(3) D / (3 a))) (the
    planner's (2.34)/(2.35)); returned rounded up to the next TIME_STEP, strictly above it.
    """
    D = float(np.max(np.abs(np.asarray(q, float) - np.asarray(p, float))))
    if D == 0.0:
        return 0.0
    T = max(15.0 / 8.0 * D / velocity, math.sqrt(10.0 * math.sqrt(3.0) * D / (3.0 * acceleration)))
    return _r((math.floor(T / TIME_STEP) + 1) * TIME_STEP)    # strictly slower than the bound


def box_gap(a: Box, b: Box) -> float:
    """Chebyshev distance between two boxes (0 if they touch or overlap)."""
    return float(np.max(np.maximum(0.0, np.maximum(a.lo - b.hi, b.lo - a.hi))))


def point_box_gap(p, box: Box) -> float:
    """Chebyshev distance from a point to a box (0 inside); for a point outside it is -rho(!box)."""
    p = np.asarray(p, float)
    return float(np.max(np.maximum(0.0, np.maximum(box.lo - p, p - box.hi))))


def segment_hits_box(p, q, box: Box, pad: float) -> bool:
    """Does the closed segment p-q meet the closed box grown by `pad` on every side? False means
    the robustness of `!box` is > pad all along the segment (the planner's own slab test)."""
    return _segment_hits_box(np.asarray(p, float), np.asarray(q, float), box, pad)


def segment_clear_of_box(p, q, box: Box, pad: float) -> bool:
    """Are both ends of segment p-q beyond one common face of the box, by more than `pad`?

    Then the whole segment is (a half-space is convex), so the robustness of `!box` exceeds `pad`
    all along it. Stricter than `not segment_hits_box(p, q, box, pad)` (a segment can pass a
    corner diagonally), and exactly the planner's own safety condition for a straight segment
    (encoding.Encoder.hull: every point of the hull inside one common half-space).
    """
    for j in range(len(p)):
        if max(p[j], q[j]) < box.lo[j] - pad or min(p[j], q[j]) > box.hi[j] + pad:
            return True
    return False


class _Roadmap:
    """Visibility graph over key points and obstacle corners; edge cost = segment_time."""

    def __init__(self, keys: list[np.ndarray], obstacles: list[Box], ws_lo, ws_hi):
        self.obstacles = obstacles
        corners = []
        for box in obstacles:
            lo, hi = box.lo - CORNER_OFFSET, box.hi + CORNER_OFFSET
            for c in (np.array([x, y]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])):
                if np.any(c < ws_lo + EDGE_MARGIN) or np.any(c > ws_hi - EDGE_MARGIN):
                    continue
                if any(point_box_gap(c, o) <= CLEARANCE for o in obstacles):
                    continue
                corners.append(c)
        self.nodes = list(keys) + corners
        n = len(self.nodes)
        self.adj = [[] for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                p, q = self.nodes[i], self.nodes[j]
                if all(segment_clear_of_box(p, q, o, CLEARANCE) for o in obstacles):
                    cost = segment_time(p, q)
                    self.adj[i].append((j, cost))
                    self.adj[j].append((i, cost))

    def shortest(self, source: int):
        """Dijkstra from node `source`: (cost, predecessor) lists."""
        n = len(self.nodes)
        cost, pred = [math.inf] * n, [-1] * n
        cost[source] = 0.0
        heap = [(0.0, source)]
        while heap:
            c, i = heapq.heappop(heap)
            if c > cost[i]:
                continue
            for j, w in self.adj[i]:
                if c + w < cost[j] - 1e-12:
                    cost[j], pred[j] = c + w, i
                    heapq.heappush(heap, (c + w, j))
        return cost, pred


def _route(roadmap: _Roadmap, order: list[int]) -> list[int]:
    """Node indices of the fastest route visiting key nodes `order` in turn (start included)."""
    path = [order[0]]
    for a, b in zip(order, order[1:]):
        cost, pred = roadmap.shortest(a)
        if not math.isfinite(cost[b]):
            raise _Redraw("no route")
        leg, i = [], b
        while i != a:
            leg.append(i)
            i = pred[i]
        path.extend(reversed(leg))
    return path


# --------------------------------------------------------------------------- drawing boxes

def _r(x: float) -> float:
    return round(float(x), 2)


def _box_at(lo, size) -> Box:
    lo = np.array([_r(v) for v in lo])
    return Box(lo, np.array([_r(v + s) for v, s in zip(lo, size)]))


def _draw_size(rng, size_range) -> np.ndarray:
    return np.array([_r(rng.uniform(*size_range)) for _ in range(2)])


def _clip_lo(lo, size) -> np.ndarray:
    ws_lo, ws_hi = np.array(WORKSPACE_LO), np.array(WORKSPACE_HI)
    return np.array([min(max(_r(v), a), _r(b - s)) for v, s, a, b in zip(lo, size, ws_lo, ws_hi)])


def _uniform_box(rng, size_range) -> Box:
    size = _draw_size(rng, size_range)
    lo = [rng.uniform(a, b - s) for a, b, s in zip(WORKSPACE_LO, WORKSPACE_HI, size)]
    return _box_at(_clip_lo(lo, size), size)


def _inside(box: Box) -> bool:
    return bool(np.all(box.lo >= np.array(WORKSPACE_LO)) and np.all(box.hi <= np.array(WORKSPACE_HI)))


def _place(draw, accept) -> Box:
    for _ in range(PLACE_TRIES):
        box = draw()
        if accept(box):
            return box
    raise _Redraw("could not place a box")


def _draw_start(rng, margin: float = 0.5) -> np.ndarray:
    return np.array([_r(rng.uniform(a + margin, b - margin)) for a, b in zip(WORKSPACE_LO, WORKSPACE_HI)])


def _place_obstacles(rng, count, start, keep_clear=(), draw=None) -> list[Box]:
    obstacles = []
    draw = draw or (lambda: _uniform_box(rng, OBSTACLE_SIZE))
    for _ in range(count):
        obstacles.append(_place(draw, lambda b: (
            _inside(b) and point_box_gap(start, b) >= START_GAP
            and all(box_gap(b, o) >= OBSTACLE_GAP for o in obstacles)
            and all(box_gap(b, t) >= TARGET_OBSTACLE_GAP for t in keep_clear))))
    return obstacles


def _target_ok(box: Box, start, obstacles, targets) -> bool:
    return (point_box_gap(start, box) >= 0.5
            and all(box_gap(box, o) >= TARGET_OBSTACLE_GAP for o in obstacles)
            and all(box_gap(box, t) >= TARGET_GAP for t in targets))


# --------------------------------------------------------------------------- families

def _fmt(x: float) -> str:
    return f"{x:g}"


def _avoid(names, T) -> list[str]:
    return [f"G[0,{_fmt(T)}] !{n}" for n in names]


def _horizon(rng, t_end: float, extra: float = 0.0) -> float:
    """T >= the witness's end + a random slack (10-50 % and 1 s), in [15, 60]; else redraw."""
    T = max(HORIZON_RANGE[0], math.ceil(t_end * rng.uniform(1.1, 1.5) + 1.0 + extra))
    if T > HORIZON_RANGE[1]:
        raise _Redraw("witness too slow for the largest horizon")
    return float(T)


def _witness_path(start, obstacles, keys_order: list[np.ndarray]):
    """Points, times and the arrival time at each key point of the witness through the key
    points in order (segment durations on the TIME_STEP grid)."""
    roadmap = _Roadmap([start] + keys_order, obstacles, np.array(WORKSPACE_LO), np.array(WORKSPACE_HI))
    path = _route(roadmap, list(range(len(keys_order) + 1)))
    points, times = _timed([roadmap.nodes[i] for i in path])
    arrivals, pos = [], 0
    for key in range(1, len(keys_order) + 1):
        pos = path.index(key, pos)
        arrivals.append(float(times[pos]))
    return points, times, arrivals


def _append_leg(points: list, times: list, leg) -> None:
    """Append a witness leg (points and times from its own start, as _witness_path gives them)
    to the witness so far."""
    leg_points, leg_times, _ = leg
    points += list(leg_points[1:])
    times += [_r(times[-1] + t) for t in leg_times[1:]]


def _timed(points):
    times = [0.0]
    for p, q in zip(points, points[1:]):
        times.append(_r(times[-1] + segment_time(p, q)))
    return np.array(points, float), np.array(times)


def _multitarget(rng):
    k = int(rng.integers(2, 4, endpoint=True))
    m = int(rng.integers(1, min(3, MAX_TARGETS // k), endpoint=True))
    n_obs = int(rng.integers(1, 3, endpoint=True))
    start = _draw_start(rng)
    obstacles = _place_obstacles(rng, n_obs, start)
    targets = {}
    for g in range(1, k + 1):
        for j in range(1, m + 1):
            targets[f"T{g}_{j}"] = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                                          lambda b: _target_ok(b, start, obstacles, targets.values()))
    # fastest tour: one target per group, groups in the best order (<= 4! * 3^4 tours)
    names = list(targets)
    roadmap = _Roadmap([start] + [targets[n].center for n in names], obstacles,
                       np.array(WORKSPACE_LO), np.array(WORKSPACE_HI))
    key_cost = [roadmap.shortest(i)[0][:len(names) + 1] for i in range(len(names) + 1)]
    groups = [[names.index(f"T{g}_{j}") + 1 for j in range(1, m + 1)] for g in range(1, k + 1)]
    best, best_cost = None, math.inf
    for perm in itertools.permutations(range(k)):
        for choice in itertools.product(*(groups[g] for g in perm)):
            order = (0,) + choice
            cost = sum(key_cost[a][b] for a, b in zip(order, order[1:]))
            if cost < best_cost:
                best, best_cost = order, cost
    if best is None or not math.isfinite(best_cost):
        raise _Redraw("no tour")
    points, times = _timed([roadmap.nodes[i] for i in _route(roadmap, list(best))])
    T = _horizon(rng, times[-1])
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    parts = _avoid(obs_names, T)
    for g in range(1, k + 1):
        alts = [f"F[0,{_fmt(T)}] T{g}_{j}" for j in range(1, m + 1)]
        parts.append(alts[0] if m == 1 else "(" + " | ".join(alts) + ")")
    regions = dict(zip(obs_names, obstacles)) | targets
    return start, regions, " & ".join(parts), T, points, times


def _sequenced(rng):
    n = int(rng.integers(2, 5, endpoint=True))
    n_obs = int(rng.integers(1, 3, endpoint=True))
    windows = bool(rng.random() < 0.5)
    start = _draw_start(rng)
    obstacles = _place_obstacles(rng, n_obs, start)
    targets, prev = {}, start
    for i in range(1, n + 1):
        box = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                     lambda b: (_target_ok(b, start, obstacles, targets.values())
                                and 1.5 <= np.linalg.norm(b.center - prev) <= 5.0))
        targets[f"T{i}"], prev = box, box.center
    points, times, arrivals = _witness_path(start, obstacles, [b.center for b in targets.values()])
    parts, deadline = [], 0.0
    for i, t_arr in enumerate(arrivals, 1):
        slack = rng.uniform(1.0, 3.0) + rng.uniform(0.0, 0.2) * t_arr
        deadline = max(deadline, math.ceil(2.0 * (t_arr + slack)) / 2.0)
        if windows:
            opens = max(0.0, math.floor(2.0 * (t_arr - rng.uniform(1.0, 5.0))) / 2.0)
            parts.append(f"F[{_fmt(opens)},{_fmt(deadline)}] T{i}")
        else:
            parts.append(f"F[0,{_fmt(deadline)}] T{i}")
    T = max(HORIZON_RANGE[0], float(math.ceil(deadline + rng.uniform(0.0, 5.0))))
    if T > HORIZON_RANGE[1]:
        raise _Redraw("deadlines beyond the largest horizon")
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    regions = dict(zip(obs_names, obstacles)) | targets
    return start, regions, " & ".join(parts + _avoid(obs_names, T)), T, points, times


def _obstacle_field(rng):
    n_obs = int(rng.integers(3, 8, endpoint=True))
    dwell = bool(rng.random() < 1.0 / 3.0)
    start = _draw_start(rng)
    goal = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                  lambda b: 5.0 <= np.linalg.norm(b.center - start) <= 9.0)
    # obstacle centres in the rectangle spanned by the start and the goal, grown with the count
    # (8 boxes of up to 2.5 m do not fit, at random, between points 5 m apart)
    grow = 0.5 + 0.4 * n_obs
    c_lo = np.maximum(np.minimum(start, goal.center) - grow, WORKSPACE_LO)
    c_hi = np.minimum(np.maximum(start, goal.center) + grow, WORKSPACE_HI)

    def between() -> Box:
        size = _draw_size(rng, OBSTACLE_SIZE)
        centre = rng.uniform(c_lo, c_hi)
        return _box_at(_clip_lo(centre - size / 2, size), size)

    obstacles = _place_obstacles(rng, n_obs, start, keep_clear=[goal], draw=between)
    if not any(segment_hits_box(start, goal.center, o, CLEARANCE) for o in obstacles):
        raise _Redraw("the field does not block the straight line")
    points, times, _ = _witness_path(start, obstacles, [goal.center])
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    if dwell:   # reach G by T-5 and stay 3 s (the witness stays for good)
        T = _horizon(rng, times[-1], extra=5.0)
        reach = f"F[0,{_fmt(T - 5)}] G[0,3] G"
    else:
        T = _horizon(rng, times[-1])
        reach = f"F[0,{_fmt(T)}] G"
    spec = f"{reach} & G[0,{_fmt(T)}] (" + " & ".join(f"!{o}" for o in obs_names) + ")"
    regions = dict(zip(obs_names, obstacles)) | {"G": goal}
    return start, regions, spec, T, points, times


def _doors(rng):
    n_doors = int(rng.integers(1, 2, endpoint=True))
    n_obs = int(rng.integers(1, 2, endpoint=True))
    start = _draw_start(rng)
    goal = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                  lambda b: point_box_gap(start, b) >= 0.5 and 5.0 <= np.linalg.norm(b.center - start) <= 9.0)
    doors: list[Box] = []

    def across() -> Box:          # the first door sits across the straight line to the goal
        size = _draw_size(rng, TARGET_SIZE)
        centre = start + rng.uniform(0.3, 0.7) * (goal.center - start)
        return _box_at(_clip_lo(centre - size / 2, size), size)

    for i in range(n_doors):
        doors.append(_place(across if i == 0 else (lambda: _uniform_box(rng, TARGET_SIZE)),
                            lambda b: _inside(b) and _target_ok(b, start, [], [goal] + doors)))
    obstacles = _place_obstacles(rng, n_obs, start, keep_clear=[goal] + doors)
    keys: list[Box] = []
    for _ in range(n_doors):
        keys.append(_place(lambda: _uniform_box(rng, TARGET_SIZE),
                           lambda b: _target_ok(b, start, obstacles, [goal] + doors + keys)))
    # the witness: key after key, each door closed (an obstacle) until its key is reached
    route, closed = [start], list(doors)
    for key, door in list(zip(keys, doors)) + [(goal, None)]:
        route += list(_witness_path(route[-1], obstacles + closed, [key.center])[0][1:])
        closed = [d for d in closed if d is not door]
    points, times = _timed(route)
    T = _horizon(rng, times[-1])
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    parts = [f"(!D{i} U[0,{_fmt(T)}] K{i})" for i in range(1, n_doors + 1)] + [f"F[0,{_fmt(T)}] G"]
    regions = (dict(zip(obs_names, obstacles)) | {"G": goal}
               | {f"D{i}": d for i, d in enumerate(doors, 1)} | {f"K{i}": k for i, k in enumerate(keys, 1)})
    return start, regions, " & ".join(parts + _avoid(obs_names, T)), T, points, times


def _stopover(rng):
    """k = 1..2 stopovers, each a dwell of w = 2..5 s in one of m = 1..2 regions before its
    deadline, then a goal, 1-3 obstacles: stlpy's either-or in general (a dwell in the middle
    of the mission). The witness takes the groups in order, each its nearest region, and stays
    at its centre w + STOPOVER_MARGIN s."""
    k = int(rng.integers(1, 2, endpoint=True))
    m = int(rng.integers(1, 2, endpoint=True))
    n_obs = int(rng.integers(1, 3, endpoint=True))
    dwells = [int(rng.integers(2, 5, endpoint=True)) for _ in range(k)]
    start = _draw_start(rng)
    obstacles = _place_obstacles(rng, n_obs, start)
    regions: dict[str, Box] = {}
    for g in range(1, k + 1):
        for j in range(1, m + 1):
            regions[f"S{g}_{j}"] = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                                          lambda b: _target_ok(b, start, obstacles, regions.values()))
    regions["G"] = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                          lambda b: _target_ok(b, start, obstacles, regions.values()))
    points, times, arrivals = [np.asarray(start, float)], [0.0], []
    for g in range(1, k + 1):
        legs = [_witness_path(points[-1], obstacles, [regions[f"S{g}_{j}"].center]) for j in range(1, m + 1)]
        _append_leg(points, times, min(legs, key=lambda leg: leg[1][-1]))
        arrivals.append(times[-1])
        points.append(points[-1].copy())                      # stay: a segment of no length
        times.append(_r(times[-1] + dwells[g - 1] + STOPOVER_MARGIN))
    _append_leg(points, times, _witness_path(points[-1], obstacles, [regions["G"].center]))
    T = _horizon(rng, times[-1])
    parts = []
    for g, (t_arr, w) in enumerate(zip(arrivals, dwells), 1):
        deadline = min(math.ceil(2.0 * (t_arr + rng.uniform(1.0, 3.0))) / 2.0, T - w)
        alts = [f"G[0,{w}] S{g}_{j}" for j in range(1, m + 1)]
        parts.append(f"F[0,{_fmt(deadline)}] " + (alts[0] if m == 1 else "(" + " | ".join(alts) + ")"))
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    parts.append(f"F[0,{_fmt(T)}] G")
    regions = dict(zip(obs_names, obstacles)) | regions
    return start, regions, " & ".join(parts + _avoid(obs_names, T)), T, np.array(points), np.array(times)


def _patrol(rng):
    """A watch over P (a hold or a recurrence) between other goals: see the module docstring."""
    n_obs = int(rng.integers(1, 2, endpoint=True))
    first = bool(rng.integers(0, 1, endpoint=True))
    recurrence = bool(rng.integers(0, 1, endpoint=True))
    start = _draw_start(rng)
    obstacles = _place_obstacles(rng, n_obs, start)
    regions: dict[str, Box] = {}
    for name in (["E"] if first else []) + ["P", "G"]:
        regions[name] = _place(lambda: _uniform_box(rng, TARGET_SIZE),
                               lambda b: _target_ok(b, start, obstacles, regions.values()))
    points, times = [np.asarray(start, float)], [0.0]

    def go(name):
        _append_leg(points, times, _witness_path(points[-1], obstacles, [regions[name].center]))

    parts = []
    if first:
        go("E")
        parts.append(f"F[0,{_fmt(math.ceil(times[-1] + rng.uniform(1.0, 3.0)))}] E")
    go("P")
    a = float(math.ceil(times[-1] + PATROL_MARGIN + rng.uniform(0.0, 3.0)))
    b = a + float(rng.integers(3, 12, endpoint=True))
    points.append(points[-1].copy())                          # stay: a segment of no length
    times.append(_r(b + PATROL_MARGIN))
    go("G")
    T = _horizon(rng, times[-1])
    if recurrence:
        parts.append(f"G[{_fmt(a)},{_fmt(b)}] F[0,{_fmt(int(rng.integers(1, 3, endpoint=True)))}] P")
    else:
        parts.append(f"G[{_fmt(a)},{_fmt(b)}] P")
    parts.append(f"F[0,{_fmt(T)}] G")
    parts = [parts[i] for i in rng.permutation(len(parts))]
    obs_names = [f"O{i}" for i in range(1, n_obs + 1)]
    regions = dict(zip(obs_names, obstacles)) | regions
    return start, regions, " & ".join(parts + _avoid(obs_names, T)), T, np.array(points), np.array(times)


_BUILDERS = {"multitarget": _multitarget, "sequenced": _sequenced, "obstacle_field": _obstacle_field,
             "doors": _doors, "stopover": _stopover, "patrol": _patrol}


# --------------------------------------------------------------------------- public API

def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


# argparse type of a command line's --seed (stl-bench's too)
seed_argument = whole_number_argument("seed", 0, "a non-negative whole number")


def generate(family: str, seed: int) -> RandomMission:
    """The random mission (family, seed) with its witness; the same arguments, the same mission."""
    if family not in _BUILDERS:
        raise ValueError(f"unknown family {family!r}; choose one of {', '.join(ALL_FAMILIES)}")
    seed = _check_seed(seed)
    tag = zlib.crc32(family.encode())
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(np.random.SeedSequence([tag, seed, attempt]))
        try:
            start, regions, spec, T, points, times = _BUILDERS[family](rng)
            return _finish(family, seed, attempt, start, regions, spec, T, points, times)
        except _Redraw:
            continue
    raise RuntimeError(f"random mission {family}:{seed}: no feasible draw in {MAX_ATTEMPTS} attempts")


def _finish(family, seed, attempt, start, regions, spec, T, points, times) -> RandomMission:
    if len(points) > MAX_WITNESS_POINTS:
        raise _Redraw("witness has too many points for the planner")
    n_targets = sum(1 for n in regions if not _is_obstacle(n))
    if n_targets > MAX_TARGETS:
        raise AssertionError(f"{n_targets} targets > {MAX_TARGETS}")
    document = {
        "name": f"random_{family}_{seed}",
        "horizon": float(T),
        "start": [float(x) for x in start],
        "workspace": {"min": list(WORKSPACE_LO), "max": list(WORKSPACE_HI)},
        "limits": {"velocity": VELOCITY, "acceleration": ACCELERATION},
        "regions": {name: {"min": [float(x) for x in b.lo], "max": [float(x) for x in b.hi]}
                    for name, b in regions.items()},
        "spec": spec,
    }
    mission = mission_from_dict(document, source=f"random:{family}:{seed}")
    witness = RestToRestSpline(points, times)
    # limits: per-axis peaks of the sampled witness (the durations guarantee them analytically)
    vmax, amax = witness.max_abs_derivatives()
    if np.any(vmax > VELOCITY * (1 + 1e-9)) or np.any(amax > ACCELERATION * (1 + 1e-9)):
        raise AssertionError(f"witness exceeds the limits: |v| {vmax}, |a| {amax}")
    if np.any(points < mission.workspace.lo) or np.any(points > mission.workspace.hi):
        raise AssertionError("witness leaves the workspace")
    rho = robustness(mission.formula, witness, mission.regions)
    if not rho > WITNESS_MARGIN:
        raise _Redraw(f"witness robustness {rho:.3f} <= {WITNESS_MARGIN}")
    return RandomMission(family, seed, document, mission, witness, rho, attempt)


def batch_seed(seed: int, index: int) -> int:
    """The seed of mission `index` of generate_batch(..., seed): a 32-bit SeedSequence draw."""
    ss = np.random.SeedSequence([_check_seed(seed), _check_seed(index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def generate_batch(count: int, seed: int, families=FAMILIES) -> list[RandomMission]:
    """`count` missions, cycling through `families`; mission i is generate(families[i % n],
    batch_seed(seed, i)), so any one of them can be regenerated alone from its family and seed."""
    families = tuple(families)
    if not families:
        raise ValueError("need at least one family")
    for fam in families:
        if fam not in _BUILDERS:
            raise ValueError(f"unknown family {fam!r}; choose one of {', '.join(ALL_FAMILIES)}")
    return [generate(families[i % len(families)], batch_seed(seed, i)) for i in range(int(count))]


def describe(rm: RandomMission) -> str:
    """One table line: family, seed, targets, obstacles, horizon, witness end and robustness."""
    return (f"{rm.family:<14} seed {rm.seed:>10}  targets {rm.n_targets:>2}  obstacles "
            f"{rm.n_obstacles:>2}  T {rm.mission.horizon:>4g} s  witness {rm.witness.t_end:6.2f} s, "
            f"{len(rm.witness.points):>2} pts, rho {rm.witness_robustness:.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stl_planner.random_missions",
                                 description="Seeded random STL missions with a feasibility witness.")
    ap.add_argument("--family", choices=ALL_FAMILIES, action="append",
                    help=f"family (repeatable; default: {', '.join(FAMILIES)})")
    ap.add_argument("--seed", type=seed_argument, default=0)
    ap.add_argument("--count", type=whole_number_argument("count", 1), default=None,
                    help="a batch of this many (seeds derived from --seed); default: one mission "
                         "per family with --seed itself")
    ap.add_argument("--yaml", action="store_true", help="print the documents instead of a table")
    ap.add_argument("--out", type=Path, help="also write each document to OUT/<name>.yaml")
    args = ap.parse_args(argv)
    families = tuple(args.family or FAMILIES)
    if args.count is None:
        missions = [generate(f, args.seed) for f in families]
    else:
        missions = generate_batch(args.count, args.seed, families)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
    for rm in missions:
        print(rm.to_yaml() if args.yaml else describe(rm))
        if args.out:
            (args.out / f"{rm.document['name']}.yaml").write_text(rm.to_yaml())
    return 0


if __name__ == "__main__":
    sys.exit(main())
