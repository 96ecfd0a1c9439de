"""stl-mission --batch: fly many missions, or seeds of a disturbed simulator, in parallel processes
and print one table.

    stl-mission --batch config/batches/many_target_3d_wind.yaml --jobs 2 --report runs/wind.json
    stl-mission --batch config/missions --jobs 2        # every mission file of a folder

A batch FILE is a YAML list of runs. Each run is a mapping with
  mission        a mission file (relative to the batch file, or to the working directory) or the
                 name of a shipped mission (required)
  sim_param      sim_node parameters for this run (`sim_node --help`), e.g. {wind: [0.5, 0, 0],
                 gust_rms: 0.2, seed: 3}
  planner_param  planner_node parameters for this run, e.g. {safety_margin: 0.05}
  seeds          a list of seeds: one run per seed (sim_param seed = each), instead of one run
A DIR is every mission file (*.yaml) in it, one run each. `--sim-param`/`--planner-param` given
on the command line apply to every run (a run's own values take precedence).

Every run is `stl-mission MISSION --lockstep` in a process of its own, with a ROS_DOMAIN_ID of
its job's own (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), so J jobs never hear
each other. Rows come in the order of the batch file, whichever run ends first. `--report FILE`
writes the JSON list: each run's stl-mission report plus `run` (its index), `mission_file`,
`seed`, `sim_params`, `planner_params`, `exit_code` and `error` (null, or why the run gave no
report). `--bag DIR` keeps every run's bag (and its log) as DIR/<run>_<mission>[_seed<k>].

Exit status: 0 every run satisfied; 1 any violated; 3 any undecided and none violated; 2 error
(a bad batch file, or a run that ended without a report).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from crazyflie_sim.sim_node import PARAMETERS as SIM_PARAMETERS
from ros_common.interrupts import sigint_held
from ros_common.params import ParameterError, coerce

from .mission import MissionError, load_mission, resolve_mission
from .planner_node import PARAMETERS as PLANNER_PARAMETERS

EXIT_SATISFIED, EXIT_VIOLATED, EXIT_ERROR, EXIT_UNDECIDED = 0, 1, 2, 3
RUN_KEYS = ("mission", "sim_param", "planner_param", "seeds")
MAX_JOBS = 64
WAIT_SLICE_S = 0.1    # the main thread's longest wait between two runs of Python's signal handlers
HELP = ("fly every run of a batch FILE (a YAML list of {mission, sim_param, planner_param, seeds}) "
        "or every mission file of a DIR, each in a process of its own, and print one table; "
        "--report writes the JSON list, --bag DIR keeps each run's bag. Exit status: 0 all "
        "satisfied, 1 any violated, 3 any undecided (none violated), 2 a bad batch or a run that "
        "failed")


class BatchError(ValueError):
    """A batch that cannot be flown; str() is the reason."""


@dataclass(frozen=True)
class Run:
    index: int                      # 1-based, the batch file's order
    mission: str                    # a mission file
    sim_params: dict = field(default_factory=dict)
    planner_params: dict = field(default_factory=dict)

    @property
    def seed(self) -> int:
        return self.sim_params.get("seed", SIM_PARAMETERS["seed"].default)

    @property
    def label(self) -> str:
        seed = f"_seed{self.sim_params['seed']}" if "seed" in self.sim_params else ""
        return f"{self.index:03d}_{Path(self.mission).stem}{seed}"


def _params(where: str, key: str, value, specs: dict) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise BatchError(f"{where}: {key} must be a mapping of NAME: VALUE, got {value!r}")
    out = {}
    for name, v in value.items():
        spec = specs.get(name)
        if spec is None:
            raise BatchError(f"{where}: {key} {name!r} is not a parameter; one of {', '.join(sorted(specs))}")
        try:
            out[name] = coerce(name, v, spec)
        except ParameterError as err:
            raise BatchError(f"{where}: {key}: {err}") from None
    return out


def _mission_file(where: str, text, base: Path | None) -> str:
    if not isinstance(text, str) or not text:
        raise BatchError(f"{where}: mission must be a mission file or the name of a shipped mission, got {text!r}")
    candidates = ([base / text] if base is not None else []) + [Path(text)]
    found = next((p for p in candidates if p.is_file()), None)
    try:
        path = found if found is not None else resolve_mission(text)
        load_mission(path)
    except MissionError as err:
        raise BatchError(f"{where}: {err}") from None
    return str(Path(path).resolve())


def load_batch(source, sim_params: dict | None = None, planner_params: dict | None = None) -> list[Run]:
    """The runs of a batch FILE or DIR (see the module docstring); BatchError with the reason
    for anything that would not fly. sim_params/planner_params: for every run (typed already)."""
    source = Path(source)
    common_sim, common_planner = dict(sim_params or {}), dict(planner_params or {})
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
        if not files:
            raise BatchError(f"{source}: no mission files (*.yaml) in this folder")
        entries = [{"mission": str(p)} for p in files]
        base = None
    elif source.is_file():
        try:
            entries = yaml.safe_load(source.read_text())
        except yaml.YAMLError as err:
            raise BatchError(f"{source}: not YAML ({str(err).splitlines()[0]})") from None
        if not isinstance(entries, list) or not entries:
            raise BatchError(f"{source}: a batch file is a non-empty YAML list of runs "
                             f"({{mission: ..., sim_param: {{...}}}}), got {type(entries).__name__}")
        base = source.parent
    else:
        raise BatchError(f"{source}: no such batch file or folder")
    runs: list[Run] = []
    for k, entry in enumerate(entries, 1):
        where = f"{source}: run {k}"
        if not isinstance(entry, dict):
            raise BatchError(f"{where}: a run is a mapping with {', '.join(RUN_KEYS)}, got {entry!r}")
        unknown = sorted(set(entry) - set(RUN_KEYS))
        if unknown:
            raise BatchError(f"{where}: unknown key {', '.join(map(repr, unknown))}; a run has "
                             f"{', '.join(RUN_KEYS)}")
        if "mission" not in entry:
            raise BatchError(f"{where}: no mission")
        mission = _mission_file(where, entry["mission"], base)
        sim = {**common_sim, **_params(where, "sim_param", entry.get("sim_param"), SIM_PARAMETERS)}
        planner = {**common_planner, **_params(where, "planner_param", entry.get("planner_param"),
                                               PLANNER_PARAMETERS)}
        seeds = entry.get("seeds")
        if seeds is None:
            runs.append(Run(len(runs) + 1, mission, sim, planner))
            continue
        if (not isinstance(seeds, list) or not seeds
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
            raise BatchError(f"{where}: seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        if "seed" in (entry.get("sim_param") or {}):
            raise BatchError(f"{where}: give either seeds or sim_param seed, not both")
        for seed in seeds:
            runs.append(Run(len(runs) + 1, mission, {**sim, "seed": seed}, planner))
    return runs


def _inline(value) -> str:
    """A parameter value as stl-mission's NAME=VALUE takes it (YAML; strings as they are)."""
    if isinstance(value, str):
        return value
    return yaml.safe_dump(value, default_flow_style=True, width=1_000_000).strip().removesuffix("...").strip()


def run_command(run: Run, report: Path, bag: Path | None = None, extra=()) -> list[str]:
    """The stl-mission command line of one run."""
    cmd = [sys.executable, "-m", "stl_planner.executables", "stl-mission", run.mission, "--lockstep",
           "--report", str(report), *extra]
    if bag is not None:
        cmd += ["--bag", str(bag)]
    for name, value in run.sim_params.items():
        cmd += ["--sim-param", f"{name}={_inline(value)}"]
    for name, value in run.planner_params.items():
        cmd += ["--planner-param", f"{name}={_inline(value)}"]
    return cmd


def domain_ids(jobs: int, base: int | None = None) -> list[int]:
    """A ROS domain per job, 1..100, none of them this shell's own ROS_DOMAIN_ID; where they
    start depends on this process's id, so two batches side by side rarely share one."""
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0) if base is None else base
    start = (base + os.getpid()) % 100
    out = []
    k = 0
    while len(out) < jobs:
        d = 1 + (start + k) % 100
        if d != base:
            out.append(d)
        k += 1
    return out


class _Flight:
    """The runs of a batch flown by `jobs` worker threads, each running stl-mission processes."""

    def __init__(self, runs, jobs, workdir: Path, keep: Path | None, extra, progress):
        self.runs, self.workdir, self.keep, self.extra, self.progress = runs, workdir, keep, extra, progress
        self.free = list(domain_ids(jobs))
        self.lock = threading.Lock()
        self.stopping = False
        self.children: dict[int, subprocess.Popen] = {}
        self.done = 0

    def stop(self):
        """No new runs; running ones get SIGINT (they end with their report, as Ctrl-C does)."""
        with self.lock:       # (with _fly's start under the same lock: no run starts unsignalled)
            self.stopping = True
            children = list(self.children.values())
        for child in children:
            if child.poll() is None:
                child.send_signal(signal.SIGINT)

    def fly(self, run: Run) -> dict:
        if self.stopping:
            return _row(run, None, None, "not run: the batch was interrupted")
        with self.lock:
            domain = self.free.pop()
        try:
            return self._fly(run, domain)
        finally:
            with self.lock:
                self.free.append(domain)

    def _fly(self, run: Run, domain: int) -> dict:
        where = (self.keep if self.keep is not None else self.workdir)
        report, log = self.workdir / f"{run.label}.json", where / f"{run.label}.log"
        bag = self.keep / run.label if self.keep is not None else None
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        start = time.monotonic()
        with open(log, "w") as out:
            with self.lock:
                # a Ctrl-C after fly()'s look at `stopping`, but before this run was among the
                # children stop() signals, was lost: the run flew to its end (a 200 s mission)
                if self.stopping:
                    return _row(run, None, None, "not run: the batch was interrupted")
                child = subprocess.Popen(run_command(run, report, bag, self.extra), env=env, stdout=out,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
                self.children[run.index] = child
            code = child.wait()
            with self.lock:
                del self.children[run.index]
        wall = time.monotonic() - start
        error = None
        result = None
        if report.is_file():
            try:
                result = json.loads(report.read_text())
            except json.JSONDecodeError as err:
                error = f"unreadable report ({err})"
        if result is None and error is None:
            lines = [line for line in log.read_text(errors="replace").splitlines() if line.strip()]
            said = next((line for line in reversed(lines) if line.startswith("stl-mission:")),
                        lines[-1] if lines else "")
            error = f"exit status {code}" + (f": {said}" if said else "") + f" (log: {log})" * (self.keep is not None)
        row = _row(run, result, code, error, wall)
        with self.lock:
            self.done += 1
            done = self.done
        if self.progress:
            print(f"stl-mission --batch: [{done}/{len(self.runs)}] {run.label}: "
                  f"{row['verdict']} ({wall:.1f} s)", file=sys.stderr, flush=True)
        return row


def _row(run: Run, result: dict | None, code, error, wall: float | None = None) -> dict:
    row = dict(result or {"mission": Path(run.mission).stem, "verdict": "error", "satisfied": False})
    row.update(run=run.index, mission_file=run.mission, seed=run.seed, sim_params=run.sim_params,
               planner_params=run.planner_params, exit_code=code, error=error,
               batch_wall_s=wall)
    if error is not None:
        row["verdict"], row["satisfied"] = "error", False
    return row


def fly_batch(runs: list[Run], jobs: int = 1, bag_dir=None, extra=(), progress: bool = True) -> list[dict]:
    """Fly every run, `jobs` at a time; the rows in the runs' order. SIGINT: no new run starts,
    the running ones end as an interrupted stl-mission does (undecided, with their report)."""
    jobs = max(1, min(int(jobs), MAX_JOBS, len(runs)))
    keep = Path(bag_dir) if bag_dir is not None else None
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
    workdir = Path(tempfile.mkdtemp(prefix="stl_batch_"))
    flight = _Flight(runs, jobs, workdir, keep, tuple(extra), progress)
    previous = signal.getsignal(signal.SIGINT)
    in_main = threading.current_thread() is threading.main_thread()
    held = sigint_held()
    try:
        if in_main:
            signal.signal(signal.SIGINT, lambda *_: flight.stop())
            # the workers start with SIGINT blocked (they inherit this thread's mask), so that
            # the kernel hands a Ctrl-C to this thread alone: one that landed in a worker was
            # handled only once the run this thread waited on had ended (a 200 s mission flew
            # to its end, and the next run started and was killed by the late stop())
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="batch") as pool:
            futures = [pool.submit(flight.fly, run) for run in runs]    # every worker started
            if in_main:
                # stl-mission holds SIGINT (ros_common.interrupts); the batch runs no solver and
                # waits on its workers, so here the signal is let in again, for the handler
                # above (a SIGINT already pending lands in it)
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            # waited on in slices: Python runs a handler only in the main thread, between two
            # bytecodes; a signal the kernel handed to another thread with SIGINT open (a
            # caller's own) does not wake a main thread blocked on a future, so the stop came
            # only when the run it waited on ended (a 200 s mission flew to its end)
            pending = futures
            while pending:
                pending = wait(pending, timeout=WAIT_SLICE_S).not_done
            rows = [future.result() for future in futures]
    finally:
        if in_main:
            signal.pthread_sigmask(signal.SIG_BLOCK if held else signal.SIG_UNBLOCK, {signal.SIGINT})
            signal.signal(signal.SIGINT, previous)
        shutil.rmtree(workdir, ignore_errors=True)
    return rows


def exit_code(rows: list[dict]) -> int:
    verdicts = [r["verdict"] for r in rows]
    if "error" in verdicts:
        return EXIT_ERROR
    if "violated" in verdicts:
        return EXIT_VIOLATED
    if "undecided" in verdicts:
        return EXIT_UNDECIDED
    return EXIT_SATISFIED


COLUMNS = ("run", "mission", "seed", "satisfied", "verdict", "rho [m]", "clearance [m]", "replans",
           "solve p95 [ms]", "wall [s]")


def table_rows(rows: list[dict]) -> list[list[str]]:
    def num(x, fmt):
        return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)

    out = []
    for r in rows:
        p95 = r.get("planner_solve_time_p95_s")
        out.append([str(r["run"]), r["mission"], str(r["seed"]), "yes" if r.get("satisfied") else "no",
                    r["verdict"], num(r.get("robustness"), ".3f"), num(r.get("min_obstacle_clearance"), ".3f"),
                    num(r.get("replans"), "d"), num(None if p95 is None else p95 * 1e3, ".1f"),
                    num(r.get("wall_time_s"), ".1f")])
    return out


def print_table(rows: list[dict], out=None) -> None:
    out = out or sys.stdout
    table = [list(COLUMNS)] + table_rows(rows)
    widths = [max(len(row[i]) for row in table) for i in range(len(COLUMNS))]
    for row in table:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip(), file=out)
    satisfied = sum(1 for r in rows if r.get("satisfied"))
    print(f"satisfied {satisfied} of {len(rows)} runs ({100.0 * satisfied / len(rows):.0f}%)", file=out)
    for r in rows:
        if r.get("error"):
            print(f"run {r['run']} ({r['mission']}): {r['error']}", file=out)


def add_arguments(ap) -> None:
    """stl-mission's --batch and --jobs."""
    ap.add_argument("--batch", metavar="FILE|DIR", help=HELP)
    ap.add_argument("--jobs", type=int, metavar="J",
                    help="--batch: runs in parallel (each in a process and ROS domain of its own; default 1)")


def main(args, ap, sim_params: dict, planner_params: dict) -> int:
    """stl-mission --batch (args: stl-mission's parsed arguments)."""
    if args.mission:
        ap.error("give a mission or --batch, not both")
    if getattr(args, "fleet", None) is not None:
        ap.error("--batch runs one vehicle per run; --fleet is for one run")
    if args.realtime is not None:
        ap.error("--batch runs in lockstep; --realtime is for one mission")
    jobs = 1 if args.jobs is None else args.jobs
    if jobs < 1:
        ap.error(f"--jobs {jobs}: expected at least 1")
    try:
        runs = load_batch(args.batch, sim_params, planner_params)
    except BatchError as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return EXIT_ERROR
    extra = ["--spline", args.spline, "--N", str(args.N), "--altitude", repr(args.altitude),
             "--planner-executor", args.planner_executor, "--executor", args.executor]
    rows = fly_batch(runs, jobs, args.bag, extra)
    print_table(rows)
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(rows, indent=1))
    return exit_code(rows)
