"""stl-mission: fly a mission with the planner, MPC and simulator in one process, and record it.

    stl-mission config/missions/many_target_2d.yaml --bag runs/mt2d --report runs/mt2d.json
    stl-mission many_target_3d --lockstep
    stl-mission many_target_2d --realtime 1.0

A plain script you can copy and change: it builds the three nodes of the package plus a
recorder, spins them on one SingleThreadedExecutor (steadier 50 Hz timers than a multi-threaded
one on 2 cores), stops when the mission horizon is over (or on Ctrl-C), closes the bag and
writes the report, computed from the bag by stl_planner.analysis (so stl-analyze agrees).

An interrupt (Ctrl-C, SIGINT) at any moment ends the run the same way: before the first plan,
between two control ticks, inside an MPC solve (OSQP takes the signal; the MPC hands it on) or
inside a planner solve, the bag is closed, the report written, and the exit status is the
verdict's.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from crazyflie_sim.sim_node import SimNode
from mpc_tracker.mpc_node import MPCNode

from .analysis import RUN_INFO_TOPIC, STAMP_TOLERANCE_S, BagError, flight_metrics, metric_topics, read_bag
from .analyze import verdict_line
from .mission import MissionError, load_mission, resolve_mission
from .planner_node import PARAMETERS as PLANNER_PARAMETERS
from .planner_node import PlannerNode
from .recorder import Recorder
from .ros_main import ParameterError, coerce, shutdown

EXIT_CODES = {"satisfied": 0, "violated": 1, "undecided": 3}
EXIT_ERROR = 2
EPILOG = """exit status (the verdict of the report):
  0  satisfied: what was flown satisfies the mission whatever would come next
  1  violated: what was flown violates it whatever would come next
  3  undecided: the flight ended (e.g. Ctrl-C) before what was flown settled the formula
  2  error: a bad mission file or parameter, DDS discovery failed, an unreadable bag

The report (--report FILE, JSON) has `verdict` (satisfied | violated | undecided), `satisfied`
(true only for a settled satisfied verdict), `robustness` (the flight held at its last pose),
`robustness_worst`/`robustness_best` over every continuation, `planned` (false, with a `note`,
if the run ended before the first plan), `interrupted`, and `missions`: each mission flown (a
new one can be sent while flying), judged from its own start; the top-level mission fields are
those of the mission flown last."""


def _wait_for_discovery(executor, nodes, timeout: float = 20.0, stop: dict | None = None):
    """Until every publisher of ours is matched by every subscription of ours on its topic
    (or an interrupt arrives)."""
    wanted = {}
    for node in nodes:
        for sub in node.subscriptions:
            wanted[sub.topic_name] = wanted.get(sub.topic_name, 0) + 1
    pubs = [p for node in nodes for p in node.publishers if p.topic_name in wanted]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() >= wanted[p.topic_name] for p in pubs):
            return
        if stop is not None and stop["flag"]:
            return
        executor.spin_once(timeout_sec=0.01)
    missing = [p.topic_name for p in pubs if p.get_subscription_count() < wanted[p.topic_name]]
    raise RuntimeError(f"DDS discovery incomplete after {timeout:g} s: {', '.join(sorted(set(missing)))}")


def _drain(executor, recorder, others, idle_spins: int = 5, timeout: float = 1.0):
    """Record what is still on its way (the flight itself stops: only the recorder spins)."""
    for node in others:
        executor.remove_node(node)
    idle, deadline = 0, time.monotonic() + timeout
    while idle < idle_spins and time.monotonic() < deadline:
        before = sum(recorder.counts.values())
        executor.spin_once(timeout_sec=0.01)
        idle = idle + 1 if sum(recorder.counts.values()) == before else 0


def parse_planner_params(items) -> dict:
    """`NAME=VALUE` overrides of planner_node parameters, typed as the node declares them;
    ValueError naming the bad one."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        spec = PLANNER_PARAMETERS.get(key)
        if not sep or spec is None:
            raise ValueError(f"--planner-param {item}: expected NAME=VALUE with NAME one of "
                             f"{', '.join(sorted(PLANNER_PARAMETERS))}")
        default = spec.default
        try:
            if isinstance(default, bool):
                if text.lower() not in ("true", "false"):
                    raise ValueError(text)
                value = text.lower() == "true"
            elif isinstance(default, int):
                value = int(text)
            elif isinstance(default, float):
                value = float(text)
            else:
                value = text
            out[key] = coerce(key, value, spec)
        except ParameterError as err:
            raise ValueError(f"--planner-param {item}: {err}") from None
        except ValueError:
            raise ValueError(f"--planner-param {item}: expected {type(default).__name__} "
                             f"(default {default!r})") from None
    return out


def run_mission(mission_file, bag=None, lockstep: bool = True, realtime_factor: float = 1.0,
                report=None, spline: str = "catmull_rom", N: int = 0, altitude_2d: float = 0.5,
                domain_id: int | None = None, wall_timeout: float | None = None, quiet: bool = False,
                planner_params: dict | None = None) -> dict:
    """Fly `mission_file` and return the report (also written to `report` if given).

    planner_params: planner_node parameters to override (e.g. {"safety_margin": 0.1}).
    SIGINT while this runs ends the flight (see the module docstring); the report then has
    `interrupted` true."""
    path = resolve_mission(mission_file)
    mission = load_mission(path)
    start = list(mission.start) + ([altitude_2d] if mission.dim == 2 else [])
    keep_bag = bag is not None
    bag_dir = Path(bag) if keep_bag else Path(tempfile.mkdtemp(prefix="stl_mission_")) / "bag"
    if bag_dir.exists():   # never overwrite a recording: take a fresh name beside it
        bag_dir = bag_dir.with_name(f"{bag_dir.name}_{time.strftime('%Y%m%d-%H%M%S')}")
        if not quiet:
            print(f"stl-mission: {bag} exists, recording to {bag_dir}")
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    stop = {"flag": False}
    previous = signal.getsignal(signal.SIGINT)
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None
                   else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
        # from here on an interrupt only raises the flag: every path out closes the bag
        signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
        result = _fly(ctx, path, mission, start, bag_dir, lockstep, realtime_factor, spline, N,
                      altitude_2d, wall_timeout, planner_params, stop)
        result["bag"] = str(bag_dir) if keep_bag else None
        result["interrupted"] = stop["flag"]
        if report:
            Path(report).parent.mkdir(parents=True, exist_ok=True)
            Path(report).write_text(json.dumps(result, indent=1))
    finally:
        signal.signal(signal.SIGINT, previous)
        if not keep_bag:
            shutil.rmtree(bag_dir.parent, ignore_errors=True)
    if not quiet:
        print_summary(result)
    return result


def _fly(ctx, path, mission, start, bag_dir, lockstep, realtime_factor, spline, N, altitude_2d,
         wall_timeout, planner_params, stop) -> dict:
    sim_time = [Parameter("use_sim_time", value=True)]
    mode = "lockstep" if lockstep else f"real time x{realtime_factor:g}"
    nodes, recorder = [], None
    pose_topic = "/cf1/pose"
    try:
        recorder = Recorder(bag_dir, context=ctx, parameter_overrides=sim_time)
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter("lockstep", value=lockstep), Parameter("real_time_factor", value=float(realtime_factor)),
            Parameter("initial_position", value=[float(x) for x in start]),
            Parameter("start_hovering", value=True), Parameter("autostart", value=False)])
        nodes = [recorder, sim]
        nodes.append(MPCNode(context=ctx, parameter_overrides=sim_time + [
            Parameter("run_on_odometry", value=lockstep), Parameter("mission", value=str(path))]))
        planner = PlannerNode(context=ctx, parameter_overrides=sim_time + [
            Parameter("mission", value=str(path)), Parameter("spline", value=spline),
            Parameter("N", value=int(N)), Parameter("altitude_2d", value=float(altitude_2d))]
            + [Parameter(k, value=v) for k, v in (planner_params or {}).items()])
        nodes.append(planner)
        executor = SingleThreadedExecutor(context=ctx)
        for node in nodes:
            executor.add_node(node)
        _wait_for_discovery(executor, nodes, stop=stop)
        latched = "/cf1/stl_plan/mission_active"      # recorded before anything moves
        deadline = time.monotonic() + 10.0
        while not stop["flag"] and recorder.counts[latched] == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        if not stop["flag"]:
            sim.start()
        wall_start = time.monotonic()
        first_start = None
        while not stop["flag"]:
            try:
                executor.spin_once(timeout_sec=0.1)
            except KeyboardInterrupt:         # an interrupt raised from inside a callback
                stop["flag"] = True
                break
            if wall_timeout is not None and time.monotonic() - wall_start > wall_timeout:
                raise TimeoutError(f"mission did not finish within {wall_timeout:g} s of wall time")
            t0 = planner.mission_start
            if t0 is None:
                continue
            first_start = t0 if first_start is None else first_start
            # done once the recorded poses cover the mission (so the report can judge all of it)
            if recorder.last_stamp.get(pose_topic, -math.inf) >= t0 + planner.mission.horizon - STAMP_TOLERANCE_S:
                break
        wall = time.monotonic() - wall_start
        _drain(executor, recorder, [n for n in nodes if n is not recorder])
        flown = sim.sim.time - (first_start if first_start is not None else sim.sim.time)
        info = {"wall_time_s": wall, "real_time_factor": flown / wall if wall > 0 and flown > 0 else None,
                "time_mode": mode}
        conn = recorder.writer.add_connection(RUN_INFO_TOPIC.format(name="cf1"), "std_msgs/msg/String",
                                              typestore=recorder.typestore)
        raw = recorder.typestore.serialize_cdr(recorder.typestore.types["std_msgs/msg/String"](
            data=json.dumps(info)), "std_msgs/msg/String")
        recorder.writer.write(conn, recorder.get_clock().now().nanoseconds, raw)
    finally:
        if recorder is not None:
            recorder.close()
        for node in nodes:
            node.destroy_node()
        shutdown(context=ctx)
    topics, first = metric_topics()
    return flight_metrics(read_bag(bag_dir, topics, first), fallback=mission)


def print_summary(r: dict, out=None):
    out = out or sys.stdout

    def ms(x):
        return "-" if x is None else f"{x * 1e3:.2f} ms"

    clearance = r["min_obstacle_clearance"]
    print(f"mission {verdict_line(r, upper=True)}, min obstacle clearance "
          f"{'-' if clearance is None else format(clearance, '.3f') + ' m'}"
          + ("  [interrupted]" if r.get("interrupted") else ""), file=out)
    print(f"  replans {r['replans']} (dropped {r['dropped_replans']}); planner solve median "
          f"{ms(r['planner_solve_time_median_s'])}, p95 {ms(r['planner_solve_time_p95_s'])}, max "
          f"{ms(r['planner_solve_time_max_s'])}", file=out)
    print(f"  MPC solve median {ms(r['mpc_solve_time_median_s'])}, p95 {ms(r['mpc_solve_time_p95_s'])}, "
          f"max {ms(r['mpc_solve_time_max_s'])}; RMS tracking error "
          f"{'-' if r['rms_tracking_error_m'] is None else format(r['rms_tracking_error_m'] * 1e3, '.1f') + ' mm'}",
          file=out)
    rtf = r["real_time_factor"]
    wall = r["wall_time_s"]
    print(f"  {r['flight_time_s']:.1f} s flown in {'-' if wall is None else format(wall, '.1f')} s wall "
          f"({'-' if rtf is None else format(rtf, '.1f')}x, {r['time_mode']})"
          + (f"; bag {r['bag']}" if r.get("bag") else ""), file=out)
    for m in r.get("missions", [])[:-1]:
        print(f"  earlier mission {verdict_line(m)} (replaced after {m['flight_time_s']:.1f} s)", file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-mission", description=__doc__.split("\n\n")[0], epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mission", help="mission YAML file, or the name of a shipped mission")
    ap.add_argument("--bag", help="record to this rosbag2 directory (MCAP)")
    time_mode = ap.add_mutually_exclusive_group()
    time_mode.add_argument("--lockstep", action="store_true", help="deterministic, as fast as possible (default)")
    time_mode.add_argument("--realtime", type=float, metavar="FACTOR", help="simulated time at FACTOR x wall time")
    ap.add_argument("--report", help="write the JSON report here")
    ap.add_argument("--spline", choices=("catmull_rom", "rest_to_rest"), default="catmull_rom")
    ap.add_argument("--N", type=int, default=0, help="control points (default: mission hint or 8)")
    ap.add_argument("--altitude", type=float, default=0.5, help="flight altitude of 2D missions [m]")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME=VALUE",
                    help="override a planner_node parameter (repeatable), e.g. safety_margin=0.1")
    args = ap.parse_args(argv)
    if args.realtime is not None and not (math.isfinite(args.realtime) and args.realtime > 0):
        ap.error(f"--realtime {args.realtime}: expected a positive factor")
    try:
        overrides = parse_planner_params(args.planner_param)
    except ValueError as err:
        ap.error(str(err))
    try:
        result = run_mission(args.mission, args.bag, lockstep=args.realtime is None,
                             realtime_factor=args.realtime or 1.0, report=args.report, spline=args.spline,
                             N=args.N, altitude_2d=args.altitude, planner_params=overrides)
    except (MissionError, ParameterError, BagError, TimeoutError, RuntimeError) as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_CODES[result["verdict"]]


if __name__ == "__main__":
    sys.exit(main())
