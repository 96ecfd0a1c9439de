"""A planner's own initial guess: a tour through the formula's regions, built before any solve.

IPOPT finds a local optimum of a very non-convex problem, so where it starts decides what it
finds. The guess is a control polygon that already visits one region of every required task,
in deadline order, detours around obstacle boxes, splits segments whose hull (2.48) would touch
an obstacle, and *dwells* where a task asks to stay (F G) or to wait for its window to open:
for Catmull-Rom a dwell is a short zig-zag inside the region, because time along the spline is
tied to distance by (4.2); for rest-to-rest it is simply a longer segment duration. A task whose
dwell comes last needs no dwell points at all, as the plan hovers at its last point, so the
planner also tries the order with each dwell task moved to the end and keeps the guess with the
best smooth robustness.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from . import spec as stl
from .mission import Box
from .roadmap import Roadmaps
from .splines import CENTRIPETAL_BETA


@dataclass
class Goal:
    box: Box
    a: float          # window in which the visit (or the dwell's start) must happen
    b: float
    dwell: float      # seconds to stay inside
    task: int         # index of the TemporalTask (for auxiliary variables)
    guards: tuple = ()   # boxes to keep out of until this goal is reached (phi U psi, phi = !R)


MAX_ALTERNATIVES = 16   # alternatives of one group the first stage may choose from
MIN_STAY_S = 0.2        # the shortest a stay becomes when the tour runs late (`fitted_holds`)
DWELL_START_AFTER_S = 0.25   # a dwell's start variable, this long after its arrival (or opening)


class _TargetBoxes(stl.Semantics):
    """The boxes where a state formula holds, one per way of making it true: a positive atom's
    box; a disjunction's boxes, each (F (A | B) can be met in A or in B); a conjunction's
    intersections that are not empty (or its first box, if none is)."""

    def __init__(self, regions: dict):
        self.regions = regions

    def atom(self, atom: stl.Atom) -> list[Box]:
        return [] if atom.negated else [self.regions[atom.region]]

    def disjunction(self, values: list) -> list[Box]:
        return [box for boxes in values for box in boxes]

    def conjunction(self, values: list) -> list[Box]:
        choices = [boxes for boxes in values if boxes]
        if not choices:
            return []
        met = []
        for combination in itertools.islice(itertools.product(*choices), MAX_ALTERNATIVES):
            lo = np.max([box.lo for box in combination], axis=0)
            hi = np.min([box.hi for box in combination], axis=0)
            if np.all(hi > lo):
                met.append(Box(lo, hi))
        return met or [choices[0][0]]


def _target_boxes(state: stl.Formula, regions: dict) -> list[Box]:
    return state.evaluate(_TargetBoxes(regions))


def requirements(frag: stl.Fragment | None, tasks: list, regions: dict) -> list[list[list[Goal]]]:
    """Groups of alternatives of goal lists: every group needs one of its alternatives.

    One group per top-level conjunct, in order (a conjunct with nothing to visit, such as an
    avoidance, has an empty group), so group g is the planner's conjunct g.
    """
    if frag is None:
        return []
    parts = frag.operands("&")
    groups = []
    for part in parts:
        alts = part.operands("|")
        options = []
        for alt in alts:
            # each task's goals, one per box it can be met in; the alternative's choices are
            # their combinations (the first: every task's first box)
            choices = []
            for task in stl.fragment_tasks(alt):
                boxes = _target_boxes(task.state, regions)
                if not boxes:
                    continue
                idx = tasks.index(task)
                earliest, latest, dwell = task.visit()
                guards = (tuple(regions[at.region] for at in stl.atoms(task.hold) if at.negated)
                          if task.hold is not None else ())
                # (a negative dwell: repeated visits, scheduled by cycling, see _cycle)
                choices.append([Goal(box, earliest, latest, dwell, idx, guards) for box in boxes])
            if choices:
                options += [list(goals) for goals in itertools.islice(itertools.product(*choices), MAX_ALTERNATIVES)]
        groups.append(options)
    return groups


def _dwell_start(arrival: float, opens: float, task) -> float:
    """A dwell's start variable: DWELL_START_AFTER_S after the arrival, not before its window
    opens, within the task's bounds."""
    return float(np.clip(max(arrival, opens) + DWELL_START_AFTER_S, task.a, task.b))


def _inside(p, box: Box) -> bool:
    return bool(np.all(p > box.lo) and np.all(p < box.hi))


def _segment_hits_box(p, q, box: Box, pad: float) -> bool:
    """Does segment p->q pass within `pad` (Chebyshev) of box? Slab test on the padded box."""
    lo, hi = box.lo - pad, box.hi + pad
    d = q - p
    t0, t1 = 0.0, 1.0
    for j in range(len(p)):
        if abs(d[j]) < 1e-12:
            if p[j] < lo[j] or p[j] > hi[j]:
                return False
            continue
        u, v = (lo[j] - p[j]) / d[j], (hi[j] - p[j]) / d[j]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 > t1:
            return False
    return True


class GuessBuilder:
    """Builds candidate tours (the planner's first stage) and turns each into control points."""

    # free timing: cruise at this fraction of the per-axis speed limit (the guess is then
    # stretched or squeezed onto the limits by the timing object)
    FREE_CRUISE = 0.8

    def __init__(self, mission, frag, tasks, obstacles: list[Box], spline: str, gamma: float,
                 delta: float, clearance: float, free_timing: bool = False):
        self.m, self.tasks, self.obstacles = mission, tasks, obstacles
        self.spline, self.gamma, self.delta, self.clearance = spline, gamma, delta, clearance
        self.free_timing = free_timing
        # every leg timed from rest to rest, (2.34)/(2.35), instead of free timing's cruise: the
        # slower and surer clock of SplinePlanner's last try (`_rest_legs_retry`)
        self.rest_legs = False
        self.groups = requirements(frag, tasks, mission.regions)
        ws = mission.workspace
        self.ws_lo, self.ws_hi = ws.lo + 1e-3, ws.hi - 1e-3
        self._roadmaps: dict = {}
        self._leg_times: dict = {}     # (from, to, guards in force, rest_legs) -> seconds or None
        self.guards: tuple = ()     # until-guards in force while a tour is being built
        self.needed = 0             # control points the last tour wanted (before padding to N)

    # --- timing
    def seg_time(self, p, q) -> float:
        if not self.rest_legs:
            if self.free_timing:
                return float(np.max(np.abs(q - p))) / (self.FREE_CRUISE * self.m.limits.velocity) + 0.2
            if self.spline == "catmull_rom":
                return self.gamma * float(np.sqrt(np.sum((q - p) ** 2) + self.delta ** 2)) ** CENTRIPETAL_BETA
        lim = self.m.limits
        # (2.34)/(2.35): shortest rest-to-rest duration within the velocity and acceleration bounds
        dmax = float(np.max(np.abs(q - p)))
        return max(0.1, 15 / 8 * dmax / lim.velocity, np.sqrt(10 * np.sqrt(3) * dmax / (3 * lim.acceleration)))

    # --- geometry
    def path(self, p, q) -> list[np.ndarray]:
        """Waypoints after p up to q: the shortest path around the obstacle boxes (and the
        until-guards still in force) on the visibility graph; corner detours if none exists."""
        found = self.shortest_path(p, q)
        return found if found is not None else self._detour(p, q, depth=0)

    def shortest_path(self, p, q) -> list[np.ndarray] | None:
        """The visibility graph's path, or None if q cannot be reached at all."""
        boxes = tuple(self.obstacles) + tuple(g for g in self.guards if not _inside(p, g))
        key = tuple(id(b) for b in boxes)
        if key not in self._roadmaps:
            self._roadmaps[key] = Roadmaps(list(boxes), self.m.workspace)
        found = self._roadmaps[key].path(p, q)
        return None if found is None else [np.asarray(w, float) for w in found[0]]

    def _shortest_time(self, p, q) -> float | None:
        """The time `shortest_path(p, q)` takes, None where there is none. Cached: the beam
        search of `tours` times the same legs between the same goals over and over."""
        key = (p.tobytes(), q.tobytes(), tuple(id(g) for g in self.guards if not _inside(p, g)), self.rest_legs)
        if key not in self._leg_times:
            waypoints = self.shortest_path(p, q)
            self._leg_times[key] = None if waypoints is None else self._chain_time(p, waypoints)
        return self._leg_times[key]

    def _chain_time(self, p, waypoints) -> float:
        """The time from p through `waypoints`, leg by leg (`seg_time`)."""
        return sum(self.seg_time(a, b) for a, b in zip([p] + waypoints[:-1], waypoints))

    def _detour(self, p, q, depth) -> list:
        pad = self.clearance
        for box in self.obstacles:
            if depth < 4 and _segment_hits_box(p, q, box, 0.5 * pad):
                corners = self._corners(box, pad)
                best = min(corners, key=lambda c: np.linalg.norm(c - p) + np.linalg.norm(q - c)
                           + (1e3 if _segment_hits_box(p, c, box, 0.5 * pad)
                              or _segment_hits_box(c, q, box, 0.5 * pad) else 0.0))
                return self._detour(p, best, depth + 1) + self._detour(best, q, depth + 1)
        return [q]

    def intrusion(self, p, q) -> float:
        """How far the segment's hull (h = L/4, CR only) reaches into the nearest obstacle."""
        if self.spline != "catmull_rom" or not self.obstacles:
            return 0.0
        h = np.linalg.norm(q - p) / 4
        worst = 0.0
        for box in self.obstacles:
            lo, hi = 0.0, h + self.clearance
            if not _segment_hits_box(p, q, box, hi):
                continue
            for _ in range(12):   # bisect the padding at which the segment first touches the box
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if _segment_hits_box(p, q, box, mid) else (mid, hi)
            worst = max(worst, h + self.clearance - lo)
        return worst

    def _corners(self, box: Box, pad) -> list:
        lo, hi = box.lo - pad, box.hi + pad
        d = len(lo)
        planar = [np.array([x, y]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
        out = []
        for c in planar:
            if d == 3:
                c = np.array([c[0], c[1], 0.5 * (box.lo[2] + box.hi[2])])
            out.append(np.clip(c, self.ws_lo, self.ws_hi))
        return out

    def dwell_points(self, box: Box, seconds: float) -> list:
        """Catmull-Rom points that stay inside `box` for about `seconds`, entry point first.

        A zig-zag of k legs of length L along the box's longest axis takes k*gamma*sqrt(L) (4.2)
        and keeps a margin of half-width - L/2 - L/4 (its hull, (2.48)); take the fewest legs
        that keep at least 40% of the half-width.
        """
        half = 0.5 * (box.hi - box.lo)
        axis = int(np.argmax(half))
        for legs in range(1, 7):
            L = (seconds / (legs * self.gamma)) ** 2
            if half[axis] - 0.75 * L >= 0.4 * half[axis]:
                break
        e = np.zeros_like(half)
        e[axis] = 0.5 * L
        c = box.center
        side = 1.0 if self.pts[-2][axis] > c[axis] else -1.0    # enter on the near side
        return [c + side * e * (1 if i % 2 == 0 else -1) for i in range(legs + 1)]

    # --- tour
    def wanted(self, skip=()) -> list:
        return [g for g in range(len(self.groups)) if self.groups[g] and g not in skip]

    def greedy_order(self, start, last_groups=(), skip=()) -> list:
        """Earliest deadline first, each group's nearest alternative, ties by travel time (the
        planner's guess before it had a first stage; still one of its candidates)."""
        wanted = self.wanted(skip)
        pending = [g for g in wanted if g not in last_groups] + [g for g in last_groups if g in wanted]
        order, here = [], np.asarray(start, float)
        while pending:
            free = [g for g in pending if g not in last_groups] or pending
            nearest = {g: min(range(len(self.groups[g])),
                              key=lambda a: self.seg_time(here, self.groups[g][a][0].box.center)) for g in free}
            g = min(free, key=lambda g: (round(self.groups[g][nearest[g]][0].b),
                                         self.seg_time(here, self.groups[g][nearest[g]][0].box.center)))
            pending.remove(g)
            order.append((g, nearest[g]))
            here = self.groups[g][nearest[g]][-1].box.center
        return order

    def tours(self, start, t0, skip=(), count: int = 4, budget: int = 2000,
              beam: int = 16) -> list:
        """The first stage: up to `count` tours (lists of (group, alternative)), best first.

        A beam search over which alternative of every group to take and in which order, on the
        visibility graph's shortest paths timed by `seg_time`: a tour is ranked by its worst
        time slack over the goals' windows (capped at 2 s: beyond that, shorter is better),
        then by its duration. The budget counts partial tours, not seconds, so the same mission
        always gives the same tours: past `budget` extensions the search stops and completes its
        best partial tours greedily.

        Should the best tour miss a deadline, the search runs again with every partial tour also
        ranked by the goals it can no longer reach in time (`_missed_by`), and its tours are
        taken instead if its best one is better (sequenced:872833332: T1, due at 13 s, came last
        in every tour of the first search, because partial tours that put it off looked best until
        its deadline had passed; every plan missed it). Only then: ranking every search that way
        changed the tours, and with them the automatic N, of stlpy_random_multitarget, whose
        every goal is due at the horizon (N 10 -> 11, 91 -> 257 ms; measured once).
        """
        start = np.asarray(start, float)
        wanted = self.wanted(skip)
        frontier = self._beam(start, t0, wanted, beam, budget, lambda t: np.inf)
        if frontier and frontier[0][3] < 0:
            retry = self._beam(start, t0, wanted, beam, budget, lambda t: self._missed_by(t, wanted))
            if retry and self._tour_key(retry[0]) < self._tour_key(frontier[0]):
                frontier = retry
        # each partial tour completed in the greedy order, then the greedy tour itself
        greedy = self.greedy_order(start, skip=skip)
        out = []
        for order, *_ in frontier:
            visited = {g for g, _ in order}
            out.append(list(order) + [step for step in greedy if step[0] not in visited])
        out.append(greedy)
        unique = []
        for order in out:
            if order not in unique:
                unique.append(order)
        return unique[:count]

    @staticmethod
    def _tour_key(partial, missed: float = np.inf):
        """A (partial) tour's rank, lower first: worst slack capped at 2 s (and at `missed`),
        then duration, then the order itself (so ties break the same way every time)."""
        order, _, now, worst, _ = partial
        return -min(worst, 2.0, missed), now, order

    def _beam(self, start, t0, wanted, beam: int, budget: int, missed) -> list:
        """The beam search of `tours`: its last frontier, best first. missed(partial): how late
        the partial tour is already bound to be (see `_missed_by`), +inf to rank by the visited
        goals alone."""
        extensions = 0
        # partial tour: (order, position, time, worst slack, guards still active)
        all_guards = tuple(gd for g in wanted for alt in self.groups[g] for goal in alt for gd in goal.guards)
        frontier = [((), start, float(t0), np.inf, all_guards)]
        for _ in range(len(wanted)):
            grown = []
            for order, here, now, worst, guards in frontier:
                done = {g for g, _ in order}
                for g in wanted:
                    if g in done:
                        continue
                    for a, alt in enumerate(self.groups[g]):
                        grown.append(self._extend(order + ((g, a),), here, now, worst, guards, alt))
            grown = [t for t in grown if t is not None]
            extensions += len(grown)
            grown.sort(key=lambda t: self._tour_key(t, missed(t)))
            frontier = grown[:beam] if grown else frontier
            if extensions > budget:
                break
        return frontier

    def _missed_by(self, partial, wanted) -> float:
        """How late a partial tour is already bound to be at a goal it has not visited yet (< 0),
        else +inf: each such goal is reached no sooner than straight from where the tour is
        (seg_time is subadditive, so no route through other goals is faster)."""
        order, here, now = partial[0], partial[1], partial[2]
        done = {g for g, _ in order}
        bound = np.inf
        for g in wanted:
            if g in done:
                continue
            best = -np.inf
            for alt in self.groups[g]:
                slack = min((goal.b - (now + self.seg_time(here, goal.box.center))
                             for goal in alt if goal.dwell >= 0), default=np.inf)
                best = max(best, slack)
            bound = min(bound, best)
        return bound if bound < 0 else np.inf

    def _extend(self, order, here, now, worst, guards, alt):
        self.guards = guards
        cycled = any(goal.dwell < 0 for g, a in order[:-1] for goal in self.groups[g][a])
        for goal in alt:
            if goal.dwell < 0 and cycled:
                continue          # (build's round-robin of every recurrence in the tour has it)
            seconds = self._shortest_time(here, goal.box.center)
            if seconds is None:        # walled in (e.g. a door whose key is not visited yet)
                self.guards = ()
                return None
            now += seconds
            if goal.dwell < 0:
                # the recurrences take turns from here until the last of their windows closes
                # (build's _cycle): first visit due a + tau, leave tau/2 after the last opens
                worst = min(worst, goal.a - 2 * goal.dwell - now)
                recurrences = [x for g, a in order for x in self.groups[g][a] if x.dwell < 0]
                now = max(now, max(x.b + x.dwell for x in recurrences))
                cycled = True
            else:
                now = max(now, goal.a + 0.5) + goal.dwell
                worst = min(worst, goal.b - (now - goal.dwell))
            here = goal.box.center
            guards = tuple(g for g in guards if all(g is not x for x in goal.guards))
        self.guards = ()
        return order, here, now, worst, guards

    def _skeleton(self, start, t0, N, last_groups=(), skip=(), order=None) -> None:
        """The tour `order` (default: the greedy order) as points in self.pts, with detours and
        dwells, before any spare point: every goal's visit; `needed` its number of points."""
        self.pts, self.stay, self.aux = [np.array(start, float)], [0.0], {}
        self.arrival_point: dict = {}    # task index -> (the point its visit arrives at, the window's opening)
        self.holds: dict = {}            # point index -> seconds its segment's stay may give back (`fitted_holds`)
        now = t0
        order = self.greedy_order(start, last_groups, skip) if order is None else order
        self.guards = tuple(gd for g, a in order for goal in self.groups[g][a] for gd in goal.guards)
        goals = [goal for g, a in order for goal in self.groups[g][a]]
        cycled = False
        for i, goal in enumerate(goals):
            final = all(later.dwell < 0 for later in goals[i + 1:])    # no visit after this goal
            if goal.dwell >= 0:
                now = self._visit(goal, now, final=final and (cycled or i == len(goals) - 1))
                self.guards = tuple(x for x in self.guards if all(x is not y for y in goal.guards))
            elif not cycled:
                # the tour's recurrences take turns from where the first of them stands in it
                # until their last window closes; the goals after them wait
                now = self._cycle([later for later in goals[i:] if later.dwell < 0], now, N, final)
                cycled = True
        self.guards = ()
        self.needed = len(self.pts)

    def needed_points(self, start, t0, N, order) -> int:
        """The points the tour `order` needs before spare points (automatic N)."""
        self._skeleton(start, t0, N, order=order)
        return self.needed

    def build(self, start, t0, N, last_groups=(), skip=(), order=None) -> tuple[np.ndarray, np.ndarray, dict]:
        """(points (N, d), segment durations (N-1,), auxiliary values by task index).

        First the skeleton (`_skeleton`); then the spare points split the segments whose hulls
        reach into obstacles, worst first; the rest hover at the end.
        """
        self._skeleton(start, t0, N, last_groups, skip, order)
        pts, stay = self.pts[:N], self.stay[:N]
        # (each split changes two segments' intrusions only: recomputing all of them at every
        # split was most of automatic N's time, 0.42 of 1.2 s building stlpy_narrow_passage)
        bad = [self.intrusion(pts[i], pts[i + 1]) for i in range(len(pts) - 1)] if len(pts) < N else []
        while len(pts) < N:
            i = int(np.argmax(bad)) if bad else 0
            if not bad or bad[i] <= 0:
                break
            pts.insert(i + 1, 0.5 * (pts[i] + pts[i + 1]))
            stay.insert(i + 1, 0.0)
            bad[i:i + 1] = [self.intrusion(pts[i], pts[i + 1]), self.intrusion(pts[i + 1], pts[i + 2])]
            self.arrival_point = {task: (k + (k > i), a) for task, (k, a) in self.arrival_point.items()}
            self.holds = {k + (k > i): seconds for k, seconds in self.holds.items()}
        while len(pts) < N:       # spare points hover at the end
            pts.append(pts[-1] + 1e-3 * (len(pts) % 2))
            stay.append(0.0)
        self.arrival_point = {task: (min(k, N - 1), a) for task, (k, a) in self.arrival_point.items()}
        self.holds = {k: seconds for k, seconds in self.holds.items() if k < N}
        points = np.clip(np.array(pts), self.ws_lo, self.ws_hi)
        points[0] = start
        durs = np.array([max(self.seg_time(points[i], points[i + 1]), stay[i + 1]) for i in range(N - 1)])
        return points, durs, self.aux

    def fitted_holds(self, planned, fitted) -> np.ndarray:
        """The last build's segment durations `fitted` to the limits (stretched from `planned`,
        its own clock), with each stay that waits for an absolute time (a window to open, a hold
        or the recurrences' windows to close) shortened by as much as the tour now runs late
        there: the first stage's clock is optimistic about legs from rest (2.1 s to A, 4.0 s fitted),
        and a stay of the planned length then pushed every later goal back (F[0,4] G[0,6] A &
        F[0,15] B: B after the deadline). A dwell's own length is never shortened."""
        fitted = np.array(fitted, float)
        for point in sorted(self.holds):
            k = point - 1                 # the segment that ends at the point
            late = float(np.sum(fitted[:k]) - np.sum(planned[:k]))
            cut = min(late, self.holds[point], fitted[k] - MIN_STAY_S)
            if cut > 0:
                fitted[k] -= cut
        return fitted

    def retimed_aux(self, times) -> dict:
        """The last build's auxiliary start times for the control points' times `times` (the
        guess's durations once fitted to the limits, or squeezed): each visit's start variable
        right after its arrival, as build() set it on its own clock (`_dwell_start`)."""
        return {task_index: _dwell_start(times[k], opens, self.tasks[task_index])
                for task_index, (k, opens) in self.arrival_point.items()}

    def _go(self, target, now) -> float:
        waypoints, seconds = self.route(self.pts[-1], target)
        self.pts.extend(waypoints)
        self.stay.extend([0.0] * len(waypoints))
        return now + seconds

    def aim(self, box: Box, now: float, deadline: float) -> np.ndarray:
        """Where to enter a region: its centre (most robust), unless that would miss the
        deadline; then the nearest point of its inner half (centre +- half the half-width)."""
        c, half = box.center, 0.5 * (box.hi - box.lo)
        if now + self.route(self.pts[-1], c)[1] <= deadline - 0.5:
            return c
        return np.clip(self.pts[-1], c - 0.5 * half, c + 0.5 * half)

    def route(self, p, q) -> tuple[list, float]:
        """Waypoints from p to q around the obstacles, and the time they take."""
        waypoints = self.path(p, q)
        return waypoints, self._chain_time(p, waypoints)

    def _visit(self, goal: Goal, now, final: bool) -> float:
        c = self.aim(goal.box, now, goal.b)
        now = self._go(c, now)
        task = self.tasks[goal.task]
        wait = max(0.0, goal.a - now + 0.5)
        dwell = goal.dwell + (0.5 if goal.dwell > 0 else 0.0)
        if task.has_start_variable:
            self.aux[goal.task] = _dwell_start(now, goal.a, task)
            self.arrival_point[goal.task] = (len(self.pts) - 1, goal.a)
        if final:                      # the hover after the last point does the dwelling
            return now + dwell
        # a dwell's start variable follows its arrival: only the wait is tied to the clock
        return self._stay(goal.box, now, wait + dwell, wait if task.has_start_variable else wait + dwell)

    def _stay(self, box: Box, now, need, until_clock: float) -> float:
        """Stay `need` seconds in `box`, where the tour has just arrived; the last
        `until_clock` of them only wait for an absolute time (`fitted_holds`)."""
        if need <= 0:
            return now
        if self.spline == "rest_to_rest":
            self.pts.append(self.pts[-1] + 1e-3)   # stay: a second point in the region, its duration is free
            self.stay.append(need)
            self.holds[len(self.pts) - 1] = until_clock
            return now + need
        if self.free_timing:
            # brake, then hold: a long segment right after the arrival would keep the arrival
            # speed as its tangent and bulge out of the region; a short braking segment first
            # leaves the hold a near-zero tangent there. The braking is time in the region too
            # (G[4,20] A & F[0,25] B: holding `need` after braking left A at 23 s, too late for
            # B, and the plan from there missed B).
            brake = self.m.limits.velocity / self.m.limits.acceleration
            if need <= 3 * brake:
                self.pts += [self.pts[-1] + 1e-3, self.pts[-1] + 2e-3]
                self.stay += [brake, max(need - brake, 0.0)]
                self.holds[len(self.pts) - 1] = min(until_clock, need - brake)
                return now + max(brake, need)
            # A long hold also takes the next leg's speed as its end tangent ((2.46): about the
            # leg's length over its duration) and bulges back by ~0.15 x that x the hold's
            # duration (0.66 m for 12.5 s before a 4 s leg: F[0,5] G[0,14] A & F[0,25] B): a
            # short segment to pull away leaves it near zero at that end too. Not for short holds:
            # the extra point made stlpy_either_or's 5 s dwell slower (130 -> 2,800 ms, rho
            # 0.492 -> 0.422; measured once)
            self.pts += [self.pts[-1] + 1e-3, self.pts[-1] + 2e-3, self.pts[-1] + 3e-3]
            self.stay += [brake, need - 2 * brake, brake]
            self.holds[len(self.pts) - 2] = min(until_clock, need - 2 * brake)
            return now + need
        extra = self.dwell_points(box, need)
        self.pts[-1] = extra[0]       # the centre we headed for becomes the zig-zag's entry
        self.pts.extend(extra[1:])
        self.stay.extend([0.0] * (len(extra) - 1))
        return now + need

    def _cycle(self, goals: list, now, N, final: bool) -> float:
        """G[a,b] F[0,tau]: keep visiting the regions round-robin until the last window closes;
        at one region (or several with one centre), stay there: each leg to where the tour already
        is took no time, so the round-robin filled every point up to N with the same visit
        (G[0,5] F[0,2] A: N = 29, G[10.5,11] F[0,1] A: 40). The hover after the last point
        does that staying when no visit follows (`final`); else the tour leaves half a window
        after the last one opens (dwell = -tau/2). Returns the time it leaves."""
        end = max(g.b for g in goals)
        centres = [g.box.center for g in goals]
        i = 0
        while now < end and len(self.pts) < N:
            target = centres[i % len(centres)]
            i += 1
            if np.array_equal(target, self.pts[-1]):
                if all(np.array_equal(c, target) for c in centres):
                    if final:
                        break    # hovering here from now on visits it as often as asked
                    leave = max(g.b + g.dwell for g in goals)
                    return self._stay(goals[0].box, now, leave - now, leave - now)
                continue
            now = self._go(target, now)
        return now
