"""Peer planners run on our missions, for side-by-side benchmarks (issue 9).

The one peer so far is stlpy's smooth solver (Kurtz & Lin, `vincekurtz/stlpy`;
`DrakeSmoothSolver`, Gilpin et al.'s smooth robustness solved by SNOPT through Drake) on the
discrete double integrator with 1 s steps, as stlpy's examples use it. A mission maps onto it
directly: each region atom becomes the conjunction of a box's four half-planes (a negated atom
their opposite disjunction), windows in seconds become windows in steps, the start is the
initial position at rest, and the mission's limits become stlpy's control bounds |u| <= a_max
and state bounds |v| <= v_max, with the position bounded to the workspace as stlpy's examples
bound it to theirs. `&` and `|` are joined pairwise with stlpy's own operators,
so a mission written in the order of an stlpy benchmark becomes exactly the tree that benchmark
builds (the smooth solver's answer depends on the tree's shape, not only on its meaning), and
each stlpy_* mission gets its example script's cost weights and simplify() (STLPY_EXAMPLES).
A mission whose time bounds are not all whole seconds (the random families' deadlines, such as
7.5 s) gets the longest step below 1 s that divides every bound and the horizon (`peer_step`;
0.5 s for 7.5 s), on the same double integrator with that step (p += dt v, v += dt u; stlpy's
DoubleIntegrator is the case dt = 1) and the running cost weighted by dt; so the peer solves
the mission's own formula, never a rounded one. A mission needing steps under MIN_STEP is
refused with its reason.
The peer's trajectory is then judged twice: by stlpy's own discrete-time monitor at its samples,
and by our exact monitor on the samples joined linearly (what a vehicle flying straight between
them would do).

Optional dependency: `pip install '.[peers]'` (stlpy, drake); pure Python, no rclpy.

stlpy 0.3.0 predates the current Drake layout: it imports `pydrake.solvers.all` and
`pydrake.solvers.branch_and_bound`, which are now `pydrake.solvers` itself. Before importing
stlpy we register those two legacy names as aliases of `pydrake.solvers` when they are missing
(nothing else changes), and we silence the notice stlpy prints when Gurobi is absent.
"""
from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.util
import io
import math
import operator
import sys
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from . import spec as stl
from .robustness import SampledTrajectory, robustness

INSTALL_HINT = "pip install '.[peers]'"


@dataclass(frozen=True)
class ExampleSettings:
    """What one of stlpy's example scripts does besides the scenario: the running cost
    Q = q diag(0, 0, 1, 1) (velocities only), R = r I, and whether it calls spec.simplify()
    (which flattens nested and/or; the same semantics, but a different smooth robustness)."""
    q: float = 0.1
    r: float = 0.1
    simplify: bool = False


# vincekurtz/stlpy examples/*.py, by the name of our mission of the same scenario
STLPY_EXAMPLES = {
    "stlpy_reach_avoid": ExampleSettings(0.1, 0.1, False),        # examples/reach_avoid.py
    "stlpy_either_or": ExampleSettings(0.1, 1.0, True),           # examples/either_or.py
    "stlpy_either_or_25": ExampleSettings(0.1, 1.0, True),
    "stlpy_narrow_passage": ExampleSettings(0.1, 0.1, True),      # examples/narrow_passage.py
    "stlpy_door_puzzle": ExampleSettings(0.001, 0.001, True),     # examples/door_puzzle.py
    "stlpy_door_puzzle_30": ExampleSettings(0.001, 0.001, True),
    "stlpy_random_multitarget": ExampleSettings(0.001, 0.001, False),   # examples/multitarget.py
    "stlpy_stepping_stones": ExampleSettings(0.1, 0.1, True),     # examples/stepping_stones.py
}
DEFAULT_SETTINGS = ExampleSettings()
SMOOTH_K = 2.0          # examples/reach_avoid.py: DrakeSmoothSolver(..., k=2.0)
DT = 1.0                # s: stlpy's examples' time step, the longest we use
MIN_STEP = 0.1          # s: a finer step makes the peer's problem too large to be a fair run


@dataclass
class PeerResult:
    peer: str                       # "stlpy"
    status: str                     # "ok" (the peer found a solution) or its failure text
    solve_time_s: float             # wall time of the solve only
    robustness_own: float           # the peer's own (discrete-time) robustness, nan if none
    robustness_ours: float          # our exact monitor on the peer's samples joined linearly
    positions: np.ndarray | None    # (T+1, 2)
    times: np.ndarray | None        # (T+1,)


# --------------------------------------------------------------------------- import

_LEGACY_DRAKE_MODULES = ("pydrake.solvers.all", "pydrake.solvers.branch_and_bound")


@functools.lru_cache(maxsize=None)
def _stlpy_formulas():
    """stlpy's formula classes (stlpy.STL needs only numpy and treelib, not drake)."""
    return importlib.import_module("stlpy.STL")


@functools.lru_cache(maxsize=None)
def _stlpy_solver():
    """stlpy's DoubleIntegrator and DrakeSmoothSolver, with the legacy Drake names in place."""
    solvers = importlib.import_module("pydrake.solvers")
    for name in _LEGACY_DRAKE_MODULES:
        if name not in sys.modules and importlib.util.find_spec(name) is None:
            sys.modules[name] = solvers
    with contextlib.redirect_stdout(io.StringIO()):   # its "gurobipy import failed" notice
        systems = importlib.import_module("stlpy.systems")
        smooth = importlib.import_module("stlpy.solvers.drake.drake_smooth")
    return systems.DoubleIntegrator, smooth.DrakeSmoothSolver


def peer_available(name: str = "stlpy") -> str | None:
    """None if the peer can be used here, else the reason it cannot."""
    if name != "stlpy":
        return f"unknown peer {name!r} (known: stlpy)"
    for module, package in (("stlpy", "stlpy"), ("pydrake", "drake")):
        if importlib.util.find_spec(module) is None:
            return f"{package} is not installed: {INSTALL_HINT}"
    try:
        _stlpy_solver()
    except Exception as err:   # an incompatible version: report it rather than fail
        return f"stlpy cannot be imported ({type(err).__name__}: {err})"
    return None


# --------------------------------------------------------------------------- conversion

class _StlpyFormulas(stl.Semantics):
    """Our syntax tree as stlpy formulas over DoubleIntegrator(d)'s output y = (p, v, u)."""

    def __init__(self, regions: dict, signal_dim: int, step: float = DT):
        self.predicate = _stlpy_formulas().LinearPredicate
        self.regions = regions
        self.signal_dim = signal_dim
        self.step = step

    def half_plane(self, axis: int, sign: float, offset: float):
        """sign * p[axis] >= offset, as stlpy's a'y - b >= 0."""
        a = np.zeros((1, self.signal_dim))
        a[0, axis] = sign
        return self.predicate(a, offset)

    @staticmethod
    def combine(kids: list, kind: str):
        """kids joined by stlpy's own '&' / '|': left-nested pairs, exactly the trees stlpy's
        benchmarks build with `a & b & c` (its smooth solver's result depends on the shape)."""
        return functools.reduce(operator.and_ if kind == "and" else operator.or_, kids)

    def atom(self, atom: stl.Atom):
        box = self.regions[atom.region]
        if atom.negated:   # outside: beyond at least one face
            sides = [self.half_plane(j, s, b) for j in range(box.dim)
                     for s, b in ((1.0, box.hi[j]), (-1.0, -box.lo[j]))]
            return self.combine(sides, "or")
        sides = [self.half_plane(j, s, b) for j in range(box.dim)
                 for s, b in ((1.0, box.lo[j]), (-1.0, -box.hi[j]))]
        return self.combine(sides, "and")

    def conjunction(self, values: list):
        return self.combine(values, "and")

    def disjunction(self, values: list):
        return self.combine(values, "or")

    def eventually(self, a, b, value):
        return value.eventually(_steps(a, self.step), _steps(b, self.step))

    def always(self, a, b, value):
        return value.always(_steps(a, self.step), _steps(b, self.step))

    def until(self, a, b, left, right):
        # stlpy's until: some step t' in [t+a, t+b] with `right` at t' and `left` at every step
        # t+a .. t'-1 (the textbook definition asks `left` on all of [t, t'])
        return left.until(right, _steps(a, self.step), _steps(b, self.step))


class _TimeBounds(stl.Semantics):
    """Every interval bound of a formula, as a set of seconds."""

    def atom(self, atom):
        return set()

    def conjunction(self, values):
        return set().union(*values)

    disjunction = conjunction

    def eventually(self, a, b, value):
        return value | {a, b}

    always = eventually

    def until(self, a, b, left, right):
        return left | right | {a, b}


def _steps(seconds: float, step: float = DT, what: str = "the time bound") -> int:
    steps = seconds / step
    if abs(steps - round(steps)) > 1e-9:
        raise ValueError(f"stlpy works in {step:g} s steps here: {what} {seconds:g} s is not a "
                         "whole number of steps")
    return int(round(steps))


def peer_step(mission) -> float:
    """The longest step <= DT that divides the horizon and every time bound of the formula
    (DT itself for stlpy's own scenarios). ValueError if it would be under MIN_STEP."""
    bounds = {mission.horizon} | mission.formula.evaluate(_TimeBounds())
    common = Fraction(0)
    for seconds in bounds:
        exact = Fraction(seconds).limit_denominator(1000)
        if abs(float(exact) - seconds) > 1e-9:
            raise ValueError(f"{mission.source}: the time bound {seconds:g} s is no multiple of a "
                             f"step of {MIN_STEP:g} s or more, which stlpy's discrete time needs")
        common = Fraction(math.gcd(common.numerator * exact.denominator, exact.numerator * common.denominator),
                          common.denominator * exact.denominator)
    if common == 0:
        return DT
    step = common / math.ceil(common / Fraction(DT))   # the largest divisor of `common` <= DT
    if step < Fraction(MIN_STEP).limit_denominator(1000):
        raise ValueError(f"{mission.source}: stlpy would need steps of {float(step):g} s (every time "
                         f"bound a whole number of them); under {MIN_STEP:g} s it is not run")
    return float(step)


def to_stlpy(mission, step: float = DT):
    """The mission's formula as an stlpy formula over the double integrator's output (p, v, u),
    its windows in steps of `step` seconds."""
    if mission.dim != 2:
        raise ValueError(f"{mission.source}: stlpy's benchmarks are planar; this mission has "
                         f"{mission.dim} dimensions")
    return mission.formula.evaluate(_StlpyFormulas(mission.regions, 3 * mission.dim, step))


def _horizon_steps(mission, step: float = DT) -> int:
    steps = _steps(mission.horizon, step, f"the horizon of {mission.source}")
    if steps < 1:
        raise ValueError(f"{mission.source}: the horizon {mission.horizon:g} s is shorter than one "
                         f"{step:g} s step")
    return steps


def _double_integrator(d: int, step: float):
    """stlpy's DoubleIntegrator(d) with a step of `step` seconds: p += step v, v += step u,
    output (p, v, u). At step 1 it is DoubleIntegrator(d) itself."""
    double_integrator, _ = _stlpy_solver()
    if step == 1.0:
        return double_integrator(d)
    linear_system = importlib.import_module("stlpy.systems").LinearSystem
    eye, zero = np.eye(d), np.zeros((d, d))
    a = np.block([[eye, step * eye], [zero, eye]])
    b = np.block([[zero], [step * eye]])
    c = np.block([[eye, zero], [zero, eye], [zero, zero]])
    dd = np.block([[zero], [zero], [eye]])
    return linear_system(a, b, c, dd)


# --------------------------------------------------------------------------- solve

class _SolverWithOptions:
    """Stands in for the Drake solver inside stlpy's Solve(): adds our solver options to its
    call and keeps the MathematicalProgramResult, which stlpy's Solve() drops."""

    def __init__(self, solver, options):
        self._solver = solver
        self._options = options
        self.result = None

    def Solve(self, prog, initial_guess=None):
        self.result = self._solver.Solve(prog, initial_guess, self._options)
        return self.result

    def __getattr__(self, name):
        return getattr(self._solver, name)


def _failure_text(solver: _SolverWithOptions) -> str:
    res = solver.result
    if res is None:
        return "failed (no solver result)"
    text = f"{res.get_solver_id().name()} failed: {res.get_solution_result().name}"
    info = getattr(res.get_solver_details(), "info", None)
    if info is not None:   # SNOPT's exit code
        text += f" (info {info})"
    return text


def solve_with_stlpy(mission, time_limit_s: float | None = None, *,
                     settings: ExampleSettings | None = None, k: float = SMOOTH_K) -> PeerResult:
    """Solve a planar mission with stlpy's DrakeSmoothSolver the way stlpy's examples do.

    settings: the running cost and simplify() of the matching stlpy example (STLPY_EXAMPLES, by
    mission name) unless given; DEFAULT_SETTINGS for other missions. time_limit_s: Drake's
    SNOPT (7.4) has no time limit, so a solve runs to its end and one that took longer is
    reported as a failure (its trajectory is still returned); IPOPT, which stlpy falls back to
    without SNOPT, gets it as max_wall_time. Raises ValueError for a
    mission stlpy cannot express (not planar, time bounds needing steps under MIN_STEP),
    RuntimeError if stlpy or drake is missing (see peer_available).
    """
    reason = peer_available("stlpy")
    if reason is not None:
        raise RuntimeError(reason)
    step = peer_step(mission)
    steps = _horizon_steps(mission, step)
    spec = to_stlpy(mission, step)
    if settings is None:
        settings = STLPY_EXAMPLES.get(mission.name, DEFAULT_SETTINGS)
    if settings.simplify and hasattr(spec, "simplify"):   # a bare predicate has nothing to flatten
        spec.simplify()
    _, smooth_solver = _stlpy_solver()
    d = mission.dim
    system = _double_integrator(d, step)
    x0 = np.concatenate([mission.start, np.zeros(d)])
    v_max, a_max = mission.limits.velocity, mission.limits.acceleration
    # stlpy builds Drake symbolic expressions with numpy; numpy 2 then checks the floating-point
    # flags after each object-array loop and warns "invalid value" for nothing
    with contextlib.redirect_stdout(io.StringIO()), np.errstate(invalid="ignore"):
        solver = smooth_solver(spec, system, x0, steps, k=k, verbose=False)
        solver.AddControlBounds(-a_max * np.ones(d), a_max * np.ones(d))
        solver.AddStateBounds(np.concatenate([mission.workspace.lo, -v_max * np.ones(d)]),
                              np.concatenate([mission.workspace.hi, v_max * np.ones(d)]))
        # weighted by the step: the same running cost per second as at stlpy's 1 s steps
        solver.AddQuadraticCost(step * settings.q * np.diag([0.0] * d + [1.0] * d),
                                step * settings.r * np.eye(d))

    drake_solvers = importlib.import_module("pydrake.solvers")
    options = drake_solvers.SolverOptions()
    if time_limit_s is not None and solver.solver.solver_id() == drake_solvers.IpoptSolver.id():
        options.SetOption(drake_solvers.IpoptSolver.id(), "max_wall_time", float(time_limit_s))
    wrapped = _SolverWithOptions(solver.solver, options)
    solver.solver = wrapped

    rng_state = np.random.get_state()   # stlpy's Solve() reseeds numpy's global generator
    try:
        x, _u, rho, solve_time = solver.Solve()
    finally:
        np.random.set_state(rng_state)

    status = "ok" if x is not None else _failure_text(wrapped)
    if time_limit_s is not None and solve_time > time_limit_s:
        over = f"over the time limit ({solve_time:.3g} s > {time_limit_s:g} s)"
        status = over if x is not None else f"{over}; {status}"
    if x is None:
        return PeerResult("stlpy", status, float(solve_time), math.nan, math.nan, None, None)
    times = step * np.arange(x.shape[1], dtype=float)
    positions = np.asarray(x[:d].T, dtype=float)
    ours = robustness(mission.formula, SampledTrajectory(times, positions), mission.regions)
    return PeerResult("stlpy", status, float(solve_time), float(np.ravel(rho)[0]), float(ours),
                      positions, times)
