"""stl-mission: fly a mission with the planner, MPC and simulator in one process, and record it.

    stl-mission config/missions/many_target_2d.yaml --bag runs/mt2d --report runs/mt2d.json
    stl-mission many_target_3d --lockstep
    stl-mission many_target_2d --realtime 1.0

A plain script you can copy and change: it builds the three nodes of the package plus a
recorder, spins them on one SingleThreadedExecutor (steadier 50 Hz timers than a multi-threaded
one on 2 cores), stops when the mission horizon is over (or on Ctrl-C), closes the bag and
writes the report, computed from the bag by stl_planner.analysis (so stl-analyze agrees).
"""
from __future__ import annotations

import argparse
import json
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

from .analysis import RUN_INFO_TOPIC, flight_metrics, metric_topics, read_bag
from .mission import MissionError, load_mission, resolve_mission
from .planner_node import PlannerNode
from .recorder import Recorder


def _wait_for_discovery(executor, nodes, timeout: float = 20.0):
    """Until every publisher of ours is matched by every subscription of ours on its topic."""
    wanted = {}
    for node in nodes:
        for sub in node.subscriptions:
            wanted[sub.topic_name] = wanted.get(sub.topic_name, 0) + 1
    pubs = [p for node in nodes for p in node.publishers if p.topic_name in wanted]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() >= wanted[p.topic_name] for p in pubs):
            return
        executor.spin_once(timeout_sec=0.01)
    missing = [p.topic_name for p in pubs if p.get_subscription_count() < wanted[p.topic_name]]
    raise RuntimeError(f"DDS discovery incomplete after {timeout:g} s: {', '.join(sorted(set(missing)))}")


def run_mission(mission_file, bag=None, lockstep: bool = True, realtime_factor: float = 1.0,
                report=None, spline: str = "catmull_rom", N: int = 0, altitude_2d: float = 0.5,
                domain_id: int | None = None, wall_timeout: float | None = None, quiet: bool = False,
                planner_params: dict | None = None) -> dict:
    """Fly `mission_file` and return the report (also written to `report` if given).

    planner_params: planner_node parameters to override (e.g. {"safety_margin": 0.1})."""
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
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id if domain_id is not None
               else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
    sim_time = [Parameter("use_sim_time", value=True)]
    mode = "lockstep" if lockstep else f"real time x{realtime_factor:g}"
    nodes, recorder = [], None
    stop = {"flag": False}
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    wall_start = time.monotonic()
    try:
        recorder = Recorder(bag_dir, context=ctx, parameter_overrides=sim_time)
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter("lockstep", value=lockstep), Parameter("real_time_factor", value=realtime_factor),
            Parameter("initial_position", value=[float(x) for x in start]),
            Parameter("start_hovering", value=True), Parameter("autostart", value=False)])
        mpc = MPCNode(context=ctx, parameter_overrides=sim_time + [
            Parameter("run_on_odometry", value=lockstep), Parameter("mission", value=str(path))])
        planner = PlannerNode(context=ctx, parameter_overrides=sim_time + [
            Parameter("mission", value=str(path)), Parameter("spline", value=spline),
            Parameter("N", value=int(N)), Parameter("altitude_2d", value=float(altitude_2d))]
            + [Parameter(k, value=v) for k, v in (planner_params or {}).items()])
        nodes = [recorder, sim, mpc, planner]
        executor = SingleThreadedExecutor(context=ctx)
        for node in nodes:
            executor.add_node(node)
        _wait_for_discovery(executor, nodes)
        sim.start()
        wall_start = time.monotonic()
        while not stop["flag"]:
            executor.spin_once(timeout_sec=0.1)
            if planner.mission_start is not None and sim.sim.time >= planner.mission_start + mission.horizon:
                break
            if wall_timeout is not None and time.monotonic() - wall_start > wall_timeout:
                raise TimeoutError(f"mission did not finish within {wall_timeout:g} s of wall time")
        wall = time.monotonic() - wall_start
        flown = sim.sim.time - (planner.mission_start or 0.0)
        info = {"wall_time_s": wall, "real_time_factor": flown / wall if wall > 0 else None,
                "time_mode": mode}
        conn = recorder.writer.add_connection(RUN_INFO_TOPIC.format(name="cf1"), "std_msgs/msg/String",
                                              typestore=recorder.typestore)
        raw = recorder.typestore.serialize_cdr(recorder.typestore.types["std_msgs/msg/String"](
            data=json.dumps(info)), "std_msgs/msg/String")
        recorder.writer.write(conn, recorder.get_clock().now().nanoseconds, raw)
    finally:
        signal.signal(signal.SIGINT, previous)
        if recorder is not None:
            recorder.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    topics, first = metric_topics()
    result = flight_metrics(read_bag(bag_dir, topics, first), mission)
    result["bag"] = str(bag_dir) if keep_bag else None
    result["interrupted"] = stop["flag"]
    if report:
        Path(report).parent.mkdir(parents=True, exist_ok=True)
        Path(report).write_text(json.dumps(result, indent=1))
    if not keep_bag:
        shutil.rmtree(bag_dir.parent, ignore_errors=True)
    if not quiet:
        print_summary(result)
    return result


def print_summary(r: dict, out=None):
    out = out or sys.stdout

    def ms(x):
        return "-" if x is None else f"{x * 1e3:.2f} ms"

    print(f"mission {r['mission']}: {'SATISFIED' if r['satisfied'] else 'NOT satisfied'}, flown "
          f"robustness {r['robustness']:.3f} m, min obstacle clearance "
          f"{'-' if r['min_obstacle_clearance'] is None else format(r['min_obstacle_clearance'], '.3f') + ' m'}",
          file=out)
    print(f"  replans {r['replans']} (dropped {r['dropped_replans']}); planner solve median "
          f"{ms(r['planner_solve_time_median_s'])}, p95 {ms(r['planner_solve_time_p95_s'])}, max "
          f"{ms(r['planner_solve_time_max_s'])}", file=out)
    print(f"  MPC solve median {ms(r['mpc_solve_time_median_s'])}, p95 {ms(r['mpc_solve_time_p95_s'])}, "
          f"max {ms(r['mpc_solve_time_max_s'])}; RMS tracking error "
          f"{'-' if r['rms_tracking_error_m'] is None else format(r['rms_tracking_error_m'] * 1e3, '.1f') + ' mm'}",
          file=out)
    rtf = r["real_time_factor"]
    print(f"  {r['flight_time_s']:.1f} s flown in {r['wall_time_s']:.1f} s wall "
          f"({'-' if rtf is None else format(rtf, '.1f')}x, {r['time_mode']})"
          + (f"; bag {r['bag']}" if r["bag"] else ""), file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-mission", description=__doc__.split("\n\n")[0])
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
    overrides = {}
    for item in args.planner_param:
        key, _, value = item.partition("=")
        try:
            overrides[key] = float(value) if key not in ("spline", "mode", "mission") else value
        except ValueError:
            ap.error(f"--planner-param {item}: expected NAME=NUMBER")
    try:
        result = run_mission(args.mission, args.bag, lockstep=args.realtime is None,
                             realtime_factor=args.realtime or 1.0, report=args.report, spline=args.spline,
                             N=args.N, altitude_2d=args.altitude, planner_params=overrides)
    except (MissionError, TimeoutError, RuntimeError) as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return 2
    return 0 if result["satisfied"] else 1


if __name__ == "__main__":
    sys.exit(main())
