"""python -m mpc_tracker.bench: QP solve time per MPC tick, and the conic solvers compared.

Closed loop on the discretised model: the reference is a 0.5 m circle at 0.3 rad/s plus a
vertical sine, 2,000 ticks (40 s) for the chosen solver; the alternatives run fewer ticks when
they are slow. Times are wall time of a tick's solve, warm-started every tick: the optimum with
no bound active when it is one (`inside` counts those ticks), else the CasADi conic call. The
chosen solver runs twice, with and without that shortcut (`conic only`), in the same process.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from .mpc import SOLVED_INSIDE_BOUNDS, DoubleIntegratorMPC, Limits, MPCConfig

ALTERNATIVES = ("qpoases", "daqp", "proxqp", "highs", "qrqp")


def reference(t):
    r, w = 0.5, 0.3
    p = np.c_[r * np.cos(w * t) - r, r * np.sin(w * t), 0.8 + 0.2 * np.sin(0.5 * t)]
    v = np.c_[-r * w * np.sin(w * t), r * w * np.cos(w * t), 0.1 * np.cos(0.5 * t)]
    a = np.c_[-r * w * w * np.cos(w * t), -r * w * w * np.sin(w * t), -0.05 * np.sin(0.5 * t)]
    return p, v, a


def run(solver: str, ticks: int, budget_s: float, inside_first: bool = True):
    t0 = time.perf_counter()
    mpc = DoubleIntegratorMPC(MPCConfig(solver=solver, bounds_inactive_first=inside_first))
    build = time.perf_counter() - t0
    N, dt, limits = mpc.N, mpc.cfg.dt, Limits()
    x, u_prev = np.array([0.0, 0.0, 0.8, 0.0, 0.15, 0.1]), np.zeros(3)
    times, errors, failures, inside = [], [], 0, 0
    start = time.perf_counter()
    for k in range(ticks):
        p, v, a = reference(k * dt + dt * np.arange(N + 1))
        sol = mpc.solve(x, p, v, a[:N], u_prev, limits)
        times.append(sol.solve_time)
        failures += not sol.success
        inside += sol.status == SOLVED_INSIDE_BOUNDS
        u = sol.u[0] if sol.success else u_prev
        x = np.concatenate([x[:3] + dt * x[3:] + 0.5 * dt * dt * u, x[3:] + dt * u])
        u_prev = u
        errors.append(np.linalg.norm(x[:3] - p[1, :]))
        if time.perf_counter() - start > budget_s:
            break
    t = np.array(times) * 1e3
    name = solver if inside_first else f"{solver}, conic only"
    return {"solver": name, "inside": inside, "ticks": len(t), "build_s": build, "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)), "p99_ms": float(np.percentile(t, 99)),
            "max_ms": float(t.max()), "failures": failures,
            "rms_error_mm": float(np.sqrt(np.mean(np.square(errors[50:]))) * 1e3)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--solvers", nargs="*", default=["osqp", *ALTERNATIVES])
    ap.add_argument("--budget", type=float, default=20.0, help="wall seconds per alternative solver")
    args = ap.parse_args(argv)
    print(f"MPC: 3D double integrator, N = 100 x 20 ms, {args.ticks} ticks for osqp "
          f"(alternatives: at most {args.budget:g} s each)\n")
    print(f"{'solver':18s} {'ticks':>6s} {'inside':>6s} {'build s':>7s} {'median':>8s} {'p95':>8s} "
          f"{'p99':>8s} {'max':>8s} {'fail':>5s} {'rms err':>8s}")
    runs = [(solver, True) for solver in args.solvers]
    if "osqp" in args.solvers:
        runs.insert(args.solvers.index("osqp") + 1, ("osqp", False))
    for solver, inside_first in runs:
        budget = 1e9 if solver == "osqp" else args.budget
        r = run(solver, args.ticks, budget, inside_first)
        print(f"{r['solver']:18s} {r['ticks']:6d} {r['inside']:6d} {r['build_s']:7.2f} {r['median_ms']:6.3f}ms "
              f"{r['p95_ms']:6.3f}ms {r['p99_ms']:6.3f}ms {r['max_ms']:6.2f}ms {r['failures']:5d} "
              f"{r['rms_error_mm']:6.3f}mm")
    print("\n20 ms period: every osqp tick must stay below it (see max).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
