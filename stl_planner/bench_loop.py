"""python -m stl_planner.bench_loop: how much faster than real time the whole loop flies.

    python -m stl_planner.bench_loop                          # many_target_2d, 3 runs
    python -m stl_planner.bench_loop many_target_3d two_target_25 --repeat 5 --json bench.json
    python -m stl_planner.bench_loop --fleet config/fleets/three_many_target.yaml
    python -m stl_planner.bench_loop --executor single        # stl-mission --executor single
    python -m stl_planner.bench_loop timed_delivery --copies 3 --repeat 1 --against /tmp/old

For each mission (and each `--fleet FILE`), `--repeat` times: `stl-mission MISSION --lockstep
--bag ... --report ...` (`stl-mission --fleet FILE ...`) in a process of its own (simulators,
MPCs, planners and recorder, as a user runs it), then `stl-analyze` of its bag in another.
Printed per mission (and fleet): the loop's real-time factor (simulated time flown / wall time
of the flight, from the report: recording included, start-up and discovery not), median and p95
(the slow end: the 5th percentile of the factor), the process's whole wall time and CPU time
(start-up and report included, with its children's: a fleet's vehicle processes), the bag's size
and stl-analyze's wall time (median, p95), for a fleet also the smallest distance between two
vehicles over the runs; and once, the simulator core alone beside it
(crazyflie_sim.bench.core_rtf: rigid body + onboard PID, no ROS). `--copies N` flies each mission
as a fleet of N copies (`stl-mission MISSION --fleet N`, starts spread) and prints its least
robust vehicle; `--against TREE` flies every run from that checkout of another commit too
(`git worktree add /tmp/old COMMIT`), alternating run for run, so that both see the same machine.
The figures are this machine's at the time (`uptime`'s load is printed with them); nothing
asserts on them.

    python -m stl_planner.bench_loop many_target_2d many_target_3d --spacing 0.02 0.1 0.2 0.5

instead sends each mission's first plan with points every S seconds and prints how far what the
MPC reads of it (cubic Hermite between the points) is from the plan, and a linear reading.

    python -m stl_planner.bench_loop --analyze runs/mt2d --repeat 7 [--against /tmp/old]

instead times stl-analyze of the given bags (median, p95 and every run), with `--against` that
checkout's stl-analyze alternating run for run.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crazyflie_sim.bench import core_rtf


def _domain() -> int:
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return 1 + (base + os.getpid()) % 100


def _env(tree: Path | None = None) -> dict:
    """The environment of a flight or an analysis: a domain of its own; with `tree` (another
    checkout), its stl_planner first on the path."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(_domain()))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def fly_once(mission: str | None, workdir: Path, extra=(), fleet: str | None = None,
             copies: int | None = None, tree: Path | None = None) -> dict:
    """One lockstep flight of `mission` (of `copies` of it, stl-mission MISSION --fleet COPIES;
    or of the fleet file `fleet`) and one stl-analyze of its bag (processes of their own); with
    `tree`, that checkout's stl-mission, started in it."""
    bag, report, figures = workdir / "bag", workdir / "report.json", workdir / "analysis"

    def here(name: str) -> str:       # (a file of this tree's, for a run started in another)
        return str(Path(name).resolve()) if tree is not None and Path(name).is_file() else name

    if fleet is not None:
        what = ["--fleet", here(fleet)]
    else:
        what = [here(mission), *(("--fleet", str(copies)) if copies else ())]
    start, cpu_before = time.perf_counter(), _children_cpu_s()
    run = subprocess.run([sys.executable, "-m", "stl_planner.executables", "stl-mission", *what, "--lockstep",
                          "--bag", str(bag), "--report", str(report), *extra], env=_env(tree), cwd=tree,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=False)
    process_wall, process_cpu = time.perf_counter() - start, _children_cpu_s() - cpu_before
    if not report.is_file():
        tail = run.stderr.strip().splitlines()[-1:] or [f"exit status {run.returncode}"]
        raise RuntimeError(f"stl-mission {' '.join(what)} gave no report: {tail[0]}")
    r = json.loads(report.read_text())
    analyze_wall = analyze_once(bag, figures)
    vehicles = r.get("vehicles") or []
    return {"verdict": r["verdict"], "flight_time_s": r["flight_time_s"], "wall_time_s": r["wall_time_s"],
            "real_time_factor": r["real_time_factor"], "process_wall_s": process_wall,
            "process_cpu_s": process_cpu,
            "analyze_wall_s": analyze_wall, "bag_bytes": _size(bag), "replans": r["replans"],
            "dropped_replans": r.get("dropped_replans"),
            "mpc_solve_time_median_s": r["mpc_solve_time_median_s"], "min_separation_m": r.get("min_separation_m"),
            "least_robustness": min((v["robustness"] for v in vehicles if v.get("robustness") is not None),
                                    default=r.get("robustness"))}


def _children_cpu_s() -> float:
    """User + system CPU seconds of every child process waited for so far, with the children
    they waited for (a fleet's vehicle processes are stl-mission's)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def analyze_once(bag: Path, figures: Path, tree: Path | None = None) -> float:
    """The wall time of one `stl-analyze BAG` in a process of its own (with `tree`: that
    checkout's stl_planner, on this interpreter)."""
    env = _env(tree)
    start = time.perf_counter()
    analysis = subprocess.run([sys.executable, "-m", "stl_planner.analyze", str(bag), "--out", str(figures)],
                              env=env, cwd=tree or None, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, check=False)
    wall = time.perf_counter() - start
    if analysis.returncode != 0:
        tail = analysis.stderr.strip().splitlines()[-1:] or [f"exit status {analysis.returncode}"]
        raise RuntimeError(f"stl-analyze {bag} failed: {tail[0]}")
    return wall


def _trees(against: Path | None) -> dict:
    """label -> checkout (None: this one) of the trees a benchmark alternates, this one first."""
    return {"this tree": None} | ({f"{against}": Path(against)} if against else {})


def analyze_bench(bags, repeat: int, against: Path | None = None, out=None) -> dict:
    """stl-analyze of each bag `repeat` times, a process each; with `against` (another checkout
    of this repository, e.g. a git worktree of an older commit) that tree's too, run for run
    alternating with this one's, so that both see the same machine."""
    out = out or sys.stdout
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    trees = _trees(against)
    print(f"bench_loop: stl-analyze {repeat} time(s) per bag{' and tree' if against else ''} on "
          f"{os.cpu_count()} cores, load average {load:.2f} at the start", file=out)
    results = {"load_average": load, "cores": os.cpu_count(), "bags": {}}
    for bag in (Path(b).resolve() for b in bags):     # the other tree's runs start in that tree
        walls = {label: [] for label in trees}
        with tempfile.TemporaryDirectory(prefix="bench_analyze_") as figures:
            for _ in range(repeat):
                for label, tree in trees.items():
                    walls[label].append(analyze_once(bag, Path(figures), tree))
        for label, values in walls.items():
            med, p95 = _med_p95(values)
            print(f"{bag} ({_size(bag) / 1e6:.1f} MB), {label}: stl-analyze median {med:.2f} s, p95 {p95:.2f} s "
                  f"(runs {' '.join(f'{v:.2f}' for v in values)})", file=out, flush=True)
        results["bags"][str(bag)] = walls
    return results


def reference_errors(mission: str, spacings, spline: str = "catmull_rom", out=None) -> list[dict]:
    """What the MPC reads of the first plan of `mission` sent at each point spacing, against the
    plan itself, sampled at the MPC's 20 ms: the largest position and velocity error of its cubic
    Hermite interpolation, and of a linear one (a consumer that does not use the tangents)."""
    from mpc_tracker.reference import Reference, reference_from_cdr
    from ros_common.stamps import to_time

    from .mission import load_mission, resolve_mission
    from .online import OnlineReplanner
    from .planner import options_for
    from rclpy.serialization import serialize_message

    from .ros_messages import lift, reference_msg

    out = out or sys.stdout
    m = load_mission(resolve_mission(mission))
    online = OnlineReplanner(m, options_for(m, spline=spline, max_wall_time_s=10.0), 10.0)
    plan = online.replan(0.0, np.asarray(m.start, float)).plan
    if plan is None:
        raise RuntimeError(f"{mission}: no first plan")
    t = np.arange(0.0, plan.times[-1] + 1.0, 0.02)
    P, V, _ = plan.make_spline().evaluate(t)
    if P.shape[1] == 2:
        P, V = lift(P, 0.5), np.hstack([V, np.zeros((len(t), 1))])
    rows = []
    for h in spacings:
        raw = serialize_message(reference_msg(plan, 0.0, to_time(0.0), "world", 0.5, h))
        ref = reference_from_cdr(raw)
        p, v, _ = ref.sample(t)
        linear = Reference(ref.stamp, ref.offsets, ref.positions, ref.velocities, ref.accelerations,
                           velocities_given=False, accelerations_given=False)
        lp, lv, _ = linear.sample(t)
        row = {"mission": mission, "spline": spline, "spacing_s": h, "points": len(ref.offsets),
               "bytes": len(raw), "hermite_position_m": float(np.abs(p - P).max()),
               "hermite_velocity_mps": float(np.abs(v - V).max()),
               "linear_position_m": float(np.abs(lp - P).max()), "linear_velocity_mps": float(np.abs(lv - V).max())}
        rows.append(row)
        print(f"{mission} ({spline}), points every {h:g} s: {row['points']} points, {row['bytes'] / 1e3:.1f} kB; "
              f"the MPC's cubic Hermite max error {row['hermite_position_m'] * 1e3:.4f} mm, "
              f"{row['hermite_velocity_mps'] * 1e3:.3f} mm/s; linear {row['linear_position_m'] * 1e3:.3f} mm, "
              f"{row['linear_velocity_mps'] * 1e3:.3f} mm/s", file=out, flush=True)
    return rows


def _med_p95(values, slow_is_low: bool = False):
    v = np.asarray(values, float)
    return float(np.median(v)), float(np.percentile(v, 5 if slow_is_low else 95))


def _variants(against: Path | None, planner_executors=()) -> dict:
    """label -> (checkout, stl-mission arguments) of what a flight benchmark alternates: each
    tree (_trees) with each planner executor given (stl-mission --planner-executor), in turn."""
    modes = list(planner_executors) or [None]
    variants = {}
    for label, tree in _trees(against).items():
        for mode in modes:
            parts = ([label] if against else []) + ([f"planner executor {mode}"] if len(modes) > 1 else [])
            variants[", ".join(parts) or label] = (tree, ("--planner-executor", mode) if mode else ())
    return variants


def bench(missions, repeat: int = 3, core_seconds: float = 10.0, extra=(), out=None, fleets=(),
          executor: str | None = None, copies: int | None = None, against: Path | None = None,
          planner_executors=()) -> dict:
    """missions: mission files or shipped names, each flown alone or as a fleet of `copies`;
    fleets: fleet files (stl-mission --fleet); executor: stl-mission --executor (None: its
    default); against: another checkout whose stl-mission flies each run too, alternating run
    for run with this one's, so that both see the same machine; planner_executors: stl-mission
    --planner-executor for every run, or several, alternating run for run as well."""
    out = out or sys.stdout
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    extra = [*extra, *(("--executor", executor) if executor else ())]
    variants = _variants(against, planner_executors)
    print(f"bench_loop: {repeat} lockstep run(s) per mission{' and variant' if len(variants) > 1 else ''} on "
          f"{os.cpu_count()} cores ({executor or 'the default, auto: events'} executor), "
          f"load average {load:.2f} at the start", file=out)
    core = [core_rtf(core_seconds, 1000.0) for _ in range(max(1, repeat))]
    c_med, c_p95 = _med_p95(core, slow_is_low=True)
    print(f"  simulator core alone (1 kHz physics + 500 Hz PID, no ROS): real-time factor median "
          f"{c_med:.0f}x, p95 {c_p95:.0f}x", file=out, flush=True)
    results = {"load_average": load, "cores": os.cpu_count(), "simulator_core_rtf": core, "missions": {},
               "fleets": {}}
    for mission, fleet in [(m, None) for m in missions] + [(None, f) for f in fleets]:
        runs = {label: [] for label in variants}
        for _ in range(repeat):
            for label, (tree, more) in variants.items():
                workdir = Path(tempfile.mkdtemp(prefix="bench_loop_"))
                try:
                    runs[label].append(fly_once(mission, workdir, [*extra, *more], fleet, copies, tree))
                finally:
                    shutil.rmtree(workdir, ignore_errors=True)
        many = fleet is not None or bool(copies)
        name = fleet if fleet is not None else mission if not copies else f"{mission} x{copies}"
        for label, variant_runs in runs.items():
            several = len(variants) > 1
            results["fleets" if many else "missions"][f"{name} ({label})" if several else name] = variant_runs
            print(_summary(f"fleet {name}" if fleet is not None else name, variant_runs, many,
                           label if several else None), file=out, flush=True)
    return results


def _summary(label: str, runs: list[dict], many: bool, variant: str | None = None) -> str:
    """The lines printed for one mission's (or fleet's) runs (of `variant`, where bench
    alternates several: trees, planner executors)."""
    rtf = [r["real_time_factor"] for r in runs]
    r_med, r_p95 = _med_p95(rtf, slow_is_low=True)
    w_med, w_p95 = _med_p95([r["wall_time_s"] for r in runs])
    p_med, _ = _med_p95([r["process_wall_s"] for r in runs])
    cpu_med, _ = _med_p95([r["process_cpu_s"] for r in runs])
    cores = np.median([r["process_cpu_s"] / r["process_wall_s"] for r in runs if r["process_wall_s"] > 0] or [0.0])
    a_med, a_p95 = _med_p95([r["analyze_wall_s"] for r in runs])
    mb = np.median([r["bag_bytes"] for r in runs]) / 1e6
    flown = runs[0]["flight_time_s"]
    verdicts = ", ".join(sorted({r["verdict"] for r in runs}))
    separations = [r["min_separation_m"] for r in runs if r["min_separation_m"] is not None]
    least = [r["least_robustness"] for r in runs if r.get("least_robustness") is not None]
    return (f"{label}{f', {variant}' if variant else ''}: {flown:.1f} s flown ({verdicts})"
            + (f", min separation {min(separations):.3f} m" if separations else "")
            + (f", {'least robust vehicle' if many else 'robustness'} {' '.join(f'{v:.3f}' for v in least)} m"
               if least else "")
            + f", replans {' '.join(str(r['replans']) for r in runs)}\n"
            f"  whole loop ({'simulators + MPCs + planners' if many else 'simulator + MPC + planner'} "
            f"+ recorder): real-time factor median {r_med:.1f}x, "
            f"p95 {r_p95:.1f}x (flight wall median {w_med:.2f} s, p95 {w_p95:.2f} s; whole process "
            f"median {p_med:.1f} s, its CPU {cpu_med:.1f} s: {cores:.1f} cores busy)\n"
            f"  stl-analyze of its bag ({mb:.1f} MB): median {a_med:.2f} s, p95 {a_p95:.2f} s")


def main(argv=None) -> int:
    from .mission_runner import FLIGHT_EXECUTORS, PLANNER_EXECUTORS

    ap = argparse.ArgumentParser(prog="python -m stl_planner.bench_loop", description=__doc__.split("\n\n")[0])
    ap.add_argument("missions", nargs="*",
                    help="mission files or shipped names (default: many_target_2d, unless --fleet is given)")
    ap.add_argument("--fleet", action="append", default=[], metavar="FILE",
                    help="also (or only) a fleet file, flown as stl-mission --fleet FILE (repeatable)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per mission (default 3)")
    ap.add_argument("--core-seconds", type=float, default=10.0,
                    help="simulated seconds per simulator-core run (default 10)")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME=VALUE",
                    help="passed on to stl-mission (repeatable)")
    ap.add_argument("--sim-param", action="append", default=[], metavar="NAME=VALUE",
                    help="passed on to stl-mission (repeatable)")
    ap.add_argument("--executor", choices=FLIGHT_EXECUTORS,
                    help="stl-mission --executor: the flights' executor (default: stl-mission's)")
    ap.add_argument("--planner-executor", nargs="+", default=[], metavar="MODE",
                    choices=PLANNER_EXECUTORS,
                    help="stl-mission --planner-executor of every flight; several: each in turn, run for "
                         "run (e.g. shared vehicle: a fleet's nodes on one executor against each vehicle in "
                         "a process of its own)")
    ap.add_argument("--json", metavar="FILE", help="also write every run's figures here")
    ap.add_argument("--spacing", type=float, nargs="+", action="extend", metavar="S",
                    help="instead: send each mission's first plan with points every S seconds and print "
                         "how far what the MPC reads of it is from the plan (and a linear reading)")
    ap.add_argument("--spline", choices=("catmull_rom", "rest_to_rest"), default="catmull_rom",
                    help="with --spacing: the planner's spline")
    ap.add_argument("--analyze", nargs="+", metavar="BAG",
                    help="instead: time stl-analyze of these bags (--repeat runs each)")
    ap.add_argument("--copies", type=int, metavar="N",
                    help="fly each mission as a fleet of N copies (stl-mission MISSION --fleet N; 1: one "
                         "vehicle flown as a fleet, e.g. with --planner-executor shared vehicle, what a "
                         "vehicle's process of its own costs without peers)")
    ap.add_argument("--against", metavar="TREE",
                    help="alternate each run (flight, or with --analyze stl-analyze) with one from this "
                         "checkout (e.g. a git worktree of another commit)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.spacing and any(not (h > 0) for h in args.spacing):
        ap.error("--spacing: expected positive seconds")
    extra = [a for p in args.planner_param for a in ("--planner-param", p)]
    extra += [a for p in args.sim_param for a in ("--sim-param", p)]
    if args.against and args.spacing:
        ap.error("--against goes with flights or --analyze, not --spacing")
    if args.against and not (Path(args.against) / "stl_planner" / "analyze.py").is_file():
        ap.error(f"--against {args.against}: no stl_planner/analyze.py there")
    if args.planner_executor and (args.analyze or args.spacing):
        ap.error("--planner-executor goes with flights")
    if args.copies is not None and (args.copies < 1 or args.analyze or args.spacing):
        ap.error("--copies: at least 1, and only for flights")
    if args.analyze and (missing := [b for b in args.analyze if not Path(b).exists()]):
        ap.error(f"--analyze: no such bag: {', '.join(missing)}")
    try:
        if args.analyze:
            results = analyze_bench(args.analyze, args.repeat, args.against)
        elif args.spacing:
            results = [row for m in args.missions or ["many_target_2d"]
                       for row in reference_errors(m, args.spacing, args.spline)]
        else:
            missions = args.missions or ([] if args.fleet else ["many_target_2d"])
            results = bench(missions, args.repeat, args.core_seconds, extra, fleets=args.fleet,
                            executor=args.executor, copies=args.copies,
                            against=Path(args.against).resolve() if args.against else None,
                            planner_executors=args.planner_executor)
    except RuntimeError as err:
        print(f"bench_loop: {err}", file=sys.stderr)
        return 2
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
