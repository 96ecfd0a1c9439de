"""stl-bench: the thesis's benchmark tables (5.1 rest-to-rest, 5.2 Catmull-Rom), re-measured.

    stl-bench                                   # every scenario, both splines, both modes
    stl-bench --scenario timed_delivery --spline catmull_rom --mode robust
    stl-bench --mission my_mission.yaml --N 9   # any mission file, the same way
    stl-bench --suite stlpy                     # the public stlpy benchmark scenarios
    stl-bench --random 200 --seed 0 --family multitarget   # seeded random missions
    stl-bench --suite stlpy --peer stlpy        # side by side with stlpy's smooth solver
    stl-bench --stlpy-multitarget 200 --peer stlpy   # stlpy's own random missions, seeds 0..199
    stl-bench --json results.json

Every row's "ok" is the exact monitor's verdict on the planned spline (robustness > 0), never
the solver's status, which is reported beside it.

Solve times are cold starts from the planner's own initial guess, the wall time of each
`solve` call (first stage, IPOPT, the exact monitor's checks, any fallback NLP built on demand),
median and p95 over --repeats solves; building the planner's own NLP and its refiner's (once
per mission) is reported separately. Two extra studies follow the table: warm re-solves after
moving the start 5 cm, and solve time against the horizon T with N fixed.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ros_common.interrupts import EXIT_INTERRUPTED, sigint_held, take_held_sigint

from . import stlpy_missions
from .boundary import whole_number_argument
from .mission import MissionError, load_mission, missions_dir
from .planner import MODES, SPLINE_KINDS, SplinePlanner, options_for
from .random_missions import ALL_FAMILIES, FAMILIES, generate_batch, seed_argument
from .timing import TIMINGS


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
STLPY_SCENARIOS = ["stlpy_reach_avoid", "stlpy_either_or", "stlpy_either_or_25", "stlpy_narrow_passage",
                   "stlpy_door_puzzle", "stlpy_door_puzzle_30", "stlpy_random_multitarget",
                   "stlpy_stepping_stones"]
SUITES = {"thesis": SCENARIOS, "stlpy": STLPY_SCENARIOS}


def _interruption_point() -> None:
    """Between two solves: a Ctrl-C held by the stl-bench executable (ros_common.interrupts)
    ends the run here. Not held, IPOPT's and SNOPT's own SIGINT handlers took it during a solve,
    the next oracle or fallback solved the mission, and the benchmark ran on to its end."""
    if sigint_held() and take_held_sigint():
        raise KeyboardInterrupt


def _stats(times: list[float]) -> tuple[float, float]:
    return float(np.median(times)), float(np.percentile(times, 95))


def timed_solve(planner: SplinePlanner, **request) -> tuple:
    """(planner.solve(**request), its wall time): what a caller waits for, first stage, IPOPT,
    the exact monitor's checks and any fallback NLP built on demand, less what the solve added to
    planner.build_time (the refiner's build, once per mission, reported with the NLP's); not the
    plan's own guess_time + solve_time, which leave the checks out (4-10 % of the call on the
    stlpy and thesis scenarios)."""
    built_before = planner.build_time
    start = time.perf_counter()
    plan = planner.solve(**request)
    return plan, time.perf_counter() - start - (planner.build_time - built_before)


def bench_row(mission, scenario: str, spline: str, mode: str, N: int | None, repeats: int,
              timing: str | None = None, refine: bool = True) -> dict:
    """Build once, solve `repeats` times cold; the record of the last solve. N None: automatic.
    refine: PlannerOptions.refine (free-timing plans refined with free tangents)."""
    planner = SplinePlanner(mission, options_for(mission, spline=spline, mode=mode, N=N, timing=timing,
                                                 refine=refine))
    times, plan = [], None
    for _ in range(repeats):
        plan, wall = timed_solve(planner)
        _interruption_point()
        times.append(wall)
    med, p95 = _stats(times)
    # N: the returned plan's control points (a fallback may have more than `planner`); a refused
    # mission's plan is its start alone, and reports the N it would have been planned with
    n_points = len(plan.control_points) if len(plan.control_points) > 1 else planner.N
    return {
        "scenario": scenario, "T": mission.horizon, "N": n_points, "spline": spline, "mode": mode,
        "timing": plan.timing if spline == "catmull_rom" else "rest_to_rest", "refined": plan.refined,
        "status": plan.status, "solver_status": plan.solver_status, "iterations": plan.iterations,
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
        print(f"{r['scenario'][:24]:24s} {r['T']:4g} {r['spline']:12s} {r['mode']:7s} {r['N']:3d} "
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
        # (not refined: a refined plan is of another NLP, and would not warm-start this one)
        planner = SplinePlanner(mission, options_for(mission, spline=spline, N=N, refine=False))
        base = planner.solve()
        times, its, rhos, cold = [], [], [], 0
        for _ in range(repeats):
            for d2 in directions:
                step = np.zeros(mission.dim)
                step[:2] = 0.05 * d2
                start = np.clip(mission.start + step, mission.workspace.lo, mission.workspace.hi)
                plan, wall = timed_solve(planner, start=start, warm=base)
                _interruption_point()
                times.append(wall)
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


def _verdict(row: dict) -> bool:
    """A plan is satisfied only if it is feasible (within the limits and safety constraints)
    and the exact monitor finds robustness > 0: the planner's status "ok"."""
    return row["status"] == "ok"


def batch_entries(args) -> tuple[list, str]:
    """The (family, seed, mission) of --random's or --stlpy-multitarget's batch, and its heading."""
    if args.random is not None:
        missions = generate_batch(args.random, args.seed, tuple(args.family or FAMILIES))
        return ([(rm.family, rm.seed, rm.mission) for rm in missions],
                f"Random missions (seed {args.seed}, {args.random} missions")
    last = args.seed + args.stlpy_multitarget - 1
    return ([(stlpy_missions.FAMILY, seed, mission)
             for seed, mission in stlpy_missions.random_multitargets(args.stlpy_multitarget, args.seed)],
            f"stlpy's RandomMultitarget (seeds {args.seed}..{last}, drawn as stlpy draws them; no feasibility witness")


def _solves(repeats: int) -> str:
    return "one solve each" if repeats == 1 else f"the median of {repeats} solves each"


def cold_study(entries, heading: str, spline: str, mode: str, timing: str, N, out=None,
               refine: bool = True, repeats: int = 1) -> list[dict]:
    """Cold plans of each (family, seed, mission) of `entries` (`repeats` solves, their median
    timed): per family the satisfied rate (exact rho > 0), median and p95 solve time (the wall
    time of the solve call), and every failure's status (a refusal says why)."""
    out = out or sys.stdout
    # the heading first: a long batch says what it is solving before it is done
    print(f"\n{heading}; {spline}, {mode}, timing {timing or 'the hint, else free'}, cold, {_solves(repeats)}):",
          file=out, flush=True)
    rows = []
    for family, seed, mission in entries:
        row = bench_row(mission, f"{family}:{seed}", spline, mode, N, repeats, timing, refine)
        row.update(seed=seed, family=family)
        rows.append(row)
    print(f"  {'family':18s} {'missions':>8s} {'satisfied':>10s} {'median ms':>10s} {'p95 ms':>8s} "
          f"{'max ms':>8s}", file=out)
    for family in dict.fromkeys(r["family"] for r in rows):
        mine = [r for r in rows if r["family"] == family]
        times = [r["solve_time_median_s"] * 1e3 for r in mine]
        ok = sum(_verdict(r) for r in mine)
        print(f"  {family:18s} {len(mine):8d} {ok:5d} ({100 * ok / len(mine):3.0f}%) {np.median(times):10.1f} "
              f"{np.percentile(times, 95):8.1f} {max(times):8.1f}", file=out)
    failures = [r for r in rows if not _verdict(r)]
    for r in failures:
        print(f"  failed {r['scenario']:24s} N={r['N']:2d} status {r['status'][:60]} "
              f"(IPOPT {r['solver_status']}), rho {r['robustness']:.3f}", file=out)
    return rows


def peer_study(missions: list, spline: str, timing: str, N, peer: str, out=None,
               refine: bool = True, repeats: int = 1) -> list[dict]:
    """Ours and a peer on the same missions in one run: satisfied, exact robustness (both judged
    by our monitor), solve time (each side's median over `repeats` solves) and the ratio. The
    peer must be installed (`main` checks peers.peer_available before any solve;
    solve_with_stlpy raises RuntimeError otherwise)."""
    from . import peers

    out = out or sys.stdout
    print(f"\nSide by side with {peer} (ours: {spline}, robust, timing {timing or 'the hint, else free'}, cold, "
          f"{_solves(repeats)} on both sides; both trajectories judged by our exact monitor; peer also by its own):",
          file=out)
    print(f"  {'mission':26s} {'ours ok':>7s} {'rho':>7s} {'ms':>8s} | {peer + ' ok':>8s} {'rho':>7s} "
          f"{'own rho':>7s} {'ms':>8s} | {'time ratio':>10s}", file=out)
    rows = []
    for name, mission in missions:
        ours = bench_row(mission, name, spline, "robust", N, repeats, timing, refine)
        try:
            solves = [peers.solve_with_stlpy(mission) for _ in range(repeats)]   # (the same plan each time)
            theirs = replace(solves[-1], solve_time_s=float(np.median([r.solve_time_s for r in solves])))
        except ValueError as err:   # a mission the peer cannot express: its row says why
            theirs = peers.PeerResult(peer, f"not run: {err}", math.nan, math.nan, math.nan, None, None)
        _interruption_point()
        t_ours, t_peer = ours["solve_time_median_s"], theirs.solve_time_s
        row = {"scenario": name, "ours_satisfied": _verdict(ours), "ours_robustness": ours["robustness"],
               "ours_solve_time_s": t_ours, "ours_status": ours["status"],
               "peer": peer, "peer_satisfied": bool(theirs.robustness_ours > 0),
               "peer_robustness": theirs.robustness_ours, "peer_own_robustness": theirs.robustness_own,
               "peer_solve_time_s": t_peer, "peer_status": theirs.status,
               "time_ratio": t_peer / t_ours if t_ours > 0 else math.inf}
        rows.append(row)
        peer_columns = (f"{peer} {theirs.status}" if math.isnan(t_peer) else    # not run
                        f"{str(row['peer_satisfied']):>8s} {theirs.robustness_ours:7.3f} "
                        f"{theirs.robustness_own:7.3f} {t_peer * 1e3:8.1f} | {row['time_ratio']:10.1f}")
        print(f"  {name[:26]:26s} {str(row['ours_satisfied']):>7s} {ours['robustness']:7.3f} {t_ours * 1e3:8.1f} | "
              f"{peer_columns}", file=out)
    groups = {}
    for r in rows:      # random missions are named family:seed
        groups.setdefault(r["scenario"].split(":")[0] if ":" in r["scenario"] else "", []).append(r)
    by_family = set(groups) != {""}
    if by_family:
        for family, members in sorted(groups.items()):
            _peer_summary(members, peer, f"{family or 'scenarios'}:", out)
    _peer_summary(rows, peer, "all:" if by_family else "", out)
    return rows


def _peer_summary(rows: list[dict], peer: str, label: str, out) -> None:
    """One line over side-by-side rows: how many each satisfies, and over the missions both
    satisfy the ratio of total solve times, the median and the smallest ratio per mission, and
    how often our robustness is at least the peer's; then on how many we were slower."""
    ran = [r for r in rows if math.isfinite(r["peer_solve_time_s"])]
    both = [r for r in ran if r["ours_satisfied"] and r["peer_satisfied"]]
    line = (f"  {label + ' ' if label else ''}ours satisfied {sum(r['ours_satisfied'] for r in rows)}/{len(rows)}, "
            f"{peer} {sum(r['peer_satisfied'] for r in rows)}/{len(rows)}")
    if both:
        ratio = sum(r["peer_solve_time_s"] for r in both) / sum(r["ours_solve_time_s"] for r in both)
        per_mission = [r["time_ratio"] for r in both]
        at_least = sum(r["ours_robustness"] >= r["peer_robustness"] for r in both)
        line += (f"; over the {len(both)} missions both satisfy: {peer} takes {ratio:.1f}x our total solve "
                 f"time (per mission median {statistics.median(per_mission):.1f}x, fewest "
                 f"{min(per_mission):.1f}x); our robustness >= {peer}'s on {at_least}/{len(both)}")
    slower = sum(r["ours_solve_time_s"] > r["peer_solve_time_s"] for r in ran)
    line += f"; ours slower on {slower} of the {len(ran)} {peer} ran"
    print(line, file=out)


def _n_argument(text: str):
    """--N: a whole number, or 'auto' (returned as 0: no N, the planner chooses)."""
    return 0 if text == "auto" else whole_number_argument("N", 2, "a whole number or 'auto'")(text)


def main(argv=None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:        # (from _interruption_point, or Python's own handler)
        print("stl-bench: interrupted (Ctrl-C); the rows not yet printed or written are lost",
              file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv) -> int:
    ap = argparse.ArgumentParser(prog="stl-bench", description=__doc__.split("\n\n")[0])
    # (action extend: a repeated option adds to the list; `store` kept only the last one, so
    # `--family stopover --family sequenced` benchmarked the sequenced missions alone)
    ap.add_argument("--scenario", nargs="+", action="extend", choices=SCENARIOS + STLPY_SCENARIOS,
                    help="shipped scenarios (default: the suite's)")
    ap.add_argument("--suite", choices=sorted(SUITES),
                    help="thesis (Tables 5.1/5.2, default) or stlpy (public benchmark scenarios); with a "
                         "batch and --peer, its scenarios are solved side by side too, before the batch")
    ap.add_argument("--spline", nargs="+", action="extend", choices=SPLINE_KINDS,
                    help=f"default: {' '.join(SPLINE_KINDS)} (--random: one)")
    ap.add_argument("--mode", nargs="+", action="extend", choices=MODES,
                    help=f"default: {' '.join(MODES)} (--random: one)")
    ap.add_argument("--timing", choices=TIMINGS,
                    help="Catmull-Rom time stamps: free (durations are variables and the limits "
                         "constraints), centripetal (the thesis's (4.2), fixed gamma) or hermite "
                         "(free, and the tangents are variables too); default: the mission's "
                         "planner.timing hint, else free")
    ap.add_argument("--mission", type=Path, help="benchmark this mission file instead")
    ap.add_argument("--random", type=int, metavar="COUNT", help="benchmark COUNT seeded random missions")
    ap.add_argument("--stlpy-multitarget", type=whole_number_argument("--stlpy-multitarget", 1), metavar="COUNT",
                    help="benchmark stlpy's own RandomMultitarget missions, seeds --seed .. --seed + COUNT - 1, "
                         "drawn as stlpy draws them (no feasibility witness: see stl_planner/stlpy_missions.py)")
    ap.add_argument("--seed", type=seed_argument, default=0,
                    help="seed of --random, the first seed of --stlpy-multitarget (default 0)")
    ap.add_argument("--family", nargs="+", action="extend", help=f"families of --random (default: {', '.join(FAMILIES)}; "
                    f"{', '.join(sorted(set(ALL_FAMILIES) - set(FAMILIES)))} only when named)")
    ap.add_argument("--peer", choices=["stlpy"], help="solve the same missions with a peer planner "
                                                      "too (pip install '.[peers]')")
    ap.add_argument("--N", type=_n_argument, help="control points, or 'auto' for automatic N (default: "
                                                  "the thesis's for its scenarios, else the mission's "
                                                  "planner.N, else automatic)")
    ap.add_argument("--repeats", type=int, help="solves per row, each row timed by their median (default: "
                                                "5 for the tables, as the thesis's; 1 for --random, "
                                                "--stlpy-multitarget and --peer, on both sides)")
    ap.add_argument("--json", type=Path, help="write the rows as a JSON list")
    ap.add_argument("--no-studies", action="store_true", help="skip the warm-start and horizon studies")
    ap.add_argument("--no-refine", action="store_true",
                    help="return free-timing plans as they are, not refined with free tangents")
    args = ap.parse_args(argv)
    for name in ("scenario", "spline", "mode", "family"):     # each value once, in order
        if getattr(args, name):
            setattr(args, name, list(dict.fromkeys(getattr(args, name))))
    batch = "--random" if args.random is not None else "--stlpy-multitarget" if args.stlpy_multitarget else None
    if args.random is not None and args.stlpy_multitarget:
        ap.error("--random and --stlpy-multitarget are two batches: give one")
    if args.stlpy_multitarget and args.seed + args.stlpy_multitarget > stlpy_missions.SEEDS:
        ap.error(f"--stlpy-multitarget: stlpy's seeds are below {stlpy_missions.SEEDS} (2**32), got up to "
                 f"{args.seed + args.stlpy_multitarget - 1}")
    # a batch side by side may take shipped scenarios too (--suite, --scenario): one run, one
    # summary over every mission both planners satisfy
    with_scenarios = batch is not None and (args.suite is not None or args.scenario is not None)
    if with_scenarios and not args.peer:
        ap.error(f"{batch} with --suite or --scenario needs --peer (the scenarios then run side by side "
                 f"with the batch)")
    if with_scenarios and args.mission:
        ap.error(f"{batch} --peer takes shipped scenarios (--suite, --scenario), not --mission")
    args.suite = args.suite or "thesis"
    if batch:
        for name in ("spline", "mode"):     # one solve per mission: a second value would be ignored
            if len(getattr(args, name) or ()) > 1:
                ap.error(f"{batch} takes one --{name}, got {' '.join(getattr(args, name))}")
    args.spline, args.mode = args.spline or list(SPLINE_KINDS), args.mode or list(MODES)
    if args.repeats is None:
        args.repeats = 1 if batch or args.peer else 5
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.random is not None and args.random < 1:
        ap.error("--random takes a count >= 1")
    if args.family:
        unknown = [f for f in args.family if f not in ALL_FAMILIES]
        if unknown:
            ap.error(f"unknown family {unknown[0]!r}; choose from {', '.join(ALL_FAMILIES)}")
    if args.peer:   # before any solve: a run without its peer would print a table that says nothing
        from .peers import peer_available
        missing = peer_available(args.peer)
        if missing:
            print(f"stl-bench: peer {args.peer} unavailable: {missing}", file=sys.stderr)
            return 2
    rows, refine = [], not args.no_refine
    try:
        if batch:
            entries, heading = batch_entries(args)
            if args.peer:
                scenarios = ([(n, load_mission(missions_dir() / f"{n}.yaml"))
                              for n in args.scenario or SUITES[args.suite]] if with_scenarios else [])
                rows = peer_study(scenarios + [(f"{family}:{seed}", mission) for family, seed, mission in entries],
                                  args.spline[0], args.timing, args.N, args.peer, refine=refine,
                                  repeats=args.repeats)
            else:
                rows = cold_study(entries, heading, args.spline[0], args.mode[0], args.timing, args.N,
                                  refine=refine, repeats=args.repeats)
        elif args.peer:
            names = args.scenario or SUITES[args.suite]
            if args.mission:
                mission = load_mission(args.mission)
                missions = [(mission.name, mission)]
            else:
                missions = [(n, load_mission(missions_dir() / f"{n}.yaml")) for n in names]
            rows = peer_study(missions, args.spline[0], args.timing, args.N, args.peer, refine=refine,
                              repeats=args.repeats)
        elif args.mission:
            mission = load_mission(args.mission)
            for spline in args.spline:
                for mode in args.mode:
                    N = (args.N or None) if args.N is not None else mission.planner.get("N")
                    rows.append(bench_row(mission, mission.name, spline, mode, N, args.repeats, args.timing,
                                          refine))
        else:
            for spline in args.spline:
                for scenario in args.scenario or SUITES[args.suite]:
                    mission = load_mission(missions_dir() / f"{scenario}.yaml")
                    for mode in args.mode:
                        thesis = THESIS.get((scenario, spline))
                        N = (args.N or None) if args.N is not None else (thesis.N if thesis else mission.planner.get("N"))
                        rows.append(bench_row(mission, scenario, spline, mode, N, args.repeats, args.timing,
                                              refine))
    except MissionError as err:
        print(f"stl-bench: {err}", file=sys.stderr)
        return 2
    if batch or args.peer:
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
            print(f"\nwrote {len(rows)} rows to {args.json}")
        return 0
    print(f"stl-bench: solve times are the wall time of cold solves from the planner's own guess, "
          f"{args.repeats} per row; thesis figures from Tables 5.1/5.2 (i7-10750H laptop)\n")
    print_table(rows)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
        print(f"\nwrote {len(rows)} rows to {args.json}")
    if not args.mission and args.suite == "thesis" and not args.no_studies and "catmull_rom" in args.spline:
        warm_study([s for s in ("many_target_50", "timed_delivery", "two_target_25")
                    if args.scenario is None or s in args.scenario], "catmull_rom", args.repeats)
        if args.scenario is None or any(s.startswith("many_target") for s in args.scenario):
            horizon_study("catmull_rom", args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
