"""A proof that a mission has no solution: a mixed-integer relaxation on sampled times.

Every trajectory that satisfies the formula (exact rho >= 0), stays in the workspace, starts at
rest at the mission's start and keeps the per-axis limits gives a feasible point of the
mixed-integer linear program built here. So when HiGHS proves the program infeasible, no
trajectory at all (spline or not, planned by anyone) satisfies the mission; when it finds a
point, nothing is proved. The program is looser than the mission in three ways, each in the
direction that keeps that implication:

* positions exist only at the samples t_k = k dt, tied together by the limits alone:
  |x_{k+1} - x_k| <= v dt, |x_{k+1} - 2 x_k + x_{k-1}| <= a dt^2 (the second difference is the
  acceleration integrated against a triangle of area dt^2), |x_1 - x_0| <= a dt^2 / 2 (from rest);
* obstacles, doors and regions are checked at the samples only;
* a sub-formula that holds at some time t is read at a sample t_k with |t - t_k| <= delta, where
  delta is 0 at the root and for what an always (or until's left side) needs at every sample, and
  dt/2 for the one time an eventually (or until's right side) chooses: "inside B" is then
  checked in B grown by v delta per axis, "outside B" outside B shrunk by v delta, and the
  windows of the time operators widen (F) or shrink (G) by delta.

One bound that every trajectory keeps makes it smaller: a region further from the start (on
some axis) than anything can go from rest by t_k + delta is not reached there, so its literal
is false (here the door puzzle's proof went from 218-235 to 147 s, and finding its point at
dt = 0.5 s from 2.0 to 0.7 s).

Each (sub-formula, delta, sample) that the root needs gets one binary that may be 1 only if the
relaxed condition holds (big-M rows); the root's binary at t_0 is fixed to 1. Finer dt is
tighter and larger: the stlpy door puzzle needs dt = 0.25 s.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix

from ros_common.interrupts import EXIT_INTERRUPTED

from . import spec as stl
from .executables import interrupted

_EPS = 1e-9        # seconds: F windows are widened and G windows shrunk by it (rounding)


@dataclass(frozen=True)
class Certificate:
    """The outcome of one relaxation: `infeasible` is a proof; otherwise nothing is proved."""
    infeasible: bool
    status: str            # "infeasible", "relaxation feasible", "limit reached" (time or
                           # nodes), or HiGHS's message
    dt: float
    samples: int
    binaries: int
    rows: int
    solve_time_s: float
    start: tuple = ()      # where the vehicle starts, at rest

    def reason(self, mission) -> str:
        if self.infeasible:
            return (f"no trajectory satisfies {mission.name}: from rest at {list(self.start)}, "
                    f"inside the workspace, within |v| <= {mission.limits.velocity:g} m/s and "
                    f"|a| <= {mission.limits.acceleration:g} m/s^2 per axis, even its relaxation "
                    f"on samples every {self.dt:g} s has no solution (HiGHS, {self.binaries} "
                    f"binaries, {self.solve_time_s:.1f} s)")
        return (f"not proved: {self.status} at dt = {self.dt:g} s ({self.binaries} binaries, "
                f"{self.solve_time_s:.1f} s); a finer dt may still prove it, or a solution exists")


class _Program:
    """Columns, bounds and sparse rows of the MILP, added to as the formula asks for literals."""

    def __init__(self):
        self.lb, self.ub, self.integer = [], [], []
        self.rows, self.cols, self.vals, self.lo, self.hi = [], [], [], [], []

    def column(self, lb: float, ub: float, integer: bool) -> int:
        self.lb.append(lb)
        self.ub.append(ub)
        self.integer.append(1 if integer else 0)
        return len(self.lb) - 1

    def binary(self) -> int:
        return self.column(0.0, 1.0, True)

    def row(self, coefficients: dict, lo: float, hi: float):
        r = len(self.lo)
        for col, val in coefficients.items():
            self.rows.append(r)
            self.cols.append(col)
            self.vals.append(val)
        self.lo.append(lo)
        self.hi.append(hi)

    def at_most_if(self, z: int, column: int, bound: float):
        """z = 1 implies x <= bound, with the smallest big-M the column's bounds allow."""
        big_m = self.ub[column] - bound
        if big_m > 0.0:
            self.row({column: 1.0, z: big_m}, -np.inf, bound + big_m)

    def at_least_if(self, z: int, column: int, bound: float):
        """z = 1 implies x >= bound."""
        big_m = bound - self.lb[column]
        if big_m > 0.0:
            self.row({column: 1.0, z: -big_m}, bound - big_m, np.inf)


class _Relaxation(stl.Semantics):
    """Each formula's value is a function (delta, k) -> the column of its binary literal."""

    def __init__(self, mission, dt: float, program: _Program, positions: np.ndarray, start: np.ndarray):
        self.mission, self.dt, self.p, self.x, self.start = mission, dt, program, positions, start
        self.last = positions.shape[0] - 1
        self.v = mission.limits.velocity
        self.true = program.column(1.0, 1.0, True)
        self.false = program.column(0.0, 0.0, True)

    @staticmethod
    def _memo(make):
        cache = {}

        def literal(delta, k):
            if (delta, k) not in cache:
                cache[(delta, k)] = make(delta, k)
            return cache[(delta, k)]
        return literal

    def _samples(self, lo_time: float, hi_time: float) -> range:
        lo = max(0, math.ceil(lo_time / self.dt))
        hi = min(self.last, math.floor(hi_time / self.dt))
        return range(lo, hi + 1)

    def _widened(self, lo_time, hi_time) -> range:
        return self._samples(lo_time - _EPS, hi_time + _EPS)

    def _shrunk(self, lo_time, hi_time) -> range:
        return self._samples(lo_time + _EPS, hi_time - _EPS)

    def _reach(self, t: float) -> float:
        """How far (per axis) anything can be from its start after t seconds from rest."""
        v, a = self.v, self.mission.limits.acceleration
        return a * t * t / 2.0 if t <= v / a else v * t - v * v / (2.0 * a)

    def atom(self, atom: stl.Atom):
        box = self.mission.regions[atom.region]
        ws = self.mission.workspace
        gap = float(np.max(np.maximum(box.lo - self.start, self.start - box.hi)))   # <= 0 inside

        def inside(delta, k):
            lo, hi = box.lo - self.v * delta, box.hi + self.v * delta
            if np.any(lo > ws.hi) or np.any(hi < ws.lo):
                return self.false
            if gap > self._reach(k * self.dt + delta):    # out of reach by t_k + delta
                return self.false
            z = self.p.binary()
            for i in range(len(lo)):
                self.p.at_most_if(z, self.x[k, i], hi[i])
                self.p.at_least_if(z, self.x[k, i], lo[i])
            return z

        def outside(delta, k):
            lo, hi = box.lo + self.v * delta, box.hi - self.v * delta
            if np.any(lo >= hi):
                return self.true
            z, faces = self.p.binary(), []
            for i in range(len(lo)):
                below, above = self.p.binary(), self.p.binary()
                self.p.at_most_if(below, self.x[k, i], lo[i])
                self.p.at_least_if(above, self.x[k, i], hi[i])
                faces += [below, above]
            return self._any(faces, z)
        return self._memo(outside if atom.negated else inside)

    # HiGHS's search depends on the order of columns and rows (the door puzzle's point at dt = 0.5 s
    # took 0.7 s in this order, 0.9-6.0 s in others): so _any and _all take a binary made before
    # the literals it stands for where the program makes it first, and _all reads its literals
    # one by one (a generator: each literal's rows, then the row tying it)
    def _any(self, literals: list, z: int | None = None) -> int:
        """A binary (z, or a new one) that may be 1 only if one of `literals` is (false if there
        are none)."""
        if not literals:
            return self.false
        z = self.p.binary() if z is None else z
        self.p.row({z: 1.0, **{c: -1.0 for c in literals}}, -np.inf, 0.0)
        return z

    def _all(self, literals, z: int | None = None) -> int:
        """A binary (z, or a new one) that may be 1 only if every one of `literals` is."""
        z = self.p.binary() if z is None else z
        for c in literals:
            self.p.row({z: 1.0, c: -1.0}, -np.inf, 0.0)
        return z

    def conjunction(self, values: list):
        return self._memo(lambda delta, k: self._all([child(delta, k) for child in values]))

    def disjunction(self, values: list):
        return self._memo(lambda delta, k: self._any([child(delta, k) for child in values]))

    def eventually(self, a, b, value):
        half = self.dt / 2.0

        def literal(delta, k):
            t = k * self.dt
            return self._any([value(half, j) for j in self._widened(t + a - delta - half, t + b + delta + half)])
        return self._memo(literal)

    def always(self, a, b, value):
        def literal(delta, k):
            t = k * self.dt
            return self._all([value(0.0, j) for j in self._shrunk(t + a + delta, t + b - delta)])
        return self._memo(literal)

    def until(self, a, b, left, right):
        half = self.dt / 2.0

        def literal(delta, k):
            t = k * self.dt
            ends = []
            for j in self._widened(t + a - delta - half, t + b + delta + half):
                # right holds near t_j, and left on every sample from t to before it
                end, lefts = self.p.binary(), (left(0.0, i) for i in self._shrunk(t + delta, j * self.dt - half))
                ends.append(self._all(itertools.chain([right(half, j)], lefts), end))
            return self._any(ends)
        return self._memo(literal)


def relaxation(mission, dt: float, start=None):
    """The program of `mission` from rest at `start` (default: the mission's) on samples every
    `dt`: (program, position columns (samples x dim), the root's column). Exposed so a test can
    pin a known solution's samples on it."""
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    v, acc = mission.limits.velocity, mission.limits.acceleration
    ws = mission.workspace
    start = np.asarray(mission.start if start is None else start, float)
    last = math.ceil(mission.formula.time_bound() / dt - _EPS) + 1
    p = _Program()
    x = np.array([[p.column(ws.lo[i], ws.hi[i], False) for i in range(len(start))]
                  for _ in range(last + 1)])
    for i, s in enumerate(start):
        p.lb[x[0, i]] = p.ub[x[0, i]] = float(s)
        p.row({x[1, i]: 1.0}, s - acc * dt * dt / 2.0, s + acc * dt * dt / 2.0)      # from rest
        for k in range(last):
            p.row({x[k + 1, i]: 1.0, x[k, i]: -1.0}, -v * dt, v * dt)
        for k in range(1, last):
            p.row({x[k + 1, i]: 1.0, x[k, i]: -2.0, x[k - 1, i]: 1.0}, -acc * dt * dt, acc * dt * dt)
    root = mission.formula.evaluate(_Relaxation(mission, dt, p, x, start))(0.0, 0)
    p.lb[root] = 1.0
    return p, x, root


def solve(program: _Program, time_limit_s: float, node_limit: int | None = None):
    """HiGHS on the program: scipy's OptimizeResult (status 0 a point, 1 a limit, 2 infeasible)."""
    n = len(program.lb)
    a = coo_matrix((program.vals, (program.rows, program.cols)), shape=(len(program.lo), n)).tocsr()
    options = {"time_limit": float(time_limit_s), "disp": False}
    if node_limit is not None:
        options["node_limit"] = int(node_limit)
    return milp(np.zeros(n), constraints=LinearConstraint(a, program.lo, program.hi),
                bounds=Bounds(program.lb, program.ub), integrality=np.array(program.integer),
                options=options)


def certify(mission, dt: float = 0.25, time_limit_s: float = 1200.0, start=None,
            node_limit: int | None = None) -> Certificate:
    """Try to prove that no trajectory from rest at `start` (default: the mission's) satisfies
    `mission` (see the module docstring). node_limit: a budget of branch-and-bound nodes (the
    same mission then gets the same verdict on any machine, unless time_limit_s comes first)."""
    if not (time_limit_s > 0.0):
        raise ValueError(f"the time limit must be positive, got {time_limit_s!r}")
    begin = np.asarray(mission.start if start is None else start, float)
    if not np.all((begin >= mission.workspace.lo) & (begin <= mission.workspace.hi)):
        # (the relaxation keeps every sample inside the workspace: it would prove nothing true)
        return Certificate(infeasible=False, status="the start is outside the workspace", dt=dt,
                           samples=0, binaries=0, rows=0, solve_time_s=0.0, start=tuple(begin.tolist()))
    program, x, _ = relaxation(mission, dt, begin)
    started = time.perf_counter()
    result = solve(program, time_limit_s, node_limit)
    status = {0: "relaxation feasible", 1: "limit reached", 2: "infeasible"}.get(result.status, result.message)
    return Certificate(infeasible=result.status == 2, status=status, dt=dt, samples=x.shape[0],
                       binaries=int(sum(program.integer)) - 2, rows=len(program.lo),
                       solve_time_s=time.perf_counter() - started,
                       start=tuple(begin.tolist()))


EXIT_PROVED, EXIT_NOT_PROVED, EXIT_USAGE = 0, 1, 2


def main(argv=None) -> int:
    """stl-certify MISSION [--dt S] [--time-limit S] [--json FILE]: exit 0 when the mission is
    proved to have no solution, 1 when it is not (nothing is then claimed), 2 on a bad argument
    or mission file, 130 on Ctrl-C."""
    import argparse
    import json
    import os
    import sys
    import threading
    from pathlib import Path

    from .mission import MissionError, load_mission, resolve_mission

    ap = argparse.ArgumentParser(prog="stl-certify", description=__doc__.split("\n\n")[0])
    ap.add_argument("mission", help="a mission file, or the name of a shipped mission")
    ap.add_argument("--dt", type=float, default=0.25, help="sample period of the relaxation, s (default 0.25)")
    ap.add_argument("--time-limit", type=float, default=1200.0,
                    help="HiGHS's time limit, s (default 1200; the door puzzle takes 2.5 minutes "
                         "on 2 cores)")
    ap.add_argument("--json", type=Path, help="write the verdict as a JSON object")
    args = ap.parse_args(argv)
    if not (args.dt > 0.0 and math.isfinite(args.dt)):
        ap.error(f"--dt must be a positive number of seconds, got {args.dt}")
    if not (args.time_limit > 0.0 and math.isfinite(args.time_limit)):
        ap.error(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    try:
        mission = load_mission(resolve_mission(args.mission))
    except (MissionError, OSError) as err:
        print(f"stl-certify: {err}", file=sys.stderr)
        return EXIT_USAGE
    # HiGHS does not return to Python until it ends, so it runs in a thread and Ctrl-C is taken
    # here, between two waits (the solver releases the GIL while it works).
    outcome = []

    def solve():
        try:
            outcome.append(certify(mission, args.dt, args.time_limit))
        except BaseException as err:      # handed to the main thread, which raises it
            outcome.append(err)
    worker = threading.Thread(target=solve, daemon=True)
    worker.start()
    try:
        print(f"stl-certify: solving the relaxation of {mission.name} on samples every {args.dt:g} s "
              f"(HiGHS, at most {args.time_limit:g} s)", file=sys.stderr, flush=True)
        while worker.is_alive():
            worker.join(0.2)
    except KeyboardInterrupt:
        interrupted("stl-certify")
        sys.stdout.flush()
        os._exit(EXIT_INTERRUPTED)     # the solver's thread cannot be stopped; the process can
    verdict = outcome[0]
    if isinstance(verdict, BaseException):
        raise verdict
    print(verdict.reason(mission))
    if args.json:
        record = {"mission": mission.name, "infeasible": verdict.infeasible, "status": verdict.status,
                  "dt": verdict.dt, "samples": verdict.samples, "binaries": verdict.binaries,
                  "rows": verdict.rows, "solve_time_s": round(verdict.solve_time_s, 3),
                  "reason": verdict.reason(mission)}
        args.json.write_text(json.dumps(record, indent=2) + "\n")
    return EXIT_PROVED if verdict.infeasible else EXIT_NOT_PROVED


if __name__ == "__main__":
    raise SystemExit(main())
