"""stl-bench: the thesis's benchmark tables (5.1 rest-to-rest, 5.2 Catmull-Rom), re-measured.

    stl-bench                                   # every scenario, both splines, both modes
    stl-bench --scenario timed_delivery --spline catmull_rom --mode robust
    stl-bench --mission my_mission.yaml --N 9   # any mission file, the same way
    stl-bench --json results.json

Solve times are cold starts from the planner's own initial guess (guess construction + IPOPT,
not the exact-robustness check), median and p95 over --repeats solves; building the NLP is
reported separately. Two extra studies follow the table: warm re-solves after moving the start
5 cm, and solve time against the horizon T with N fixed.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .mission import MissionError, load_mission, missions_dir
from .planner import MODES, SPLINE_KINDS, SplinePlanner, options_for


@dataclass(frozen=True)
class ThesisRow:
    """One row of Table 5.1 / 5.2 (None where the thesis prints '-')."""
    N: int
    smooth: float | None
    rho: float | None
    relaxed: float | None
    solve_boolean_s: float | None
    solve_robust_s: float | None


# (scenario, spline) -> thesis figures; mission files are config/missions/<scenario>.yaml
THESIS = {
    ("two_target_25", "rest_to_rest"): ThesisRow(6, 0.028, 0.124, 0.300, 0.21, 0.43),
    ("two_target_50", "rest_to_rest"): ThesisRow(6, 0.028, 0.126, 0.284, 0.23, 0.48),
    ("many_target_25", "rest_to_rest"): ThesisRow(9, None, None, None, None, None),
    ("many_target_50", "rest_to_rest"): ThesisRow(9, 0.210, 0.250, 0.250, 0.74, 0.71),
    ("timed_delivery", "rest_to_rest"): ThesisRow(10, 0.206, 0.230, 0.230, 0.78, 1.07),
    ("persistent_surveillance", "rest_to_rest"): ThesisRow(10, 0.222, 0.250, None, 1.01, 1.36),
    ("two_target_25", "catmull_rom"): ThesisRow(7, 0.089, 0.213, 0.213, 3.75, 4.85),
    ("two_target_50", "catmull_rom"): ThesisRow(7, 0.052, 0.206, 0.206, 4.30, 2.20),
    ("many_target_25", "catmull_rom"): ThesisRow(9, 0.190, 0.250, 0.250, 2.02, 1.62),
    ("many_target_50", "catmull_rom"): ThesisRow(9, 0.190, 0.250, 0.250, 1.09, 1.97),
    ("timed_delivery", "catmull_rom"): ThesisRow(8, 0.200, 0.223, 0.223, 2.17, 1.24),
    ("persistent_surveillance", "catmull_rom"): ThesisRow(10, 0.190, 0.235, None, None, 8.44),
}
SCENARIOS = list(dict.fromkeys(s for s, _ in THESIS))


def _stats(times: list[float]) -> tuple[float, float]:
    return float(np.median(times)), float(np.percentile(times, 95))


def bench_row(mission, scenario: str, spline: str, mode: str, N: int, repeats: int) -> dict:
    """Build once, solve `repeats` times cold; the record of the last solve."""
    planner = SplinePlanner(mission, options_for(mission, spline=spline, mode=mode, N=N))
    times, plan = [], None
    for _ in range(repeats):
        plan = planner.solve()
        times.append(plan.guess_time + plan.solve_time)
    med, p95 = _stats(times)
    return {
        "scenario": scenario, "T": mission.horizon, "N": N, "spline": spline, "mode": mode,
        "status": plan.status, "iterations": plan.iterations,
        "smooth_robustness": plan.smooth_robustness, "robustness": plan.robustness,
        "relaxed_robustness": plan.relaxed_robustness,
        "solve_time_median_s": med, "solve_time_p95_s": p95, "build_time_s": planner.build_time,
        "control_points": plan.control_points.tolist(), "times": plan.times.tolist(),
        "gamma": plan.gamma, "k": plan.k,
    }


def _fmt(x, spec=".3f") -> str:
    return "-" if x is None else format(x, spec)


def print_table(rows: list[dict], out=None):
    out = out or sys.stdout
    head = (f"{'scenario':24s} {'T':>4s} {'spline':12s} {'mode':7s} {'N':>3s} {'status':14s} {'it':>4s} "
            f"{'rho~':>6s} {'rho':>6s} {'rho*':>6s} {'med ms':>8s} {'p95 ms':>8s} {'build s':>7s} | "
            f"thesis: {'N':>2s} {'rho~':>6s} {'rho':>6s} {'rho*':>6s} {'sol s':>6s}")
    print(head, file=out)
    print("-" * len(head), file=out)
    for r in rows:
        th = THESIS.get((r["scenario"], r["spline"]))
        th_sol = None if th is None else (th.solve_robust_s if r["mode"] == "robust" else th.solve_boolean_s)
        print(f"{r['scenario']:24s} {r['T']:4g} {r['spline']:12s} {r['mode']:7s} {r['N']:3d} "
              f"{r['status'][:14]:14s} {r['iterations']:4d} {_fmt(r['smooth_robustness']):>6s} "
              f"{_fmt(r['robustness']):>6s} {_fmt(r['relaxed_robustness']):>6s} "
              f"{r['solve_time_median_s'] * 1e3:8.2f} {r['solve_time_p95_s'] * 1e3:8.2f} "
              f"{r['build_time_s']:7.2f} | "
              + ("" if th is None else f"        {th.N:2d} {_fmt(th.smooth):>6s} {_fmt(th.rho):>6s} "
                 f"{_fmt(th.relaxed):>6s} {_fmt(th_sol, '.2f'):>6s}"), file=out)


def warm_study(scenarios, spline: str, repeats: int, out=None):
    """Re-solve warm from the previous solution after moving the start by 5 cm."""
    out = out or sys.stdout
    print(f"\nWarm re-solve after moving the start 5 cm ({spline}, robust; median/p95 over "
          f"{4 * repeats} moves):", file=out)
    directions = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], float)
    for scenario in scenarios:
        mission = load_mission(missions_dir() / f"{scenario}.yaml")
        N = THESIS[(scenario, spline)].N
        planner = SplinePlanner(mission, options_for(mission, spline=spline, N=N))
        base = planner.solve()
        times, its, rhos, cold = [], [], [], 0
        for _ in range(repeats):
            for d2 in directions:
                step = np.zeros(mission.dim)
                step[:2] = 0.05 * d2
                start = np.clip(mission.start + step, mission.workspace.lo, mission.workspace.hi)
                plan = planner.solve(start=start, warm=base)
                times.append(plan.solve_time)
                its.append(plan.iterations)
                rhos.append(plan.robustness)
                cold += int(not plan.warm_started)   # the warm solve failed; a cold one followed
        med, p95 = _stats(times)
        print(f"  {scenario:24s} median {med * 1e3:6.2f} ms  p95 {p95 * 1e3:6.2f} ms  "
              f"iterations median {int(np.median(its))}  min rho {min(rhos):.3f}  "
              f"fell back to cold {cold}/{len(times)}", file=out)


def horizon_study(spline: str, repeats: int, out=None):
    """Solve time must not grow with T (N fixed): many_target at T = 25, 50, 100, 200."""
    out = out or sys.stdout
    print(f"\nSolve time against the horizon (many_target, {spline}, robust, N fixed):", file=out)
    for T in (25, 50, 100, 200):
        mission = load_mission(missions_dir() / f"many_target_{T}.yaml")
        row = bench_row(mission, f"many_target_{T}", spline, "robust", THESIS[("many_target_50", spline)].N, repeats)
        print(f"  T = {T:3d}  N = {row['N']}  median {row['solve_time_median_s'] * 1e3:6.2f} ms  "
              f"p95 {row['solve_time_p95_s'] * 1e3:6.2f} ms  rho {row['robustness']:.3f}  "
              f"status {row['status']}", file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", nargs="+", choices=SCENARIOS, help="thesis scenarios (default: all)")
    ap.add_argument("--spline", nargs="+", choices=SPLINE_KINDS, default=list(SPLINE_KINDS))
    ap.add_argument("--mode", nargs="+", choices=MODES, default=list(MODES))
    ap.add_argument("--mission", type=Path, help="benchmark this mission file instead")
    ap.add_argument("--N", type=int, help="control points (default: the thesis's, or the "
                                          "mission's planner.N, or 8)")
    ap.add_argument("--repeats", type=int, default=5, help="solves per row (>= 5 for the tables)")
    ap.add_argument("--json", type=Path, help="write the rows as a JSON list")
    ap.add_argument("--no-studies", action="store_true", help="skip the warm-start and horizon studies")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    rows = []
    try:
        if args.mission:
            mission = load_mission(args.mission)
            for spline in args.spline:
                for mode in args.mode:
                    N = args.N or int(mission.planner.get("N", 8))
                    rows.append(bench_row(mission, mission.name, spline, mode, N, args.repeats))
        else:
            for spline in args.spline:
                for scenario in args.scenario or SCENARIOS:
                    mission = load_mission(missions_dir() / f"{scenario}.yaml")
                    for mode in args.mode:
                        N = args.N or THESIS[(scenario, spline)].N
                        rows.append(bench_row(mission, scenario, spline, mode, N, args.repeats))
    except MissionError as err:
        print(f"stl-bench: {err}", file=sys.stderr)
        return 2
    print(f"stl-bench: solve times are cold starts from the planner's own guess, {args.repeats} "
          f"solves per row; thesis figures from Tables 5.1/5.2 (i7-10750H laptop)\n")
    print_table(rows)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
        print(f"\nwrote {len(rows)} rows to {args.json}")
    if not args.mission and not args.no_studies and "catmull_rom" in args.spline:
        warm_study([s for s in ("many_target_50", "timed_delivery", "two_target_25")
                    if args.scenario is None or s in args.scenario], "catmull_rom", args.repeats)
        if args.scenario is None or any(s.startswith("many_target") for s in args.scenario):
            horizon_study("catmull_rom", args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
