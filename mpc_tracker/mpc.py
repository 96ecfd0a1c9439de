"""Linear MPC on the unit-mass double integrator (2.30), solved as a QP through CasADi's conic
interface (thesis section 5.2.1).

Model: x = [p, v] in 3D, u = acceleration, discretised exactly with a zero-order hold at dt:
p+ = p + dt v + dt^2/2 u, v+ = v + dt u. Horizon N steps (default 100 x 20 ms = 2 s).

Sparse formulation: states and inputs are both variables, tied by the dynamics as equality
rows, so the KKT matrix is banded and OSQP factors it in time linear in N. Cost
    sum_k  q_p |p_k - p_ref,k|^2 + q_v |v_k - v_ref,k|^2 + r |u_k - a_ref,k|^2 + r_d |u_k - u_{k-1}|^2
(input effort is measured against the plan's own acceleration, its feed-forward). Constraints
(5.7)-(5.8) are hard variable bounds: |u| <= a_max, the workspace box and |v| <= v_max.

Feasibility when the vehicle is already outside its state limits (or too fast to stop inside
them): the state bounds of each step are widened just enough to contain the *braking
trajectory* from the current state (full deceleration to rest, then hover). That trajectory
satisfies every constraint of the widened problem, so the QP is always feasible, and the
widening is zero whenever the vehicle can stay within its limits. This keeps the bounds on the
variables themselves; softening them with slacks coupled to every step (measured: 1.5 ms
median) or per step (3.8 ms) costs the QP its banded structure or doubles its size.

The QP is built once; the initial state, the reference, the previous input and the five cost
weights are parameters, the limits are bounds, and each tick warm-starts from the previous
solution shifted one step. The weights being parameters of the QP (not numbers baked into it)
is what lets `set_weights` (mpc_node's q_position ... terminal_weight, `ros2 param set`) take
effect on the very next solve without rebuilding anything: CasADi hands OSQP the Hessian
evaluated at the parameters on every call anyway (see _SOLVER_DEFAULTS).

Ctrl-C during a solve: OSQP installs its own SIGINT handler while it iterates, so an interrupt
landing there never reaches the process's handler; OSQP stops with status "interrupted" and
CasADi raises (printing every input of the QP on stderr). `solve` swallows that print, reports
the tick as failed with status "interrupted", and raises SIGINT again once OSQP has restored the
process's handler, so the interrupt ends the program exactly as one landing anywhere else. That
is for an MPC run in a process that does not hold SIGINT (stl-mission, scripts): a signal
landing after OSQP's last look at its flag is lost there. The node executables hold SIGINT, so
OSQP never sees it (ros_common/interrupts.py).
"""
import contextlib
import io
import signal
import sys
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import scipy.sparse
import scipy.sparse.linalg


@dataclass(frozen=True)
class MPCConfig:
    dt: float = 0.02
    horizon: int = 100
    q_position: float = 10.0
    q_velocity: float = 1.0
    r_input: float = 0.5
    r_rate: float = 2.0
    terminal_weight: float = 10.0     # times q_position/q_velocity on the last state
    solver: str = "osqp"
    solver_options: dict = field(default_factory=dict)
    # try the optimum without inequalities first; the conic solver only when a bound is active
    bounds_inactive_first: bool = True


# the status of a tick whose optimum has no bound active (solved without the conic solver)
SOLVED_INSIDE_BOUNDS = "solved_inside_bounds"
WEIGHTS = ("q_position", "q_velocity", "r_input", "r_rate", "terminal_weight")   # QP parameters


@dataclass(frozen=True)
class Limits:
    workspace_min: tuple = (-1.5, -1.5, 0.0)
    workspace_max: tuple = (1.5, 1.5, 2.0)
    velocity: tuple = (0.5, 0.5, 0.5)
    acceleration: tuple = (0.25, 0.25, 0.25)


@dataclass
class MPCSolution:
    u: np.ndarray            # (N, 3) accelerations
    x: np.ndarray            # (N+1, 6) predicted states, x[0] the initial state
    status: str
    success: bool
    iterations: int
    solve_time: float
    widened: bool            # the state bounds had to be widened (vehicle outside its limits)


# default options per conic solver: quiet, warm-startable, tolerances fit for 1 mm tracking
_SOLVER_DEFAULTS = {
    # CasADi hands OSQP the matrices anew on every call, so OSQP re-equilibrates and refactors
    # each tick: equilibration ("scaling", 10 Ruiz passes by default) was a third of the time and
    # buys nothing on this well-scaled problem (0.65 vs 1.05 ms median); eps 1e-4 is 0.1 mm.
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 4000,
                      "polish": False, "check_termination": 5, "scaling": 0}, "warm_start_primal": True,
             "warm_start_dual": True, "error_on_fail": False},
    "qpoases": {"printLevel": "none", "sparse": True, "error_on_fail": False},
    "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False},
    "daqp": {"error_on_fail": False},
    "proxqp": {"proxqp": {"eps_abs": 1e-5, "max_iter": 4000}, "warm_start_primal": True,
               "warm_start_dual": True, "error_on_fail": False},
    "highs": {"highs": {"output_flag": False}, "error_on_fail": False},
}

# bounds checked with this much slack (1e-9 m, m/s, m/s^2) before the equality-constrained optimum
# is taken, then clipped into them: far below OSQP's own 1e-4 tolerance on the same bounds
_INSIDE_TOLERANCE = 1e-9
# the largest KKT residual, relative to the right-hand side, of a solution taken (LU on a well
# posed system leaves ~1e-15; nearly singular weights leave more, and go to the conic solver)
_KKT_RESIDUAL = 1e-9


class _EqualityConstrainedQP:
    """The MPC's QP without its bounds: min 1/2 w'Hw + q(p)'w  s.t.  J w + g0(p) = 0.

    Its optimum solves one linear KKT system, [H J'; J 0] [w; lam] = [-q; -g0]. When that w is
    inside every variable bound no bound is active, so it is also the optimum of the whole QP
    (the KKT conditions hold with zero bound multipliers, and with r_input > 0 the QP is strictly
    convex on its equality set: every input carries a cost and the states follow from the
    inputs; a weight set with a singular KKT matrix is left to the conic solver). In flight that
    is most ticks: the plans keep within the limits the bounds encode. The KKT matrix depends on
    the weights only, so it is factored once per weight set (scipy's sparse LU), and a tick is
    one CasADi evaluation (the right-hand side), a pair of triangular solves and a residual
    check. H, q, J and g0 are read off the QP's own CasADi expressions, so the two problems
    cannot disagree."""

    def __init__(self, cost, g, w, p):
        zero = ca.DM.zeros(w.shape)
        hessian, gradient = ca.hessian(cost, w)
        self._hessian = ca.Function("mpc_hessian", [p], [hessian])          # of the weights only
        self._jacobian = ca.Function("mpc_jacobian", [p], [ca.jacobian(g, w)])(ca.DM.zeros(p.shape)).sparse()
        rhs = ca.Function("mpc_kkt_rhs", [p], [ca.vertcat(-ca.substitute(gradient, w, zero),
                                                           -ca.substitute(g, w, zero))])
        self.n = w.shape[0]
        self._p = np.zeros(p.shape[0])
        self._rhs = np.zeros(self.n + g.shape[0])
        self._buffer, self._evaluate = rhs.buffer()
        self._buffer.set_arg(0, memoryview(self._p))
        self._buffer.set_res(0, memoryview(self._rhs))
        self._weights: np.ndarray | None = None
        self._kkt = self._lu = None

    def _factored(self, weights: np.ndarray):
        """The KKT matrix of these weights and its LU factors; None if it is singular (weights
        that leave the inputs free: every one zero), so every tick goes to the conic solver."""
        if self._weights is None or not np.array_equal(weights, self._weights):
            hessian = self._hessian(self._p).sparse()
            self._kkt = scipy.sparse.bmat([[hessian, self._jacobian.T], [self._jacobian, None]], format="csc")
            self._weights = weights.copy()
            try:
                self._lu = scipy.sparse.linalg.splu(self._kkt)
            except RuntimeError:              # "Factor is exactly singular"
                self._lu = None
        return self._lu

    def solve(self, p: np.ndarray, weights: np.ndarray, lbx: np.ndarray, ubx: np.ndarray):
        """(w, lam_g) of the QP's optimum if no bound is active in it, else None. p: the QP's
        parameter vector, whose last entries are `weights`. None too where the KKT solve is not
        accurate (a residual above _KKT_RESIDUAL of the right-hand side: nearly singular weights)."""
        self._p[:] = p
        lu = self._factored(weights)
        if lu is None:
            return None
        self._evaluate()
        solution = lu.solve(self._rhs)
        w = solution[:self.n]
        if not (np.all(np.isfinite(solution)) and np.all(w >= lbx - _INSIDE_TOLERANCE)
                and np.all(w <= ubx + _INSIDE_TOLERANCE)):
            return None
        residual = np.abs(self._kkt @ solution - self._rhs).max()
        if residual > _KKT_RESIDUAL * max(1.0, np.abs(self._rhs).max()):
            return None
        return np.clip(w, lbx, ubx), solution[self.n:]


class DoubleIntegratorMPC:
    def __init__(self, config: MPCConfig = MPCConfig()):
        self.cfg = c = config
        N, dt = c.horizon, c.dt
        X = ca.SX.sym("x", 6, N + 1)
        U = ca.SX.sym("u", 3, N)
        x0 = ca.SX.sym("x0", 6)
        p_ref = ca.SX.sym("p_ref", 3, N + 1)
        v_ref = ca.SX.sym("v_ref", 3, N + 1)
        a_ref = ca.SX.sym("a_ref", 3, N)
        u_prev = ca.SX.sym("u_prev", 3)
        q_p, q_v, r_u, r_d, w_N = (ca.SX.sym(name) for name in WEIGHTS)
        A = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        B = np.vstack([0.5 * dt * dt * np.eye(3), dt * np.eye(3)])
        g, lbg, ubg = [X[:, 0] - x0], [0.0] * 6, [0.0] * 6
        cost = 0
        for k in range(N):
            g.append(X[:, k + 1] - (A @ X[:, k] + B @ U[:, k]))
            lbg += [0.0] * 6
            ubg += [0.0] * 6
            w = w_N if k == N - 1 else 1.0
            cost += w * q_p * ca.sumsqr(X[:3, k + 1] - p_ref[:, k + 1])
            cost += w * q_v * ca.sumsqr(X[3:, k + 1] - v_ref[:, k + 1])
            cost += r_u * ca.sumsqr(U[:, k] - a_ref[:, k])
            cost += r_d * ca.sumsqr(U[:, k] - (u_prev if k == 0 else U[:, k - 1]))
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        p = ca.vertcat(x0, ca.vec(p_ref), ca.vec(v_ref), ca.vec(a_ref), u_prev, q_p, q_v, r_u, r_d, w_N)
        qp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {**_SOLVER_DEFAULTS.get(c.solver, {}), **c.solver_options}
        self.solver = ca.qpsol("mpc", c.solver, qp, opts)
        self.N = N
        self._inactive = _EqualityConstrainedQP(cost, qp["g"], w, p) if c.bounds_inactive_first else None
        self._lbg = np.array(lbg)
        self._warm = False                    # the call's x0, lam_x0, lam_g0 hold a warm start
        self._buffer = None                   # (solver, FunctionBuffer, evaluate, inputs, outputs)
        self._steps = np.arange(N)[:, None]
        self._limit_arrays: tuple | None = None   # (limits, lo, hi, acceleration, lbu, ubu, lbx, ubx)
        self.weights = self._check_weights({name: getattr(c, name) for name in WEIGHTS})

    @staticmethod
    def _check_weights(weights: dict) -> np.ndarray:
        values = np.array([float(weights[name]) for name in WEIGHTS])
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ValueError(f"MPC weights must be finite and >= 0: {dict(zip(WEIGHTS, values))}")
        return values

    def set_weights(self, **weights) -> None:
        """New cost weights (any of WEIGHTS), used from the next solve on; the QP is not rebuilt
        and the warm start stays (the problem's structure is the same). ValueError if one is
        negative or not finite (nothing changes then)."""
        unknown = set(weights) - set(WEIGHTS)
        if unknown:
            raise ValueError(f"not an MPC weight: {', '.join(sorted(unknown))}")
        current = dict(zip(WEIGHTS, self.weights))
        self.weights = self._check_weights({**current, **weights})   # one assignment: a solve
        self.cfg = replace(self.cfg, **dict(zip(WEIGHTS, map(float, self.weights))))  # sees old or new

    def _unpack(self, w: np.ndarray):
        nx = 6 * (self.N + 1)
        return w[:nx].reshape(self.N + 1, 6), w[nx:].reshape(self.N, 3)

    def _limits(self, limits: Limits) -> tuple:
        """(lo, hi) of the state, the acceleration limit, the input bounds and the variable bounds
        without widening of `limits`, made once per Limits (they change only when mpc_node's
        limit parameters are set)."""
        cached = self._limit_arrays
        if cached is None or cached[0] != limits:
            acc = np.asarray(limits.acceleration, float)
            lo = np.concatenate([limits.workspace_min, -np.asarray(limits.velocity, float)])
            hi = np.concatenate([limits.workspace_max, limits.velocity]).astype(float)
            lbu, ubu = np.tile(-acc, self.N), np.tile(acc, self.N)
            cached = self._limit_arrays = (limits, lo, hi, acc, lbu, ubu,
                                           np.concatenate([np.tile(lo, self.N + 1), lbu]),
                                           np.concatenate([np.tile(hi, self.N + 1), ubu]))
        return cached[1:]

    def _brakes_inside(self, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, acc: np.ndarray) -> bool:
        """Whether the braking trajectory from x0 stays within the limits, so that it widens no
        bound: x0 inside them, and so the end of its stop, which each axis approaches
        monotonically at speeds below |v0|; the stop is at most v0^2/(2a) + |v0| dt/2 long (the
        last step brakes partially), bounded here by v0^2/(2a) + |v0| dt. False for a state it
        cannot judge (NaN, a zero acceleration limit): the trajectory itself is made then."""
        p, v = x0[:3], x0[3:]
        if not (np.all(acc > 0) and np.all(x0 >= lo) and np.all(x0 <= hi)):
            return False
        stop = p + np.sign(v) * (v * v / (2.0 * acc) + np.abs(v) * self.cfg.dt)
        return bool(np.all(stop >= lo[:3]) and np.all(stop <= hi[:3]))

    def braking_trajectory(self, x0: np.ndarray, limits: Limits) -> np.ndarray:
        """States (N+1, 6) under full deceleration to rest (the last step brakes partially)."""
        dt = self.cfg.dt
        a = self._limits(limits)[2]
        p0, v0 = x0[:3], x0[3:]
        speed = np.maximum(np.abs(v0) - a * dt * self._steps, 0.0)     # |v_k| before step k
        u = -np.sign(v0) * np.minimum(a, speed / dt)                    # (N, 3)
        states = np.empty((self.N + 1, 6))
        states[0] = x0
        np.cumsum(u, axis=0, out=states[1:, 3:])
        states[1:, 3:] *= dt
        states[1:, 3:] += v0                                            # v_1 .. v_N
        steps = dt * states[:-1, 3:] + 0.5 * dt * dt * u                # p_{k+1} - p_k
        np.cumsum(steps, axis=0, out=states[1:, :3])
        states[1:, :3] += p0
        return states

    def bounds(self, x0: np.ndarray, limits: Limits):
        """Variable bounds for this tick: limits, widened to contain the braking trajectory
        (which widens nothing when it stays inside them: the limits as they are, and x_0's)."""
        lo, hi, acc, _, _, lbx, ubx = self._limits(limits)
        if self._brakes_inside(x0, lo, hi, acc):
            lbx, ubx = lbx.copy(), ubx.copy()
            np.minimum(lo, x0, out=lbx[:6])
            np.maximum(hi, x0, out=ubx[:6])
            return lbx, ubx, False
        return self.widened_bounds(x0, limits)

    def widened_bounds(self, x0: np.ndarray, limits: Limits):
        """bounds(), with the braking trajectory made whether or not it widens any."""
        lo, hi, _, lbu, ubu, _, _ = self._limits(limits)
        brake = self.braking_trajectory(x0, limits)
        x_lo = np.minimum(lo, brake)
        x_hi = np.maximum(hi, brake)
        x_lo[0], x_hi[0] = np.minimum(lo, x0), np.maximum(hi, x0)   # x_0 is the measured state
        lbx = np.concatenate([x_lo.ravel(), lbu])
        ubx = np.concatenate([x_hi.ravel(), ubu])
        widened = bool((x_lo[1:] < lo).any() or (x_hi[1:] > hi).any())
        return lbx, ubx, widened

    def _call_buffer(self):
        """(FunctionBuffer, evaluate, inputs, outputs) of self.solver: the QP is called on numpy
        arrays it reads and writes in place (name -> array, the solver's inputs and outputs),
        instead of a keyword call that makes CasADi DMs of its ~6,400 input numbers and of its
        ~3,900 outputs on every tick (0.3-0.4 ms of a 0.8 ms solve). Made again if self.solver
        was replaced."""
        if self._buffer is None or self._buffer[0] is not self.solver:
            solver = self.solver
            inputs = {name: np.zeros(solver.nnz_in(name)) for name in solver.name_in()}
            outputs = {name: np.zeros(solver.nnz_out(name)) for name in solver.name_out()}
            inputs["lbg"][:] = inputs["ubg"][:] = self._lbg
            buffer, evaluate = solver.buffer()
            for k, name in enumerate(solver.name_in()):
                buffer.set_arg(k, memoryview(inputs[name]))
            for k, name in enumerate(solver.name_out()):
                buffer.set_res(k, memoryview(outputs[name]))
            self._buffer = (solver, buffer, evaluate, inputs, outputs)
            self._warm = False
        return self._buffer[1:]

    def solve(self, x0, p_ref, v_ref, a_ref, u_prev, limits: Limits) -> MPCSolution:
        """x0 (6,), p_ref/v_ref (N+1, 3) at t + k dt, a_ref (N, 3), u_prev (3,)."""
        buffer, evaluate, inputs, outputs = self._call_buffer()
        x0 = np.asarray(x0, float)
        np.concatenate([x0, np.asarray(p_ref, float).ravel(), np.asarray(v_ref, float).ravel(),
                        np.asarray(a_ref, float).ravel(), np.asarray(u_prev, float), self.weights],
                       out=inputs["p"])
        lbx, ubx, widened = self.bounds(x0, limits)
        start = time.perf_counter()
        if self._inactive is not None:
            inside = self._inactive.solve(inputs["p"], self.weights, lbx, ubx)
            if inside is not None:
                return self._inside_bounds(*inside, time.perf_counter() - start, widened)
        inputs["lbx"][:], inputs["ubx"][:] = lbx, ubx
        if not self._warm:                 # a cold start: what the call's defaults would be
            for name in ("x0", "lam_x0", "lam_g0"):
                inputs[name][:] = 0.0
        captured = io.StringIO()
        try:
            with contextlib.redirect_stderr(captured):    # a failed call prints all of the QP
                evaluate()
        except RuntimeError:
            if str(buffer.stats().get("return_status", "")) != "interrupted":
                sys.stderr.write(captured.getvalue())
                raise
            return self._interrupted(x0, time.perf_counter() - start, widened)
        elapsed = time.perf_counter() - start
        if captured.getvalue():
            sys.stderr.write(captured.getvalue())
        stats = buffer.stats()
        if str(stats.get("return_status", "")) == "interrupted":
            return self._interrupted(x0, elapsed, widened)
        w = outputs["x"].copy()
        X, U = self._unpack(w)
        ok = bool(stats.get("success", False)) and np.all(np.isfinite(w))
        if ok:
            inputs["x0"][:] = self._shift(w)
            inputs["lam_x0"][:], inputs["lam_g0"][:] = outputs["lam_x"], outputs["lam_g"]
        self._warm = bool(ok)
        return MPCSolution(U, X, str(stats.get("return_status", "unknown")), ok,
                           int(stats.get("iter_count", -1)), elapsed, widened)

    def _inside_bounds(self, w: np.ndarray, lam_g: np.ndarray, elapsed: float, widened: bool) -> MPCSolution:
        """The optimum with no bound active (_EqualityConstrainedQP): the tick's solution, and
        the next conic solve's warm start as after a solve of its own (no bound multipliers)."""
        _, _, inputs, _ = self._call_buffer()
        inputs["x0"][:] = self._shift(w)
        inputs["lam_x0"][:] = 0.0
        inputs["lam_g0"][:] = lam_g
        self._warm = True
        X, U = self._unpack(w)
        return MPCSolution(U, X, SOLVED_INSIDE_BOUNDS, True, 0, elapsed, widened)

    def _interrupted(self, x0: np.ndarray, elapsed: float, widened: bool) -> MPCSolution:
        """OSQP took a Ctrl-C meant for the process: hand it on (see the module docstring)."""
        self._warm = False
        signal.raise_signal(signal.SIGINT)
        return MPCSolution(np.zeros((self.N, 3)), np.tile(x0, (self.N + 1, 1)), "interrupted", False, -1,
                           elapsed, widened)

    def _shift(self, w: np.ndarray) -> np.ndarray:
        """The previous solution moved one step forward in time, as the next warm start."""
        X, U = self._unpack(w)
        return np.concatenate([np.vstack([X[1:], X[-1:]]).ravel(), np.vstack([U[1:], U[-1:]]).ravel()])

    def reset(self):
        self._warm = False
