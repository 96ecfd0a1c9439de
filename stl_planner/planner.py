"""STL planning on spline control points with CasADi + IPOPT: problems (3.30) and (4.17).

`SplinePlanner(mission, options)` builds the NLP once per mission structure (formula, regions,
N, spline, mode); the start position, the current mission time and the warm start are
parameters, so every `solve()` after the first costs only IPOPT's iterations.

Decision variables: the free control points q_1..q_{N-1} (q_0 is the start, a parameter), one
auxiliary start time t' per F G task (4.17c), and for rest-to-rest the segment durations T_i
(3.30d); G F tasks need no shift variable (4.17d) with our relaxation (encoding.py).
Catmull-Rom time stamps follow (4.2).

Modes (thesis sections 3.2.3 / 4.2.3):
* robust: maximise the smooth robustness of the formula without its always-avoid conjuncts;
  those stay hard constraints, one per segment hull (the thesis keeps always-safe out of the
  maximisation too). No rho >= eps constraint: it would only turn a best-effort plan into an
  "infeasible" status; whether a plan satisfies the formula is decided by its exact robustness.
* boolean: find any plan with smooth robustness >= epsilon + margin, epsilon being the formula's
  error bound, with the same safety constraints (objective 0).

Every plan is checked afterwards by the exact robustness of the dense spline (robustness.py);
one whose exact robustness is <= 0 is reported as not satisfying, whatever IPOPT said.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from . import spec as stl
from .certificate import certify
from .encoding import Encoder, Smooth, always_eventually_windows, logsumexp
from .feasibility import refusal
from .initial_guess import GuessBuilder
from .mission import Mission
from .robustness import DEFAULT_DT, robustness, robustness_ceiling
from .separation import (DEFAULT_SEPARATION_M, SAMPLE_FRACTIONS, SEPARATION_TOLERANCE_M, linearised_peers,
                         peer_columns, spline_distance)
from .splines import DEFAULT_DELTA, make_spline
from .timing import (MIN_DURATION_S, TIMINGS, CentripetalTiming, FreeTiming, HermiteTiming,
                     RestToRestTiming, Timing)

SPLINE_KINDS = ("catmull_rom", "rest_to_rest")
N_MIN_USER, N_MIN, N_MAX = 2, 4, 40   # control points: any N the user sets, automatic N's range
AUTO_N_SPARE = 2
# An iterate that IPOPT left outside the limits by at most this factor (e.g. at its iteration cap)
# is slowed down uniformly until it is within them, then judged like any other (_stretched)
LIMIT_REPAIR_MAX = 1.05
N_GROWTH = 3    # a cold solve whose automatic N fails every candidate retries with this many more
DONE_VALUE = 10.0   # metres: a switched-off conjunct's robustness (far above any depth)
FEASIBILITY_TOL = 1e-6    # summed constraint violation below which an iterate counts as feasible
# IPOPT statuses: any return with a feasible iterate is judged by the exact monitor (so
# Maximum_Iterations_Exceeded or Maximum_WallTime_Exceeded can still give an ok plan, reported
# with its status), except an interrupted solve (Ctrl-C), whose iterate is never used
INTERRUPTED = ("User_Requested_Stop",)
NOT_SATISFYING = "not_satisfying"   # a verified plan's status: feasible, exact robustness <= 0
FIRST_STAGE = "first_stage"   # the solver_status of a plan that is its first stage's start, unpolished
SAFETY_PENALTY = 1000.0  # objective cost per metre of elastic safety slack (planner._build)
# Cold solves try IPOPT's barrier-parameter oracles in turn, each with an iteration cap, until
# a plan is ok: the default "quality-function" keeps the thesis missions' robustness but runs
# into the 300-iteration limit on stlpy's either-or; "probing" (Mehrotra's affine step) solves
# those in 3x fewer iterations but ends lower on many_target_50 (0.264 instead of 0.299).
# The cap: 40 dropped stl-bench's centripetal two_target_25 to 0.149 and free-timing persistent
# surveillance to 0.237 (from 0.230 and 0.300 at 60).
COLD_ORACLES = (("quality-function", 60), ("probing", 300))
# From this N on, probing goes first. The random sequenced missions' slow end was the first
# oracle's 60 capped iterations at N = 12-18 (2-3.5 ms each) before probing solved the same
# start: probing first took `stl-bench --random 400 --seed 2 --family sequenced` from p95 319
# to 266 ms, mean robustness 0.3500 -> 0.3506. No thesis or stlpy mission and no mission of the
# other random families (600 at seed 3) has an N this large (README, "Barrier oracles in turn").
PROBING_FIRST_FROM_N = 12
# a guess within the limits that misses the formula by taking too long: its durations times
# these, in turn, down to SQUEEZE_FLOOR of the time left (SplinePlanner._squeezed)
GUESS_SQUEEZES = (0.9, 0.8, 0.7, 0.6)
SQUEEZE_FLOOR = 0.9
# one that no squeeze makes meet it starts squeezed all the same if that brings its smooth
# robustness within SQUEEZE_NEAR of the formula and SQUEEZE_GAIN above the unsqueezed guess's
SQUEEZE_NEAR = 0.1
SQUEEZE_GAIN = 1.0
# a satisfying free-timing plan below this share of the formula's ceiling (robustness_ceiling)
# is refined with free tangents too (SplinePlanner._refined)
REFINE_BELOW = 0.95
# the refinement of a first-stage start that satisfies the formula but breaks the limits is the
# plan at once if it keeps at least this share of the start's robustness; a weaker one is kept
# aside while the next start is tried (SplinePlanner._polish)
KEPT_OF_BROKEN_START = 0.25
# a plan whose spline leaves the workspace by more than this is solved again, contained in it:
# half mpc_node's default reference_margin_m (0.5 m, beyond which it refuses a reference); the
# MPC's state bounds keep the vehicle itself in the workspace. At 0.01 m the contained replans of
# a 3-vehicle many_target_2d fleet, whose starts are spread to the arena's edges, settled its
# tours at 35-47 s instead of 23-31 s
WORKSPACE_TOLERANCE_M = 0.25
WORKSPACE_CHECK_DT_S = 0.05
PEER_RELINEARISATIONS = 3     # outer steps re-linearising the peers about the plan (_run)
MODES = ("robust", "boolean")


def tightened_deadline(a: float, b: float, margin: float) -> float:
    """Window [a, b] planned `margin` seconds early, never losing more than half of it."""
    return b - min(margin, 0.5 * (b - a))

# Empirical constants of centripetal Catmull-Rom with gamma = 1 (90th percentile over random
# 8-point polygons with 0.2-1.2 m segments and turns up to 90 deg): peak per-axis speed 1.25 m/s,
# peak per-axis acceleration 3.6 m/s^2; speed scales with 1/gamma, acceleration with 1/gamma^2 (4.3).
_CR_SPEED_AT_GAMMA_1 = 1.25
_CR_ACCEL_AT_GAMMA_1 = 3.6


def default_gamma(limits) -> float:
    """The time scale of (4.2), chosen before solving (the thesis sets it heuristically)."""
    return round(max(_CR_SPEED_AT_GAMMA_1 / limits.velocity,
                     math.sqrt(_CR_ACCEL_AT_GAMMA_1 / limits.acceleration)), 2)


@dataclass(frozen=True)
class PlannerOptions:
    spline: str = "catmull_rom"
    # Catmull-Rom time stamps: "free" (durations are variables, limits are constraints) or the
    # thesis's "centripetal" (4.2) with a fixed gamma; rest-to-rest durations are always free
    timing: str = "free"
    mode: str = "robust"
    N: int | None = None       # control points; None: automatic_N() from the formula
    k: float = 50.0            # log-sum-exp sharpness (thesis: 50)
    M: float = 10.0            # weight of temporal predicates (section 3.2.2)
    gamma: float | None = None  # Catmull-Rom time scale (4.2); None: default_gamma(limits)
    delta: float = DEFAULT_DELTA
    safety_margin: float = 0.0  # extra metres of clearance demanded from always-avoid hulls
    boolean_margin: float = 0.01
    max_iter: int = 300
    max_wall_time_s: float | None = None   # IPOPT's max_wall_time (online: the replan deadline)
    # the first stage (initial_guess.GuessBuilder.tours): candidate tours, the partial tours
    # its search may extend (a count, not seconds: the same mission gives the same plan), and
    # how many candidates a cold solve may polish with the NLP before its fallbacks (4:
    # sequenced:3082055100 failed from the first three at N and at N + 3, every fallback too,
    # and is solved from the fourth at N + 3)
    first_stage_candidates: int = 4
    first_stage_budget: int = 2000
    first_stage_polish: int = 4
    tol: float = 1e-6
    warm_mu_init: float = 1e-4
    robustness_dt: float = DEFAULT_DT
    gf_divisions: int = 4      # G F relaxation: windows 1 - 1/D of tau wide (encoding.py)
    ipopt: dict = field(default_factory=dict)   # extra IPOPT options, e.g. {"mu_strategy": ...}
    # Plan to meet every 'eventually' deadline this many seconds early (at most half its window):
    # a flown trajectory lags its plan, and with temporal predicates weighted by M a plan that
    # maximises spatial robustness otherwise arrives with only rho/M seconds to spare.
    deadline_margin_s: float = 0.0
    # fleets (separation.py): keep separation_m from each of up to max_peers other vehicles'
    # plans at the same moment (0: no peers, nothing built)
    max_peers: int = 0
    separation_m: float = DEFAULT_SEPARATION_M
    # a verified cold solve with free timing refines its plan with free tangents (_refined)
    refine: bool = True
    # a verified cold solve from rest at t = 0 that fails every candidate and fallback asks
    # stl-certify's relaxation (samples every certify_dt_s, at most certify_nodes branch-and-
    # bound nodes: a count, so the same mission gets the same verdict; certify_time_limit_s is
    # only a backstop) whether the mission has any solution, and says "infeasible" if not
    certify_failures: bool = True
    certify_dt_s: float = 0.5
    certify_nodes: int = 1000
    certify_time_limit_s: float = 10.0
    # every segment's Bezier polygon held in the workspace (constraint rows), so that the spline,
    # not only its control points, stays inside: the twin that a plan which left it is solved
    # again with (SplinePlanner._kept_inside); off by default (README, "The spline stays near the
    # workspace": in every NLP the rows cost 45 % more solve time)
    contained: bool = False

    def __post_init__(self):
        if self.spline not in SPLINE_KINDS:
            raise ValueError(f"spline must be one of {SPLINE_KINDS}, got {self.spline!r}")
        if self.timing not in TIMINGS:
            raise ValueError(f"timing must be one of {TIMINGS}, got {self.timing!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.N is not None and not N_MIN_USER <= int(self.N) <= N_MAX:
            raise ValueError(f"N must be in [{N_MIN_USER}, {N_MAX}], got {self.N}")
        if self.k < 1 or self.M <= 0:
            raise ValueError("need k >= 1 and M > 0")
        if self.max_peers < 0 or not self.separation_m > 0:
            raise ValueError("need max_peers >= 0 and separation_m > 0")
        if not (self.certify_dt_s > 0 and self.certify_nodes >= 1 and self.certify_time_limit_s > 0):
            raise ValueError("need certify_dt_s > 0, certify_nodes >= 1 and certify_time_limit_s > 0")


@dataclass
class Plan:
    spline: str
    control_points: np.ndarray   # (N, d)
    times: np.ndarray            # (N,) mission time of each control point
    smooth_robustness: float
    robustness: float            # exact, of the dense spline, full formula from times[0]
    relaxed_robustness: float | None   # exact, without the always-avoid conjuncts (rho*)
    status: str                  # "ok", "not_satisfying", "infeasible: why", or the solver's reason
    solver_status: str
    iterations: int
    solve_time: float            # seconds of wall time in IPOPT (incl. function evaluations)
    epsilon: float               # error bound of the smooth robustness (Definition 2.1.6)
    gamma: float | None
    k: float
    aux: np.ndarray = field(default_factory=lambda: np.zeros(0))
    guess_time: float = 0.0
    warm_started: bool = False
    timing: str = "centripetal"
    start_velocity: np.ndarray | None = None   # free timing: the spline's first tangent
    end_velocity: np.ndarray | None = None     # free timing: zero (at rest at the last point)
    tangents: np.ndarray | None = None         # hermite timing: the velocity at every control point
    peer_distance: float = math.inf            # smallest distance to the peers' plans (fleets)
    repaired: bool = False       # IPOPT's iterate was just outside the limits, slowed down into them
    refined: bool = False        # a free-timing plan re-solved with free tangents (hermite timing)
    _warm: dict | None = field(default=None, repr=False)

    @property
    def satisfied(self) -> bool:
        return self.robustness > 0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def make_spline(self):
        return make_spline(self.spline, self.control_points, self.times, **self.boundary)

    @property
    def boundary(self) -> dict:
        """What the spline needs besides points and times (end velocities, or tangents)."""
        return spline_arguments(self.start_velocity, self.end_velocity, self.tangents)

    def to_dict(self) -> dict:
        return {"spline": self.spline, "control_points": self.control_points.tolist(),
                "times": self.times.tolist(), "smooth_robustness": self.smooth_robustness,
                "robustness": self.robustness, "relaxed_robustness": self.relaxed_robustness,
                "status": self.status, "solver_status": self.solver_status,
                "iterations": self.iterations, "solve_time_s": self.solve_time,
                "epsilon": self.epsilon, "gamma": self.gamma, "k": self.k, "timing": self.timing,
                **({} if self.tangents is None else {"tangents": self.tangents.tolist()})}


def spline_arguments(start_velocity, end_velocity, tangents) -> dict:
    """make_spline's keyword arguments besides points and times: a Hermite spline's tangents, or
    a Catmull-Rom spline's end velocities."""
    if tangents is not None:
        return {"tangents": tangents}
    return {"start_velocity": start_velocity, "end_velocity": end_velocity}


class SplinePlanner:
    def __init__(self, mission: Mission, options: PlannerOptions = PlannerOptions(), fall_back: bool = True):
        """fall_back: a verified cold solve that fails tries `_fallback_options`, and one that
        succeeds may be refined (`_refined`); False for those fallback planners themselves."""
        t_build = time.perf_counter()
        self.mission, self.opt, self.fall_back = mission, options, fall_back
        self.d = mission.dim
        self.timing = make_timing(mission, options)
        self.gamma = getattr(self.timing, "gamma", None)
        self.rest, self.avoid = stl.split_avoidance(mission.fragment)
        if self.rest is None:       # nothing but safety: then safety is what we maximise
            self.rest, self.avoid = mission.fragment, []
        self.tasks = list(dict.fromkeys(stl.fragment_tasks(mission.fragment)))
        self.rest_formula = self.rest.to_formula()
        obstacles = [mission.regions[a.region] for t in self.avoid for a in stl.atoms(t.state)]
        clearance = 0.25 + options.safety_margin   # detour corners this far out
        self.guess = GuessBuilder(mission, self.rest, self.tasks, obstacles, options.spline,
                                  self.gamma or default_gamma(mission.limits), options.delta, clearance,
                                  free_timing=self.timing.has_duration_variables and options.spline == "catmull_rom")
        self.N = int(options.N) if options.N else self.automatic_N()
        self.ceiling = robustness_ceiling(mission.formula, mission.regions, mission.workspace)
        self._fallbacks: dict = {}     # name -> the planners of _fallback_options, built on demand
        # a caller's request to end a cold solve between its NLP solves, with the best plan so
        # far (online: a held Ctrl-C; a verified first plan can take seconds of solves)
        self.should_stop = lambda: False
        self._peers: tuple = ()                       # the other vehicles' plans (solve(peers=))
        self._build()
        self.build_time = time.perf_counter() - t_build

    def automatic_N(self) -> int:
        """N from the formula and the geometry: the points the first stage's best tours need
        (every visit, detour corner, dwell and revisit), plus spare points that can split a
        segment whose hull reaches into an obstacle, within [N_MIN, N_MAX]."""
        start = self.mission.start
        needed = 0
        for order in self.guess.tours(start, 0.0, count=self.opt.first_stage_candidates,
                                      budget=self.opt.first_stage_budget):
            needed = max(needed, self.guess.needed_points(start, 0.0, N_MAX, order))
        return int(np.clip(needed + AUTO_N_SPARE, N_MIN, N_MAX))

    # ------------------------------------------------------------------ problem construction
    def _build(self):
        N, d, opt, m = self.N, self.d, self.opt, self.mission
        timing = self.timing
        enc = Encoder(m.regions, opt.k, opt.M)
        q0, t0, v0 = ca.SX.sym("q0", d), ca.SX.sym("t0"), ca.SX.sym("v0", d)
        Q = ca.SX.sym("Q", d, N - 1)
        q = [q0] + [Q[:, i] for i in range(N - 1)]
        start_tasks = [t for t in self.tasks if t.has_start_variable]
        A = ca.SX.sym("aux", len(start_tasks))
        aux_of = {task: A[i] for i, task in enumerate(start_tasks)}
        lengths = [ca.sqrt(ca.sumsqr(q[i + 1] - q[i]) + opt.delta ** 2) for i in range(N - 1)]
        lbg, ubg, g = [], [], []
        # fix_first = 1: the first duration is first_dt (centripetal timing online, timing.py)
        first_dt, fix_first = ca.SX.sym("first_dt"), ca.SX.sym("fix_first")
        Tdur = ca.SX.sym("T", N - 1 if timing.has_duration_variables else 0)
        T_ref = ca.SX.sym("T_ref", Tdur.numel())     # the durations' pull (FreeTiming)
        durations = timing.durations(q, lengths, Tdur, first_dt, fix_first)
        tangents = timing.tangent_variables(d, N - 2)     # (hermite timing only)
        self._n_M = tangents.numel()
        for row in timing.limit_constraints(q, durations, v0):
            g.append(row.expr)
            lbg += [row.lower] * row.expr.numel()
            ubg += [row.upper] * row.expr.numel()
        t = [t0]
        for dur in durations:
            t.append(t[-1] + dur)
        hulls = timing.hulls(q, t, durations, lengths, v0)
        self._contained_rows = (len(lbg), 0)     # (where the workspace rows start, how many)
        if opt.contained and timing.tight_hulls:
            # the inner points of every segment's Bezier polygon (which contains the segment) in
            # the workspace; not the first segment's first one: it follows the start velocity
            for i, hull in enumerate(hulls):
                for point in hull.points[2 if i == 0 else 1:-1]:
                    g.append(point)
                    lbg += list(m.workspace.lo)
                    ubg += list(m.workspace.hi)
            self._contained_rows = (self._contained_rows[0], len(lbg) - self._contained_rows[0])

        tasks = _TaskEncoding(enc, q, t, hulls, aux_of, opt, m.horizon / (N - 1))

        # Top-level conjuncts can be switched off at run time (satisfied by the flown trajectory,
        # or past hope) without rebuilding: a parameter replaces their robustness by the constant
        # DONE_VALUE, which the smooth min ignores, and the NLP keeps its structure and warm start.
        # (Adding a bonus instead is not enough: a settled deadline's M*(b - t_i) keeps falling.)
        self.conjuncts = list(self.rest.operands("&"))
        done = ca.SX.sym("done", len(self.conjuncts))
        parts = [c.encode(tasks) for c in self.conjuncts]
        parts = [Smooth((1 - done[i]) * part.expr + done[i] * DONE_VALUE, part.lo, part.hi)
                 for i, part in enumerate(parts)]
        # always-avoid conjuncts: one hard constraint per segment hull (and the final hover); with
        # tight hulls also in the objective, so that the plan maximises the whole formula's
        # robustness (a plan kept only >= 0 from an obstacle by its Bezier hull grazes it)
        # One elastic slack e >= 0 is shared by all of them (hull + e >= clearance, cost
        # SAFETY_PENALTY * e): a guess whose hulls touch an obstacle is then a feasible start, and
        # IPOPT no longer ends in a failed restoration ("Infeasible_Problem_Detected"); a plan
        # with e > 0 is reported as violating its hull clearance, never as ok.
        clearance_terms = []
        # (free timing only: the thesis's centripetal mode keeps hard constraints, which its
        # conservative L/4 hulls make easy to start inside, and with them its Table 5.2 figures)
        unsafe = ca.SX.sym("unsafe", 1 if self.avoid and timing.tight_hulls else 0)
        self._safety_rows = []
        for task in self.avoid:
            terms = enc.always_terms(task.state, task.a, task.b, q, t, hulls, every_segment=task.a <= 0.0)
            for term in terms:
                self._safety_rows.append(len(lbg))
                g.append(term.expr + (unsafe[0] if unsafe.numel() else 0))
                lbg.append(max(term.hi, 0.0) + opt.safety_margin)
                ubg.append(ca.inf)
            clearance_terms += terms
        crowd, sample_times, sample_spacings = self._build_separation(q, t, durations, v0, g, lbg,
                                                                      ubg)
        rho = enc.smin(parts + (clearance_terms if timing.tight_hulls else []))
        self.epsilon = max(abs(rho.lo), abs(rho.hi))
        if opt.mode == "boolean":
            # rho~ + s >= eps + margin, minimise the slack s >= 0: feasible from any guess (IPOPT
            # needs no restoration phase), and s = 0 is exactly "find rho~ >= eps" (4.5a)
            slack = ca.SX.sym("slack")
            g.append(rho.expr + slack)
            lbg.append(max(rho.hi, 0.0) + opt.boolean_margin)
            ubg.append(ca.inf)
            objective = slack + timing.regularization(Tdur, T_ref)
        else:
            slack = ca.SX.sym("slack", 0)
            objective = -rho.expr + timing.regularization(Tdur, T_ref)

        if unsafe.numel():
            objective = objective + SAFETY_PENALTY * unsafe[0]
        if crowd.numel():
            objective = objective + SAFETY_PENALTY * crowd[0]
        x = ca.vertcat(ca.vec(Q), A, Tdur, ca.vec(tangents), unsafe, crowd, slack)
        self._n_unsafe, self._n_crowd = unsafe.numel(), crowd.numel()
        p = ca.vertcat(q0, t0, done, first_dt, fix_first, v0, T_ref, self._peer_values)
        self._n_T = Tdur.numel()
        self.n_g = len(g)
        nlp = {"x": x, "p": p, "f": objective, "g": ca.vertcat(*g) if g else ca.SX(0, 1)}
        base = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": opt.max_iter, "ipopt.tol": opt.tol,
                **({"ipopt.max_wall_time": float(opt.max_wall_time_s)} if opt.max_wall_time_s else {}),
                "ipopt.hessian_approximation": "exact",
                # adaptive barrier updates: 2-3x fewer iterations on two_target than monotone
                "ipopt.mu_strategy": "adaptive"}
        user = {f"ipopt.{key}": val for key, val in opt.ipopt.items()}
        warm = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": opt.warm_mu_init,
                "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                "ipopt.warm_start_slack_bound_push": 1e-6}
        # warm solves: IPOPT's default barrier oracle; the first solver built, whose derivatives
        # every other one reuses (each would rebuild them; a quasi-Newton Hessian, opt.ipopt's
        # hessian_approximation, makes no nlp_hess_l)
        self._warm = ca.nlpsol("stl_warm", "ipopt", nlp, {**base, **warm, **user})
        shared = {option: self._warm.get_function(name) for option, name in
                  (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))
                  if self._warm.has_function(name)}
        # the other solvers are built on first use: a contained twin or the refiner mostly
        # solves warm only, and a planner online never needs both sets of cold solvers
        self._solver_parts = dict(nlp=nlp, base=base, shared=shared, warm=warm, user=user)
        self._solvers: dict = {}
        if self.fall_back:        # (its first plan is a cold solve: those solvers are built now)
            _ = self._colds, self._verified_colds
        self._lbg, self._ubg = np.array(lbg, float), np.array(ubg, float)
        self._rho = ca.Function("rho", [x, p], [rho.expr])
        self._g = ca.Function("g", [x, p], [nlp["g"]])
        self._times = ca.Function("times", [x, p], [ca.vertcat(*t)])
        # (the samples' times and spacings at a primal point: where _with_peers linearises)
        self._samples = (ca.Function("samples", [x, p],
                                     [ca.vertcat(*sample_times), ca.vertcat(*sample_spacings)])
                         if sample_times else None)
        # bounds: control points in the workspace, aux windows, durations
        ws = m.workspace
        lbx = [np.tile(ws.lo, N - 1)]
        ubx = [np.tile(ws.hi, N - 1)]
        self._aux_tasks = start_tasks
        for task in start_tasks:
            lbx.append([task.a])
            ubx.append([tightened_deadline(task.a, task.b, opt.deadline_margin_s)])
        if timing.has_duration_variables:
            lo, hi = timing.variable_bounds(N - 1, m.horizon)
            lbx.append(lo)
            ubx.append(hi)
        lbx.append(np.full(self._n_M, -m.limits.velocity))      # a tangent is a velocity
        ubx.append(np.full(self._n_M, m.limits.velocity))
        for _ in range(unsafe.numel() + crowd.numel()):
            lbx.append([0.0])
            ubx.append([ca.inf])
        if opt.mode == "boolean":
            lbx.append([0.0])
            ubx.append([ca.inf])
        self._lbx, self._ubx = np.concatenate(lbx), np.concatenate(ubx)
        # which NLP a plan's primal-dual solution belongs to: a fallback's or a refined plan
        # (another timing or N) cannot warm-start this one
        self._nlp_shape = (self.timing.name, self.N, self._lbx.size, self.n_g)

    def _lazy_solver(self, name: str, options: dict, base: dict | None = None):
        """The IPOPT solver `name` of this NLP, built on its first use: `options` over `base`
        (default: the NLP's base options), with the shared derivatives."""
        if name not in self._solvers:
            parts = self._solver_parts
            self._solvers[name] = ca.nlpsol(name, "ipopt", parts["nlp"], {
                **(parts["base"] if base is None else base), **parts["shared"], **options, **parts["user"]})
        return self._solvers[name]

    def _cold_solvers(self, prefix: str, base: dict | None = None) -> list:
        return [self._lazy_solver(f"{prefix}_{oracle.replace('-', '_')}", {
            "ipopt.mu_oracle": oracle, "ipopt.max_iter": min(cap, self.opt.max_iter)}, base)
            for oracle, cap in cold_oracles(self.N)]

    @property
    def _colds(self) -> list:
        """The cold solvers: the oracles of cold_oracles(N), tried in turn."""
        return self._cold_solvers("stl_cold")

    @property
    def _verified_colds(self) -> list:
        """The cold solvers of a verified solve (the first plan): no wall-time limit, as there
        is no other plan to fly (the door puzzle T=30's every candidate stopped at planner_node's
        0.1 s in real time, and the flight began from no plan at all: -4.07 flown)."""
        if not self.opt.max_wall_time_s:
            return self._colds
        base = self._solver_parts["base"]
        return self._cold_solvers("stl_verified", {key: val for key, val in base.items() if key != "ipopt.max_wall_time"})

    def _warm_probing(self):
        """The warm solver of a start that no IPOPT solve of this NLP ended at: the warm
        solver's options with IPOPT's probing barrier oracle instead of its default quality
        function. Two such starts: a first-stage start refined with free tangents (`_refined`),
        and a plan adopted by its contained twin (`_kept_inside`), its tangents pulled in, where
        the quality function is tried first and probing only if that is not ok (`_solve`). From
        them the quality function often wandered for a hundred iterations or more
        (stopover:3675965384's start: 197 iterations to 0.320, 13 with probing; stlpy_either_or_25
        64 -> 16; stlpy_narrow_passage 73 -> 11, whose refined plan then stays in the
        workspace) or to a plan that misses the formula (obstacle_field:2628596262's twin:
        -0.076, then a cold solve to a contained 0.016; probing 0.485 in 13). From a solved
        plan's multipliers the quality function did as well, and probing lowered reach-avoid's
        refined plan (0.322 -> 0.217): those keep `_warm`. A refinement that probing ends not ok
        is tried again with `_warm`."""
        return self._lazy_solver("stl_warm_probing", {**self._solver_parts["warm"], "ipopt.mu_oracle": "probing"})

    def _build_separation(self, q, t, durations, v0, g, lbg, ubg):
        """Fleets: at SAMPLE_FRACTIONS of every segment and over the final hover, the distance
        to each peer at the same moment, plus one shared elastic slack, must be at least
        sqrt(separation^2 + (w Delta/2)^2): two vehicles passing each other at relative speed w
        between samples Delta apart come closest between them, by sqrt(d^2 - (w Delta/2)^2) on
        straight lines. w is this vehicle's top speed (the limits; zero while it hovers at its
        last point) plus the peer's: the peak speed of its plan about the sample (a
        parameter). The peer's worst case instead, the limits' top speed, asked a vehicle
        hovering beside a peer at rest to keep 1.4-6 m away over the coarse samples of a long
        hover: the 3-vehicle fleet's plans stretched to 38-42 s to shorten it, where alone they
        end at 16 s. Where a peer is at a sample's time t is a parameter per sample, the
        peer's plan linearised about the time t^ the sample has in the solve's start:
        p + v (t - t^) (a lookup in the peer's plan inside the NLP made each IPOPT iteration 25x
        dearer). Returns the slack, the samples' times and their spacings (empty without
        peers); the exact check in _plan_from judges."""
        opt, d = self.opt, self.d
        self._separation_rows = []
        if not opt.max_peers:
            self._peer_values = ca.SX.sym("peers", 0)
            return ca.SX.sym("crowd", 0), [], []
        crowd = ca.SX.sym("crowd")
        fractions = SAMPLE_FRACTIONS
        top_speed = self.mission.limits.velocity * math.sqrt(d)    # (the limits are per axis)
        samples = [(when, where, durations[k // len(fractions)] / len(fractions), top_speed)
                   for k, (when, where) in enumerate(self.timing.positions(q, t, durations, v0, fractions))]
        H = self.mission.horizon
        hover = (H - t[-1]) / 4
        samples += [(t[-1] + s * (H - t[-1]), q[-1], hover, 0.0) for s in (0.0, 0.25, 0.5, 0.75, 1.0)]
        # per peer and sample: t^, position, velocity, peak speed
        columns = peer_columns(d)
        self._peer_values = ca.SX.sym("peers", opt.max_peers * len(samples) * columns)
        values = ca.reshape(self._peer_values, columns, opt.max_peers * len(samples))
        per_row = len(SAMPLE_FRACTIONS)
        for j in range(opt.max_peers):
            margins = []
            for k, (when, where, spacing, own_speed) in enumerate(samples):
                column = values[:, j * len(samples) + k]
                other = column[1:1 + d] + column[1 + d:1 + 2 * d] * (when - column[0])
                w = own_speed + column[1 + 2 * d]
                margins.append(ca.sqrt(ca.sumsqr(where - other) + 1e-6)
                               - ca.sqrt(opt.separation_m ** 2 + (w * spacing / 2) ** 2))
            # one row per segment (and one for the hover): the smooth min of its samples' margins,
            # which lies below their min (sound); 8x fewer rows made IPOPT's iterations 2x cheaper
            for first in range(0, len(margins), per_row):
                group = ca.vertcat(*margins[first:first + per_row])
                self._separation_rows.append(len(lbg))
                g.append(-logsumexp(-opt.k * group) / opt.k + crowd)
                lbg.append(0.0)
                ubg.append(ca.inf)
        return crowd, [when for when, _, _, _ in samples], [spacing for _, _, spacing, _ in samples]

    # ------------------------------------------------------------------ guesses
    def _params(self, start, t0: float, done=None, first_duration: float | None = None,
                start_velocity=None) -> np.ndarray:
        """The NLP's parameter vector: start, mission time, conjunct switches, first duration,
        start velocity."""
        flags = np.zeros(len(self.conjuncts)) if done is None else np.asarray(done, float)
        fixed = first_duration is not None and self.timing.keeps_first_arrival
        v0 = np.zeros(self.d) if start_velocity is None else np.asarray(start_velocity, float)
        return np.concatenate([start, [t0], flags, [first_duration if fixed else 0.0, float(fixed)], v0,
                               np.ones(self._n_T), np.zeros(self._peer_values.numel())])

    def _with_peers(self, p, x) -> np.ndarray:
        """p with the peers' plans linearised about the sample times of the primal point x."""
        if not self.opt.max_peers:
            return p
        p = p.copy()
        times, spacings = (np.asarray(v, float).ravel() for v in self._samples(x, p))
        # (the peer's peak speed within a whole spacing of each sample: the solve may move it)
        p[len(p) - self._peer_values.numel():] = linearised_peers(self._peers, times, self.d,
                                                                   self.opt.max_peers, spacings)
        return p

    def _unsafe_index(self) -> int:
        return self._tangent_slice().stop

    def _duration_slice(self) -> slice:
        k = (self.N - 1) * self.d + len(self._aux_tasks)
        return slice(k, k + self._n_T)

    def _tangent_slice(self) -> slice:
        k = self._duration_slice().stop
        return slice(k, k + self._n_M)

    def _start_velocity(self, p) -> np.ndarray:
        k = self.d + 1 + len(self.conjuncts) + 2
        return p[k:k + self.d]

    def _T_ref_slice(self) -> slice:
        k = self.d + 1 + len(self.conjuncts) + 2 + self.d
        return slice(k, k + self._n_T)

    def _with_reference(self, p, x, first_duration: float | None = None):
        """(p, x) with the durations' reference set to the durations of the primal point x, the
        first one to `first_duration` if given: an online replan keeps the previous plan's
        arrival time at the next point (otherwise every replan postpones it by the time since
        the last one, and the flight slows down without end)."""
        if not self._n_T:
            return p, x
        durations = self._duration_slice()
        first = durations.start
        p, x = p.copy(), np.array(x, float)
        if first_duration is not None:
            x[first] = np.clip(first_duration, self._lbx[first], self._ubx[first])
        p[self._T_ref_slice()] = x[durations]
        return p, x

    def _pack(self, points, durations, aux, p) -> np.ndarray:
        """The primal point of a guess: its points, start times, durations (already fitted to
        the timing: `_fitted_durations`), tangents and just enough elastic slack."""
        avals = [aux.get(self.tasks.index(task), 0.5 * (lo + hi))
                 for task, lo, hi in zip(self._aux_tasks, self._lbx[(self.N - 1) * self.d:],
                                         self._ubx[(self.N - 1) * self.d:])]
        parts = [points[1:].reshape(-1), np.array(avals, float)]
        if self.timing.has_duration_variables:
            parts.append(np.clip(durations, MIN_DURATION_S, self.mission.horizon))
            parts.append(self.timing.initial_tangents(points, parts[-1], self._start_velocity(p)))
        parts.append(np.zeros(self._n_unsafe + self._n_crowd))
        if self.opt.mode == "boolean":
            parts.append([0.0])
        x = np.clip(np.concatenate(parts), self._lbx, self._ubx)
        # just enough elastic slack to make the guess's hulls (and separations) feasible
        p = self._with_peers(p, x)
        k = self._unsafe_index()
        for n, rows in ((self._n_unsafe, self._safety_rows), (self._n_crowd, self._separation_rows)):
            if n:
                rows = np.array(rows)
                gv = np.asarray(self._g(x, p)).ravel()[rows]
                x[k] = max(0.0, float(np.max(self._lbg[rows] - gv)))
                k += 1
        if self.opt.mode == "boolean":     # start with the slack that makes the guess feasible
            x[-1] = max(0.0, self._lbg[-1] - float(self._rho(x, p)))
        return x

    def initial_guess(self, start, t0: float = 0.0, done=None) -> np.ndarray:
        """The best of a few tours (deadline order, and each dwell task moved last)."""
        return self._best_guess(self._params(np.asarray(start, float), t0, done))

    def _best_guess(self, p) -> np.ndarray:
        return self._guesses(p)[0]

    def _guesses(self, p) -> list[np.ndarray]:
        """Primal starts from the first stage, best first: its tours, and the greedy tour with
        each dwell group moved last. Ranked by smooth robustness less 10 x constraint
        violation, after those whose smooth robustness is positive.

        A guess that misses the formula because it takes longer than the mission has left may
        start squeezed instead (`_squeezed`). One that still misses the formula squeezed is
        ranked by the violation of its unsqueezed timing: the squeeze breaks the limits on
        purpose, and the rank is how near its tour comes to the formula."""
        start, t0 = p[:self.d], float(p[self.d])
        flags = p[self.d + 1:self.d + 1 + len(self.conjuncts)]
        skip = {g for g in range(len(self.guess.groups)) if flags[g] > 0}
        orders = self.guess.tours(start, t0, skip, self.opt.first_stage_candidates,
                                  self.opt.first_stage_budget)
        for g, alts in enumerate(self.guess.groups):
            if g not in skip and any(goal.dwell > 0 for alt in alts for goal in alt):
                order = self.guess.greedy_order(start, (g,), skip)
                if order not in orders:
                    orders.append(order)
        scored = []
        for order in orders:
            pts, durs, aux = self.guess.build(start, t0, self.N, skip=skip, order=order)
            durs = self._fitted_durations(pts, durs, p)
            aux = self._retimed(durs, t0, aux)
            x = self._pack(pts, durs, aux, p)
            rho = float(self._rho(x, p))
            ranked_by = x        # (one still missing the formula squeezed: by its tour's timing)
            if rho <= 0:
                x, rho = self._squeezed(pts, durs, aux, p, x, rho)
                ranked_by = x if rho > 0 else ranked_by
            violation = self._violation(ranked_by, self._with_peers(p, ranked_by))
            scored.append((rho > 0, rho - 10.0 * violation, len(scored), x))
        scored.sort(key=lambda item: (not item[0], -item[1], item[2]))
        return [x for *_, x in scored]

    def _fitted_durations(self, points, durations, p) -> np.ndarray:
        """The first stage's segment durations fitted to the timing (stretched into the limits:
        Timing.scale_guess)."""
        if not self.timing.has_duration_variables:
            return durations
        v0 = self._start_velocity(p)
        fitted = self.timing.scale_guess(points, np.asarray(durations, float), v0)
        # the stays that wait for a time given back where the fitted legs run late; the
        # neighbours' tangents change with them, so fitted to the limits once more
        return self.timing.scale_guess(points, self.guess.fitted_holds(durations, fitted), v0)

    def _retimed(self, durations, t0: float, aux: dict) -> dict:
        """The guess's start variables on its fitted clock (durations: the control points' time
        steps from t0); unchanged where the timing keeps the first stage's clock."""
        if not self.timing.has_duration_variables:
            return aux
        return {**aux, **self.guess.retimed_aux(t0 + np.concatenate([[0.0], np.cumsum(durations)]))}

    def _squeezed(self, pts, durs, aux, p, x, rho) -> tuple[np.ndarray, float]:
        """A guess x (durations `durs`, within the limits) that misses the formula (smooth
        robustness rho <= 0) and takes longer than the mission has left: the same tour with its
        durations times the first of GUESS_SQUEEZES that meets the formula (none shorter than
        SQUEEZE_FLOOR of the time left); else the squeeze that comes nearest to the formula,
        if it is within SQUEEZE_NEAR of it and SQUEEZE_GAIN above x; else x as it was. IPOPT
        then starts outside the limits, on the tour's timing, and repairs the limits. From the
        guess within them, whose last goals were past their deadline, it stopped at a local
        optimum that misses them (stlpy_random_multitarget: 5 targets, a Catmull-Rom guess of
        29-33 s for the 25 s horizon, smooth robustness -3.4; stlpy_either_or: every tour
        23.6-24.5 s of the 20, the tour through T2 at 0.8 of it -0.012 against -2.98, and the
        first oracle's plan from it is ok). Squeezing every guess that missed the formula, or
        squeezing it further, made sequenced random missions slower (p95 210 -> 303-350 ms);
        so did a squeeze that gains less than SQUEEZE_GAIN (sequenced:1611972076, -0.0330 ->
        -0.0329: 19 -> 171 iterations)."""
        left = self.mission.horizon - float(p[self.d])
        if not self._n_T or left <= 0:
            return x, rho
        total = float(np.sum(x[self._duration_slice()]))
        best = (x, rho)
        for factor in GUESS_SQUEEZES:
            if factor * total < SQUEEZE_FLOOR * left:
                break
            squeezed = self._pack(pts, factor * durs, self._retimed(factor * durs, float(p[self.d]), aux), p)
            squeezed_rho = float(self._rho(squeezed, p))
            if squeezed_rho > 0:
                return squeezed, squeezed_rho
            if squeezed_rho > max(best[1], -SQUEEZE_NEAR, rho + SQUEEZE_GAIN):
                best = (squeezed, squeezed_rho)
        return best

    def owns(self, plan: Plan) -> bool:
        """Whether `plan` is a solution of this planner's own NLP (not of a fallback's or of the
        refiner's), so that its iterate can start this planner's next solve."""
        return plan._warm is not None and plan._warm["nlp"] == self._nlp_shape

    def adopted(self, plan: Plan) -> Plan:
        """`plan` as a warm start of this planner, the contained twin of the planner whose NLP
        it solves: the same variables (its free tangents `pulled_in`), the same rows but for this
        one's workspace rows, which start with zero multipliers. Without multipliers IPOPT's warm
        solver wandered from the plan (sequenced:2111157612: 300 iterations, 1.8 s, then a cold
        solve)."""
        at, count = self._contained_rows
        lam_g = np.insert(plan._warm["lam_g"], at, np.zeros(count))
        if lam_g.size != self._lbg.size or plan._warm["x"].size != self._lbx.size:
            raise ValueError("adopted: the plan is not of this planner's uncontained NLP")
        adopted = replace(plan)
        adopted._warm = dict(plan._warm, x=self.pulled_in(plan), lam_g=lam_g, nlp=self._nlp_shape, adopted=True)
        return adopted

    def pulled_in(self, plan: Plan) -> np.ndarray:
        """plan's primal point with its free tangents (if any) moved just enough for the
        segments' Bezier polygons to lie in the workspace: where the contained twin starts.
        From the plan itself, 0.54 m out (the door puzzle T=30), IPOPT's path to a contained
        plan turned on the last bits of its Hessian (0.223 in 49 iterations, or 0.008 in 221)."""
        x = plan._warm["x"].copy()
        if self._n_M:
            box = self.mission.workspace
            x[self._tangent_slice()] = self.timing.contained_tangents(
                plan.control_points, np.diff(plan.times), x[self._tangent_slice()], box.lo, box.hi)
        return np.clip(x, self._lbx, self._ubx)

    def planner_of(self, plan: Plan) -> "SplinePlanner | None":
        """The planner whose NLP `plan` solves: this one, or one of its fallbacks built so far (or
        one of theirs: a fallback's contained twin)."""
        if self.owns(plan):
            return self
        return next((found for fallback in self._fallbacks.values()
                     if (found := fallback.planner_of(plan)) is not None), None)

    def shifted(self, plan: Plan, passed: int) -> np.ndarray:
        """A primal start for the next solve after the vehicle passed `passed` control points:
        drop them and repeat the last point (the shrinking horizon of thesis section 5.2.1)."""
        x = plan._warm["x"].copy()
        nq = (self.N - 1) * self.d
        Q = x[:nq].reshape(self.N - 1, self.d)
        passed = min(passed, self.N - 2)
        x[:nq] = np.vstack([Q[passed:], np.repeat(Q[-1:], passed, axis=0)]).ravel()
        if self._n_T:
            durations = self._duration_slice()
            lowest = self._lbx[durations][:passed]
            x[durations] = np.concatenate([x[durations][passed:], lowest])
        if self._n_M:        # the passed points' tangents go with them; the repeated end rests
            M = x[self._tangent_slice()].reshape(self.N - 2, self.d)
            x[self._tangent_slice()] = np.vstack([M[passed:], np.zeros((passed, self.d))]).ravel()
        return np.clip(x, self._lbx, self._ubx)

    def _violation(self, x, p) -> float:
        if not self.n_g:
            return 0.0
        gv = np.asarray(self._g(x, p)).ravel()
        return float(np.sum(np.maximum(self._lbg - gv, 0)) + np.sum(np.maximum(gv - self._ubg, 0)))


    # ------------------------------------------------------------------ solving
    def solve(self, start=None, t0: float = 0.0, warm: Plan | None = None,
              x0: np.ndarray | None = None, done=None, verify: bool = True,
              first_duration: float | None = None, start_velocity=None, peers=()) -> Plan:
        """Plan from `start` at mission time `t0`.

        A plan whose spline leaves the workspace between its control points is solved again by
        the contained twin of the planner that made it (`_kept_inside`).

        warm: a previous plan of this planner's NLP (not a fallback's or a refined one: those
        are ignored); its primal-dual solution starts IPOPT. Should the
        warm solve not give a satisfying plan, a cold solve from the planner's own guess follows
        (solve_time then counts both). x0: a primal start near a solution (online: the
        current plan shifted past its flown points), solved warm without multipliers, then cold
        from the same start if that is not ok; it replaces the planner's own guess.
        done: one flag per top-level conjunct (`self.conjuncts`); 1 switches it off.
        verify: check the plan's exact robustness (over the formula from t0); an online caller
        that checks flown history + plan itself passes False.
        first_duration: seconds to the first free control point (an online replan keeps the
        previous plan's arrival time there): fixed for centripetal timing, instead of (4.2);
        the start and reference of the first duration for free timing.
        start_velocity: free timing only: the spline's velocity at `start` (default: at rest).
        peers: other vehicles' plans (separation.PeerPlan, at most options.max_peers) to keep
        options.separation_m from; a plan that comes closer is never ok.
        """
        plan = self._solve(start, t0, warm, x0, done, verify, first_duration, start_velocity, peers)
        return self._kept_inside(plan, dict(start=plan.control_points[0], t0=t0, done=done, verify=verify,
                                            first_duration=first_duration, start_velocity=start_velocity,
                                            peers=tuple(peers)))

    def _kept_inside(self, plan: Plan, request: dict) -> Plan:
        """`plan`, or if its spline swings out of the workspace between its control points by
        more than WORKSPACE_TOLERANCE_M (a free tangent or a short neighbour lets a segment
        overshoot: the door puzzle T=30 by 0.54 m past x = 15.01, and mpc_node refuses a
        reference 0.5 m out), the same request solved again from it by the contained twin
        of the planner whose NLP it solves (built on first use), if that plan is ok. The rows
        are not in every NLP: inactive as they mostly are, they still cost IPOPT 45 % more time
        over 211 stlpy, thesis and random missions, and changed 38 of their plans."""
        if not plan.ok or self.opt.contained:
            return plan
        owner = self.planner_of(plan)
        if owner is None or not owner.timing.tight_hulls or self.workspace_excess(plan) <= WORKSPACE_TOLERANCE_M:
            return plan
        t_build = time.perf_counter()
        twin = owner._fallback("contained", replace(owner.opt, contained=True, N=owner.N))    # (N: not again)
        built = time.perf_counter() - t_build
        start = twin.adopted(plan)
        inside = twin.solve(warm=start, x0=start._warm["x"], **request)
        inside.guess_time += plan.guess_time
        inside.solve_time += plan.solve_time + built
        if inside.ok:
            return inside
        plan.solve_time = inside.solve_time
        return plan

    def _solve(self, start, t0, warm, x0, done, verify, first_duration, start_velocity, peers) -> Plan:
        start = np.asarray(self.mission.start if start is None else start, float)
        if start.shape != (self.d,) or not np.all(np.isfinite(start)):
            raise ValueError(f"start must be {self.d} finite numbers, got {start}")
        if t0 <= 0.0:      # later, the flown part may already have settled what a check assumes
            reason = refusal(self.mission, start)
            if reason is not None:
                return self._failed(start, t0, f"infeasible: {reason}")
        self._peers = tuple(peers)
        p = self._params(start, t0, done, first_duration, start_velocity)
        args = dict(p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        # a warm start: the previous plan's primal-dual solution; or x0, a previous plan shifted
        # past its flown points (online), from which the warm solver's small barrier parameter
        # needs ~3 IPOPT iterations where a cold start needed 13-33 (many_target_3d, lockstep)
        adopted = False
        if warm is not None and self.owns(warm):
            x_warm, multipliers = warm._warm["x"], dict(lam_x0=warm._warm["lam_x"], lam_g0=warm._warm["lam_g"])
            adopted = bool(warm._warm.get("adopted"))
        elif x0 is not None:
            x_warm, multipliers = np.asarray(x0, float), {}     # (its rows moved with its points)
        else:
            x_warm = None
        if x_warm is not None:
            p_warm, x_warm = self._with_reference(p, x_warm, first_duration)
            p_warm = self._with_peers(p_warm, x_warm)
            # (a twin's adopted start, no solution of its NLP: from it the quality function can
            # wander where probing does not, obstacle_field:2628596262 -0.076, then 0.485;
            # probing first changed the door puzzle T=30's twin plan, whose replans then failed
            # in flight: 0.009 flown, 143 of 150 replans dropped, against 0.221 and none)
            plan = self._run_then(self._warm, self._warm_probing if adopted else None, p_warm,
                                  dict(args, p=p_warm, x0=x_warm, **multipliers), verify)
            plan.warm_started = True
            budget = None if verify else self.opt.max_wall_time_s   # (a verified solve has none)
            if plan.ok or (budget and plan.solve_time > 0.5 * budget):
                return plan        # (no time left for a cold solve within the same deadline)
            spent = plan.solve_time
        else:
            spent = 0.0
        t_guess = time.perf_counter()
        starts = self._guesses(p) if x0 is None else [np.asarray(x0, float)]
        guess_time = time.perf_counter() - t_guess
        best, polished = self._polish(starts, p, args, verify, first_duration if x0 is not None else None)
        best.guess_time, best.solve_time = guess_time, spent + polished
        if best.ok and verify and x0 is None:
            return self._refined(best, p)
        if best.ok or not verify or x0 is not None:
            return best
        # every candidate failed: the larger or freer NLPs of `_fallback_options`, in turn (each
        # built once, on demand; its build counts as solve time); the first ok plan, else the
        # most robust
        for key, options in self._fallback_options():
            if self.should_stop():
                return best
            t_build = time.perf_counter()
            fallback = self._fallback(key, options)
            built = time.perf_counter() - t_build
            retry = fallback.solve(start, t0, done=done, verify=True, first_duration=first_duration,
                                   start_velocity=start_velocity, peers=self._peers)
            retry.guess_time += best.guess_time
            retry.solve_time += best.solve_time + built
            best = _kept(best, retry)
            if best.ok:
                break
        if not best.ok and not self.should_stop():
            best = self._rest_legs_retry(best, p, args)
        if not best.ok and not self.should_stop():
            self._certify_failure(best, start, t0, done, start_velocity)
        return best

    def _polish(self, starts, p, args, verify: bool, first_duration) -> tuple[Plan, float]:
        """Polish primal starts in turn with the cold solvers: (the first satisfying plan, else
        the most robust one; the solve time spent). Without verification only the first start:
        the caller judges the plan. Polishing on to keep the most robust of all cost 2-5x the time
        on the stlpy and thesis missions for no better plan there (measured once, not
        reproducible here). A verified start that itself satisfies the formula is the plan
        (`_satisfying_start`), and the later starts are not polished. Where plans are refined
        (`refines`: free timing), the start is checked before its polish: a satisfying start
        at its ceiling is the plan, one below it is refined (`_refined`), and only if that
        gives no better plan is it polished as before, the start kept if the polish does worse;
        a start that satisfies the formula but breaks the limits is refined, and its refinement
        is the plan if that is ok and keeps KEPT_OF_BROKEN_START of the start's robustness; an
        ok but weaker one is kept aside and the next start is tried the same way (the most
        robust of them is the plan if nothing polished does better), and once a refinement
        fails the starts are polished. stlpy's RandomMultitarget seed 45 (`stl-bench
        --stlpy-multitarget`): every start broke the limits; the first one's refinement, 0.012
        (its start 0.498: the limits cost its dip into the target the start stands on the edge
        of), was the plan, where the second one's keeps 0.497.
        From a satisfying start a cold IPOPT solve, whose barrier begins large, mostly leaves it,
        and often ends at a plan that misses the formula (stlpy_either_or_25: 60 + 83 iterations
        to -0.97 and -0.16, then its start refined to 0.500), where the refinement, a warm
        solve, stays by it. Elsewhere the start is checked after a polish that missed the
        formula or the ceiling: in the patrol and stopover families that start was the first,
        and polishing the other three, which all failed too, was 3/4 of the time.
        The first checked start that misses the formula is polished on the free-tangent NLP
        first (`_polished_with_free_tangents`), and that plan, if ok, is the plan: from
        stlpy_reach_avoid's late tour (-2.13) the Catmull-Rom polish met the goal's edge at the
        deadline (39 iterations, 0.006) and its refinement took 29 more (0.322), slower than
        stlpy's smooth solver; free tangents reach the same 0.322 in 29 (55 -> 25 ms). Once a
        solve, as one that fails costs a cold solve: at `stl-bench --random 1200 --seed 10`
        (six families) it changed 12 sequenced plans (within 3.3 mm either way), 6 missions took
        50-106 ms more and the total was the same (28.0 / 28.2 s, side by side); of stlpy's
        RandomMultitarget seeds 0-299 it changed 2 (seed 35 0.245 -> 0.496, seed 65 0.123 ->
        0.105); the thesis's scenarios kept their plans."""
        best, spent, broken_refined, weak, free_tried = None, 0.0, False, None, False
        for guess in starts[:self.opt.first_stage_polish if verify else 1]:
            checked, floor = verify and self.refines, None
            if checked:
                t_check = time.perf_counter()
                start = self._satisfying_start(guess, p, first_duration, 0.0, broken_limits=True)
                spent += time.perf_counter() - t_check
                if start is not None and not start.ok:
                    # it satisfies the formula but breaks the limits: refined at once, as a
                    # satisfying start is, instead of polished cold first (each such start, until
                    # a refinement fails)
                    if not broken_refined:
                        refined = self._refined(start, p, of_start=True)
                        spent += refined.solve_time
                        if refined.ok and refined.robustness >= KEPT_OF_BROKEN_START * start.robustness:
                            return refined, spent
                        if refined.ok:
                            # weak: the limits cost this tour most of its margin; the next
                            # start's refinement may keep its own (the weak one is kept if not)
                            if weak is None or refined.robustness > weak.robustness:
                                weak = refined
                            continue
                        broken_refined = True      # (a failed one: the later starts are polished)
                    start = None
                if start is not None:
                    refined = self._refined(start, p, of_start=True)
                    spent += refined.solve_time      # (the refinement's, tried or kept)
                    if refined is not start or start.robustness >= REFINE_BELOW * self.ceiling:
                        return refined, spent
                    floor = start     # not improved: polished as before, and kept if better
                elif not free_tried:
                    # it misses the formula: polished on the free-tangent NLP first (once a solve)
                    free_tried = True
                    free = self._polished_with_free_tangents(guess, p, first_duration)
                    spent += free.solve_time
                    if free.ok or self.should_stop():     # (asked to stop: the plan there is)
                        return free, spent
            p_cold, x_start = self._with_reference(p, guess, first_duration)
            p_cold = self._with_peers(p_cold, x_start)
            t_build = time.perf_counter()
            solvers = self._verified_colds if verify else self._colds
            spent += time.perf_counter() - t_build      # (a twin's are built on first use)
            for solver in solvers:
                if best is not None and self.should_stop():
                    return best, spent
                plan = self._run(solver, p_cold, dict(args, p=p_cold, x0=x_start), verify)
                spent += plan.solve_time
                if best is None or (plan.ok and not best.ok) or (plan.ok == best.ok and plan.robustness > best.robustness):
                    best = plan
                # (unverified, an ok plan is only a feasible one: one that used up its cap goes
                # on, and is kept if the next one does worse; so does a repaired one: many_target
                # T=25 at N = 9 was 0.250 repaired from the first oracle, 0.299 from the next)
                if plan.ok and not plan.repaired and not self._capped_below_ceiling(plan, verify):
                    break
            if verify and not checked and (not best.ok or best.robustness < REFINE_BELOW * self.ceiling):
                # (a plan below its ceiling may be one IPOPT made of a better start: patrol:
                # 3478692713 polished 0.393 into 0.095)
                t_check = time.perf_counter()
                start = self._satisfying_start(guess, p, first_duration, best.robustness if best.ok else 0.0)
                spent += time.perf_counter() - t_check
                if start is not None:
                    best = start
            if floor is not None and (not best.ok or floor.robustness > best.robustness):
                best = floor
            if best.ok and (verify or best.solver_status != "Maximum_Iterations_Exceeded"):
                break
        if weak is not None and (best is None or not best.ok or weak.robustness > best.robustness):
            best = weak
        return best, spent

    def _polished_with_free_tangents(self, guess, p, first_duration) -> Plan:
        """The primal start `guess` of this NLP polished cold on the free-tangent NLP (the
        refiner's, `_refined`; its first cold oracle), the Catmull-Rom tangents of the start as
        its tangents' start; the plan is refined. See `_polish`."""
        t_build = time.perf_counter()
        refiner = self._refiner()
        solver = refiner._verified_colds[0]
        self.build_time += time.perf_counter() - t_build      # (the refiner's, once a mission)
        p_guess, x_guess = self._with_reference(p, guess, first_duration)
        points, times, _, _ = self._spline_arrays(x_guess, p_guess)
        args = self._on_refiner(refiner, x_guess, points, times, p, first_duration)
        plan = refiner._run(solver, args["p"], args)
        plan.refined = plan.ok
        return plan

    def _on_refiner(self, refiner: "SplinePlanner", x, points, times, p, first_duration=None) -> dict:
        """The solver arguments of this NLP's primal point x (its spline: `points` at `times`)
        on the refiner's NLP: x with its Catmull-Rom tangents inserted as the tangent variables
        (the refiner's family holds every Catmull-Rom spline), the refiner's bounds, duration
        reference and peers."""
        tangents = refiner.timing.initial_tangents(points, np.diff(times), self._start_velocity(p))
        x = np.clip(np.insert(x, refiner._tangent_slice().start, tangents), refiner._lbx, refiner._ubx)
        p, x = refiner._with_reference(p, x, first_duration)
        p = refiner._with_peers(p, x)
        return dict(p=p, lbx=refiner._lbx, ubx=refiner._ubx, lbg=refiner._lbg, ubg=refiner._ubg, x0=x)

    def _capped_below_ceiling(self, plan: Plan, verify: bool) -> bool:
        """Whether an ok plan that used up its oracle's iteration cap goes on to the next oracle
        (the more robust of the two kept): unverified, always; verified, where no refinement
        follows (`refines`) and the plan is below REFINE_BELOW of the ceiling. Centripetal
        two_target T=50's first oracle ends at 0.300 in 24 iterations or at 0.232 capped at 60,
        as the last bits of its Hessian fall (the derivative-free overflow shift of encoding's
        logsumexp moved them)."""
        if plan.solver_status != "Maximum_Iterations_Exceeded":
            return False
        return not verify or (not self.refines and plan.robustness < REFINE_BELOW * self.ceiling)

    def _satisfying_start(self, x_start, p, first_duration, above: float,
                          broken_limits: bool = False) -> "Plan | None":
        """The primal start as a plan if it is itself ok: IPOPT's barrier steps can leave a
        satisfying start for a KKT point that misses the formula (F[0,5] G[0,14] A & F[0,25] B:
        from its first stage's tour at exact rho 0.45 both oracles stopped at -0.73,
        Solve_Succeeded) or satisfies it less. Only a start more robust than `above` (the plan it
        would replace; 0 for none) is made a plan. Its solver_status is FIRST_STAGE: no IPOPT
        solve made it. broken_limits: also a start that satisfies the formula but breaks the
        NLP's rows (a corner of the Catmull-Rom spline over the acceleration limit), as a plan
        that is not ok (status FIRST_STAGE), for `_refined` to mend with free tangents."""
        p_start, x_start = self._with_reference(p, x_start, first_duration)
        p_start = self._with_peers(p_start, x_start)
        points, times, _, _ = self._spline_arrays(x_start, p_start)
        if not _makes_a_spline(points, times):
            return None
        # (the exact verdict, not the smooth rho: that plans deadlines early, and a start that
        # meets them late is negative there: F[0,23] B & G[3,16] A, 0.17 exact, -1.03); first
        # alone, as a start seldom beats its plan, and a plan's other checks double the time
        rho = robustness(self.mission.formula, self._spline_of(x_start, p_start), self.mission.regions,
                         0.0, self.opt.robustness_dt)
        if not rho > above:
            return None
        plan = self._plan_from(x_start, p_start, FIRST_STAGE, 0, 0.0, False, exact=rho)
        return plan if plan.ok or (broken_limits and plan.status == FIRST_STAGE) else None

    def _rest_legs_retry(self, best: Plan, p, args) -> Plan:
        """The last try of a verified cold solve whose every candidate and fallback failed, with
        free timing: the first stage again with every leg timed from rest to rest ((2.34)/(2.35))
        instead of at free timing's cruise speed, polished on this planner's own NLP (nothing to
        build). The cruise clock costs a leg its length over the speed alone; where a tour turns
        back between short legs the flight takes longer, so a tour it ranks in time is late, and
        the one that keeps the deadlines can be ranked out: sequenced:1687142940 and
        sequenced:4020009325 (`stl-bench --random 400 --seed 2 --family sequenced`) failed from
        every tour of every planner, and from rest-to-rest legs are solved (0.370 and 0.354).
        Last, so that every plan found before is the same."""
        if not (self.fall_back and self.timing.has_duration_variables):
            return best
        t_guess = time.perf_counter()
        self.guess.rest_legs = True
        try:
            starts = self._guesses(p)
        finally:
            self.guess.rest_legs = False
        guess_time = time.perf_counter() - t_guess
        retry, spent = self._polish(starts, p, args, True, None)
        retry.guess_time, retry.solve_time = best.guess_time + guess_time, best.solve_time + spent
        return self._refined(retry, p) if retry.ok else _kept(best, retry)

    def _certify_failure(self, plan: Plan, start, t0: float, done, start_velocity) -> None:
        """After every candidate and fallback failed: if stl-certify's relaxation proves that no
        trajectory from rest at `start` satisfies the mission, the plan's status says so (and
        why) instead of "not_satisfying". Only for a cold solve from rest at t = 0 with every
        conjunct live (the relaxation's assumptions); its time counts as solve time. A deadline
        the limits cannot meet is proved at once; the door puzzle needs a finer dt than the
        default (stl-certify, minutes)."""
        at_rest = start_velocity is None or not np.any(np.asarray(start_velocity, float))
        if not (self.fall_back and self.opt.certify_failures and t0 <= 0.0 and done is None and at_rest):
            return
        verdict = certify(self.mission, self.opt.certify_dt_s, self.opt.certify_time_limit_s, start,
                          self.opt.certify_nodes)
        plan.solve_time += verdict.solve_time_s
        if verdict.infeasible:
            plan.status = f"infeasible: {verdict.reason(self.mission)}"

    def _fallback(self, key: str, options: PlannerOptions) -> "SplinePlanner":
        """The planner of a fallback or of the refinement, built on first use."""
        if key not in self._fallbacks:
            self._fallbacks[key] = SplinePlanner(self.mission, options, fall_back=False)
            self._fallbacks[key].should_stop = self.should_stop
        return self._fallbacks[key]

    def _refined(self, plan: Plan, p, of_start: bool = False) -> Plan:
        """A satisfying free-timing plan below REFINE_BELOW of the formula's ceiling, solved
        again with its interior tangents free too: HermiteTiming at the same N, whose family
        holds every Catmull-Rom spline, so IPOPT starts at this very plan with its multipliers
        (the two NLPs have the same constraint rows). The more robust ok plan of the two. On the
        stlpy scenarios with free timing a cubic segment cannot accelerate, cruise and brake: a
        reach-avoid plan arrived at its goal's edge at the deadline (rho 0.006; 0.322 refined,
        in 29 more iterations). The refiner's build counts as build time (once per mission).
        A first-stage start (solver_status FIRST_STAGE) is refined only when `_polish` takes it
        (of_start); its refinement was tried then, and is not tried again. Such a start may
        satisfy the formula and break the limits (`_satisfying_start`'s broken_limits; not ok):
        its refinement is then the plan if that is ok and not much weaker (`_polish`): the door
        puzzle T=30's start (exact 0.200, a corner over the acceleration limit) refined to 0.102 in 38
        iterations, where a fallback with 3 more points and then one with free tangents took
        3-10 s (to 0.196). Such a start is refined before any polish (`_polish`): refined only
        once every polish had failed, the door puzzle T=30 took 672 ms instead of 135 (its two
        cold polishes of the first tour fail), stlpy_either_or 0.492 instead of 0.500, 9 of 1200
        random missions 1.6 times the time (`stl-bench --random 1200 --seed 8`, six families;
        robustness within 1.9 mm), but stlpy_random_multitarget 87 ms and 0.378 instead of
        115 ms and 0.357 (62 iterations against 40 + 5; 24 December, 21:05-21:25 UTC).
        A start is refined by `_warm_probing`, a plan by the warm solver."""
        below = plan.robustness < REFINE_BELOW * self.ceiling or not plan.ok
        if not (self.refines and below) or plan.refined:
            return plan
        if plan.solver_status == FIRST_STAGE and not of_start:
            return plan
        t_build = time.perf_counter()
        refiner = self._refiner()
        first = refiner._warm_probing() if plan.solver_status == FIRST_STAGE else refiner._warm
        self.build_time += time.perf_counter() - t_build
        args = self._on_refiner(refiner, plan._warm["x"], plan.control_points, plan.times, p)
        tangent_slots = refiner._tangent_slice()        # (zero multipliers for the new variables)
        lam_x = np.insert(plan._warm["lam_x"], tangent_slots.start,
                          np.zeros(tangent_slots.stop - tangent_slots.start))
        args.update(lam_x0=lam_x, lam_g0=plan._warm["lam_g"])
        p = args["p"]
        # (from a start, probing can wander where the quality function does not, though more
        # seldom: stopover:528999188 -0.496, then 0.325; 2 of 240 random missions)
        refined = refiner._run_then(first, (lambda: refiner._warm) if first is not refiner._warm else None, p, args)
        if refined.ok and (refined.robustness > plan.robustness or not plan.ok):
            refined.refined = True
            refined.guess_time, refined.solve_time = plan.guess_time, plan.solve_time + refined.solve_time
            return refined
        plan.solve_time += refined.solve_time
        return plan

    def _refiner(self) -> "SplinePlanner":
        """The free-tangent planner (built on first use) that refines this planner's plans, with
        this solve's peers: it solves no request of its own there, and kept the peers of its
        last one (none at first), so a fleet vehicle's refined first plan ignored the peers'
        plans."""
        refiner = self._fallback(*self._free_tangents())
        refiner._peers = self._peers
        return refiner

    @property
    def refines(self) -> bool:
        """Whether a verified cold solve's satisfying plan is refined with free tangents
        (`_refined`): free timing, refine on, not a fallback planner itself."""
        return self.fall_back and self.opt.refine and self.timing.name == "free"

    def _free_tangents(self) -> tuple[str, PlannerOptions]:
        """The free-tangent planner's key and options (the refiner and a fallback: one planner)."""
        return "free tangents", replace(self.opt, timing="hermite", N=self.N)

    def _fallback_options(self) -> list[tuple[str, PlannerOptions]]:
        """What a verified cold solve tries when every candidate failed: with automatic N,
        N_GROWTH more points (N was too small for the tour); with free timing, free tangents
        at the same N (HermiteTiming: a segment can then leave and reach its control points at
        the speeds a tight deadline needs). A fallback planner has none of its own."""
        out = []
        if not self.fall_back:
            return out
        if self.opt.N is None and self.N + N_GROWTH <= N_MAX:
            out.append(("more points", replace(self.opt, N=self.N + N_GROWTH)))
        if self.opt.timing == "free" and self.opt.spline == "catmull_rom":
            out.append(self._free_tangents())
        return out

    def _run(self, solver, p, args, verify: bool = True, relinearise: bool = True) -> Plan:
        t_solve = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as err:     # evaluation errors: report, never raise in normal use
            return self._failed(p[:self.d], float(p[self.d]), f"solver_error: {err}")
        solve_time = time.perf_counter() - t_solve
        stats = solver.stats()
        x = np.asarray(sol["x"]).ravel()
        repaired = False
        if not stats.get("success") and self._violation(x, p) >= FEASIBILITY_TOL:
            stretched = self._stretched(x, p)
            if stretched is not None and self._violation(stretched, p) < FEASIBILITY_TOL:
                x, repaired = stretched, True
        plan = self._plan_from(x, p, stats.get("return_status", "unknown"),
                               int(stats.get("iter_count", -1)), solve_time, bool(stats.get("success")),
                               verify, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        plan.repaired = repaired
        if self._peers and relinearise and plan.status.startswith("separation_violated"):
            # the peers were linearised about the start's sample times, and the plan moved
            # them: linearise about the plan's own and go on from it (a few outer steps)
            budget = self.opt.max_wall_time_s
            for _ in range(PEER_RELINEARISATIONS):
                if budget and plan.solve_time > 0.5 * budget:
                    break                      # (no time left for another step)
                p = self._with_peers(p, x)
                again = self._run(self._warm, p, dict(args, p=p, x0=x, lam_x0=plan._warm["lam_x"],
                                                      lam_g0=plan._warm["lam_g"]), verify, relinearise=False)
                again.solve_time += plan.solve_time
                again.iterations += plan.iterations
                plan, x = again, again._warm["x"]
                if not plan.status.startswith("separation_violated"):
                    break
        return plan

    def _run_then(self, first, then, p, args, verify: bool = True) -> Plan:
        """The plan of the solver `first`; if that is not ok, the plan of the solver `then()`
        (None: none) from the same start, whose solve time counts both solves and the second
        solver's build, if `then()` builds it."""
        plan = self._run(first, p, args, verify)
        if plan.ok or then is None:
            return plan
        t_build = time.perf_counter()
        second = then()
        built = time.perf_counter() - t_build
        again = self._run(second, p, args, verify)
        again.solve_time += plan.solve_time + built
        return again

    def _plan_from(self, x, p, solver_status, iterations, solve_time, success, verify=True,
                   lam_x=None, lam_g=None, exact: float | None = None) -> Plan:
        """The plan of the primal point x, with IPOPT's multipliers for a later warm start (none:
        zeros, one per variable and per constraint row). exact: x's exact robustness, if the
        caller has already judged it (not judged again)."""
        nq = (self.N - 1) * self.d
        points, times, boundary, tangents = self._spline_arrays(x, p)
        aux = x[nq:nq + len(self._aux_tasks)]
        smooth = float(self._rho(x, p))
        spline_args = spline_arguments(**boundary, tangents=tangents)
        if not verify:
            rho, relaxed = math.nan, None
        elif _makes_a_spline(points, times):
            spline = make_spline(self.timing.spline, points, times, **spline_args)
            regions = self.mission.regions
            # the formula's windows are in absolute mission time: judge it from t = 0 (the spline
            # holds its start before t0), never from t0, which would shift every window by t0
            rho = (robustness(self.mission.formula, spline, regions, 0.0, self.opt.robustness_dt)
                   if exact is None else exact)
            relaxed = (robustness(self.rest_formula, spline, regions, 0.0, self.opt.robustness_dt)
                       if self.avoid else None)
        else:
            rho, relaxed = -math.inf, None
        feasible = success or self._violation(x, p) < FEASIBILITY_TOL
        unsafe = float(x[self._unsafe_index()]) if self._n_unsafe else 0.0
        peer_distance = self._peer_distance(points, times, spline_args)
        if not feasible or solver_status in INTERRUPTED:
            status = solver_status
        elif peer_distance < self.opt.separation_m - SEPARATION_TOLERANCE_M:
            status = f"separation_violated: {peer_distance:.3f} m from a peer"
        elif unsafe > 1e-6 and not (verify and rho > self.opt.safety_margin):
            # the hulls do not certify the clearance; the exact monitor of the dense spline
            # still may (then the plan is ok, as every plan is, by the monitor's verdict)
            status = f"hull_clearance_violated by {unsafe:.3f} m"
        elif not verify:
            status = "ok"
        else:
            status = "ok" if rho > 0 else NOT_SATISFYING
        plan = Plan(self.timing.spline, points, times, smooth, rho, relaxed, status, solver_status,
                    iterations, solve_time, self.epsilon, self.gamma, self.opt.k, aux,
                    timing=self.timing.name, peer_distance=peer_distance, tangents=tangents, **boundary)
        plan._warm = {"x": x, "lam_x": np.zeros(self._lbx.size) if lam_x is None else lam_x,
                      "lam_g": np.zeros(self._lbg.size) if lam_g is None else lam_g, "nlp": self._nlp_shape}
        return plan

    def workspace_excess(self, plan: Plan) -> float:
        """How far the plan's spline leaves the workspace, sampled every WORKSPACE_CHECK_DT_S [m]
        (asked of the plan a solve returns, not of every IPOPT run)."""
        times = plan.times
        samples = plan.make_spline()(np.append(np.arange(times[0], times[-1], WORKSPACE_CHECK_DT_S), times[-1]))
        ws = self.mission.workspace
        return float(max(np.max(ws.lo - samples), np.max(samples - ws.hi), 0.0))

    def _stretched(self, x, p) -> np.ndarray | None:
        """x slowed down just enough for its spline to be within the limits: every duration
        times the largest of the timing's `limit_ratios` (the constraints' own bounds), every
        free tangent divided by it. From rest that is a pure time scaling (speeds scale with
        1/s, accelerations with 1/s^2, the path and its Bezier hulls stay); None for a timing
        that cannot say (centripetal, rest-to-rest) or an iterate further out than
        LIMIT_REPAIR_MAX."""
        if not self._n_T or not np.all(np.isfinite(x)):
            return None
        ratios = self.timing.limit_ratios(self._spline_of(x, p))
        factor = -math.inf if ratios is None else float(np.max(ratios))
        if not 1.0 < factor <= LIMIT_REPAIR_MAX:
            return None
        x = x.copy()
        factor *= 1.0 + 1e-6
        x[self._duration_slice()] *= factor
        x[self._tangent_slice()] /= factor
        return np.clip(x, self._lbx, self._ubx)

    def _spline_arrays(self, x, p) -> tuple[np.ndarray, np.ndarray, dict, np.ndarray | None]:
        """(control points, times, end velocities, tangents or None) of the primal point x."""
        nq = (self.N - 1) * self.d
        points = np.vstack([p[:self.d], x[:nq].reshape(self.N - 1, self.d)])
        times = np.asarray(self._times(x, p)).ravel()
        start_v, end_v = self.timing.boundary(self._start_velocity(p))
        tangents = None
        if self._n_M:
            tangents = np.vstack([start_v, x[self._tangent_slice()].reshape(self.N - 2, self.d), end_v])
        return points, times, dict(start_velocity=start_v, end_velocity=end_v), tangents

    def _spline_of(self, x, p):
        points, times, boundary, tangents = self._spline_arrays(x, p)
        return make_spline(self.timing.spline, points, times, **spline_arguments(**boundary, tangents=tangents))

    def _peer_distance(self, points, times, spline_args) -> float:
        """The dense spline's smallest distance to the peers' plans, from its start to the
        horizon (it hovers at its last point after its last time)."""
        if not self._peers or not _makes_a_spline(points, times):
            return math.inf if not self._peers else -math.inf
        spline = make_spline(self.timing.spline, points, times, **spline_args)
        return spline_distance(spline, times[0], self.mission.horizon, self._peers)

    def _failed(self, start, t0, reason) -> Plan:
        return Plan(self.timing.spline, np.atleast_2d(start), np.array([t0]), -math.inf, -math.inf,
                    None, reason, reason, 0, 0.0, self.epsilon, self.gamma, self.opt.k,
                    timing=self.timing.name)


def _makes_a_spline(points, times) -> bool:
    """Whether control points and their times make a spline to judge: finite points, rising times."""
    return bool(np.all(np.isfinite(points)) and np.all(np.diff(times) > 0))


def cold_oracles(N: int) -> tuple[tuple[str, int], ...]:
    """The barrier oracles a cold solve at N control points tries in turn, with their caps."""
    return COLD_ORACLES[::-1] if N >= PROBING_FIRST_FROM_N else COLD_ORACLES


def _kept(best: Plan, retry: Plan) -> Plan:
    """Of a failed plan and a later try whose times already include it: the try if it is ok or
    more robust, else the failed plan carrying every second spent (guesses and solves)."""
    if retry.ok or retry.robustness > best.robustness:
        return retry
    best.guess_time, best.solve_time = retry.guess_time, retry.solve_time
    return best


class _TaskEncoding:
    """The smooth robustness of each kind of fragment task on the plan's control points q at
    times t (spec.TemporalTask.encode calls the method of its kind)."""

    def __init__(self, enc: Encoder, q, t, hulls, start_of: dict, opt: PlannerOptions, mean_segment_s: float):
        self.enc, self.q, self.t, self.hulls, self.start_of, self.opt = enc, q, t, hulls, start_of, opt
        self.mean_segment_s = mean_segment_s      # the horizon over the segments

    def _early(self, a, b):
        return tightened_deadline(a, b, self.opt.deadline_margin_s)

    def conjunction(self, kids) -> Smooth:
        return self.enc.smin(kids)

    def disjunction(self, kids) -> Smooth:
        return self.enc.smax(kids)

    def eventually(self, task) -> Smooth:
        return self.enc.eventually(task.state, task.a, self._early(task.a, task.b), self.q, self.t)

    def always(self, task) -> Smooth:
        return self.enc.always(task.state, task.a, task.b, self.q, self.t, self.hulls)

    def until(self, task) -> Smooth:
        return self.enc.until(task.hold, task.state, task.a, self._early(task.a, task.b), self.q, self.t,
                              self.hulls)

    def reach_hold(self, task) -> Smooth:          # (4.14): G[t', t'+tau] with a <= t' <= b
        start = self.start_of[task]
        return self.enc.always(task.state, start, start + task.tau, self.q, self.t, self.hulls)

    def recur(self, task) -> Smooth:               # (4.16): F in every window of the relaxation
        windows = always_eventually_windows(task.a, task.b, task.tau, self.opt.gf_divisions)
        # a window narrower than the mean segment also counts a segment that meets it and stays
        # in the region (Encoder.eventually): with points alone, a watch needs a control point
        # in every window (patrol's 0.75-1.5 s windows: the first stage's satisfying watch had
        # smooth rho -42). Wider windows, as persistent surveillance's 15 s, fit a point each,
        # and there the extra terms only changed the plan (0.2998 -> 0.2993, free timing)
        narrow = windows[0][1] - windows[0][0] < self.mean_segment_s
        inside = [self.enc.hull(task.state, hull) for hull in self.hulls] if narrow else None
        return self.enc.smin([self.enc.eventually(task.state, lo, self._early(lo, hi), self.q, self.t, inside)
                              for lo, hi in windows])


def make_timing(mission: Mission, options: PlannerOptions) -> Timing:
    if options.spline == "rest_to_rest":
        return RestToRestTiming(mission.limits, options.delta)
    if options.timing == "centripetal":
        return CentripetalTiming(mission.limits, options.delta, options.gamma or default_gamma(mission.limits))
    if options.timing == "hermite":
        return HermiteTiming(mission.limits, options.delta)
    return FreeTiming(mission.limits, options.delta)


def options_for(mission: Mission, **overrides) -> PlannerOptions:
    """PlannerOptions with the mission file's optional planner hints (N, gamma, k, timing)
    applied; an override that is None leaves the hint (or the default)."""
    hints = {k: v for k, v in mission.planner.items() if k in ("N", "gamma", "k", "timing")}
    opt = PlannerOptions(**{**hints, **{k: v for k, v in overrides.items() if v is not None}})
    return replace(opt, N=int(opt.N) if opt.N else None)
