"""stl-mission: fly a mission with the planner, MPC and simulator in one process, and record it.

    stl-mission config/missions/many_target_2d.yaml --bag runs/mt2d --report runs/mt2d.json
    stl-mission many_target_3d --lockstep
    stl-mission many_target_2d --realtime 1.0

A plain script you can copy and change: it builds the three nodes of the package plus a
recorder, spins them on one executor (`--executor`: in real time a SingleThreadedExecutor,
steadier 50 Hz timers than a multi-threaded one on 2 cores; in lockstep rclpy's EventsExecutor,
the same flight faster), stops when the mission horizon is over (or on Ctrl-C), closes the bag
and writes the report, computed from the bag by stl_planner.analysis (so stl-analyze agrees).

Where the planner runs (`--planner-executor`): `process` (the default in real time) starts
planner_node as a process of its own (`python -m stl_planner.executables planner_node`, same ROS domain), so
no planner solve, and no serialising of its references, can delay an MPC tick or a
simulator step, which spin on this process's executor; `thread` gives planner_node an executor
in a thread of this process (IPOPT releases the GIL, but building and serialising the plan's
messages does not: ticks are still late); `shared` (the default in lockstep) spins all nodes on
one executor: in lockstep simulated time waits for every node anyway, and a replan always sees
the state it was timed for, which keeps lockstep runs reproducible.

An interrupt (Ctrl-C, SIGINT) at any moment ends the run the same way: before the first plan,
between two control ticks, inside an MPC solve or inside a planner solve, the bag is closed, the
report written, and the exit status is the verdict's. The stl-mission executable holds SIGINT
(stl_planner/executables.py): the flight's loops take it from the pending set between two spins
(ros_common.interrupts.InterruptFlag). Run in a process that does not hold it (run_mission from
a script, `python -m stl_planner.mission_runner`), the handler raises the flag instead, and a
signal OSQP takes inside its solve is handed on by the MPC; one landing after OSQP's last look
at its flag is lost.
"""
from __future__ import annotations

import argparse
import contextlib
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
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from crazyflie_sim.sim_node import PARAMETERS as SIM_PARAMETERS
from crazyflie_sim.sim_node import SimNode
from mpc_tracker.mpc_node import PARAMETERS as MPC_PARAMETERS
from mpc_tracker.mpc_node import MPCNode

from .analysis import RUN_INFO_TOPIC, STAMP_TOLERANCE_S, BagError, flight_metrics, metric_topics, read_bag
from .analyze import verdict_line
from .boundary import Rejected, mission_digest, parse_start_record
from .mission import MissionError, load_mission, mission_from_yaml, resolve_mission
from .planner_node import PARAMETERS as PLANNER_PARAMETERS
from .planner_node import PlannerNode
from .recorder import Recorder
from ros_common.interrupts import InterruptFlag
from ros_common.naming import DEFAULT_ROBOT_NAME
from ros_common.node import NodeWithoutPublisherEvents, shutdown, stderr_is_a_file
from ros_common.params import ParameterError, coerce

EXIT_CODES = {"satisfied": 0, "violated": 1, "undecided": 3}
VEHICLE_PLANNER_EXECUTORS = ("auto", "shared", "thread", "process")   # one vehicle's (run_mission)
PLANNER_EXECUTORS = VEHICLE_PLANNER_EXECUTORS + ("vehicle",)           # vehicle: fleets only (fleet.py)
PROCESS_START_TIMEOUT_S = 60.0   # process: its interpreter, CasADi and the NLP build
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
those of the mission flown last. With --fleet the report is the fleet's: the same fields for the
whole run (satisfied only if every vehicle's mission is and no two came closer than separation_m),
plus `vehicles` (each vehicle's report, with its `namespace`), `separation_m` and
`min_separation_m` (from the recorded poses); see stl_planner/fleet.py."""


def topic_counts(entities) -> dict:
    """topic -> how many of `entities` (publishers or subscriptions) are on it."""
    out: dict = {}
    for entity in entities:
        out[entity.topic_name] = out.get(entity.topic_name, 0) + 1
    return out


def unmatched_topics(nodes, remote_publishers: dict | None = None, remote_subscriptions: dict | None = None) -> list:
    """The topics on which an entity of `nodes` is not yet matched to every peer it will have,
    sorted: each of their publishers to every subscription of `nodes` on its topic plus
    remote_subscriptions[topic] in other processes, and each subscription on a topic of
    remote_publishers to every publisher of `nodes` on it plus that many elsewhere. The one
    count of every wait for discovery: within a flight's process, for planner processes, for
    vehicle processes, and in a vehicle's process for the rest of its fleet."""
    remote_publishers, remote_subscriptions = remote_publishers or {}, remote_subscriptions or {}
    pubs = [p for node in nodes for p in node.publishers]
    subs = [s for node in nodes for s in node.subscriptions]
    local_pubs, local_subs = topic_counts(pubs), topic_counts(subs)
    missing = {p.topic_name for p in pubs if p.topic_name in local_subs or p.topic_name in remote_subscriptions
               if p.get_subscription_count() < local_subs.get(p.topic_name, 0)
               + remote_subscriptions.get(p.topic_name, 0)}
    missing |= {s.topic_name for s in subs if s.topic_name in remote_publishers
                if s.get_publisher_count() < local_pubs.get(s.topic_name, 0) + remote_publishers[s.topic_name]}
    return sorted(missing)


def _wait_for_discovery(executor, nodes, timeout: float = 20.0, stop: InterruptFlag | None = None):
    """Until every publisher of ours is matched by every subscription of ours on its topic
    (or an interrupt arrives)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not unmatched_topics(nodes) or (stop is not None and stop.is_set()):
            return
        executor.spin_once(timeout_sec=0.01)
    raise RuntimeError(f"DDS discovery incomplete after {timeout:g} s: {', '.join(unmatched_topics(nodes))}")


# The flight's executor (stl-mission --executor): "single", rclpy's SingleThreadedExecutor, which
# builds its wait set over every entity of every node at each wait (most of a lockstep flight's
# time is that, doc/benchmark_log.md "The whole loop"); "events", rclpy.experimental.EventsExecutor, which is
# handed each event as it happens: the same lockstep flight (test_runner_executors), 1.5-1.9x
# faster here. "auto", the default: events in lockstep, where its flights are those of the single
# executor message for message; single in real time, where which callback waits for which
# decides the flight, and the package's nodes (`ros2 run`) spin a SingleThreadedExecutor too.
# It is experimental in Jazzy, with open crash reports when entities it holds are destroyed
# (ros2/rclpy#1644): a flight takes its nodes off it first (release_nodes).
FLIGHT_EXECUTORS = ("auto", "single", "events")
DEFAULT_EXECUTOR = "auto"


def checked_executor(kind: str, lockstep: bool) -> str:
    """The executor kind a flight spins ("single" or "events"; "auto" resolved by `lockstep`);
    ValueError naming FLIGHT_EXECUTORS for any other."""
    if kind not in FLIGHT_EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(FLIGHT_EXECUTORS)}, got {kind!r}")
    if kind == "auto":
        return "events" if lockstep else "single"
    return kind


def flight_executor(kind: str, context):
    """The executor that spins a flight's nodes: kind "single" or "events" (checked_executor's)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        # it enables faulthandler on sys.stderr, which fails where that is no file (a notebook,
        # pytest's capsys: io.UnsupportedOperation): a crash's traceback goes to the process's
        # own stderr then
        with contextlib.nullcontext() if stderr_is_a_file() else contextlib.redirect_stderr(sys.__stderr__):
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class PlannerThread:
    """A node spun by an executor of its own in a thread of its own (see the module docstring)."""

    def __init__(self, context, node):
        self.node = node
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self.failure: BaseException | None = None
        self.thread = threading.Thread(target=self._spin, name="planner_executor", daemon=True)

    def _spin(self):
        try:
            while not self._stop.is_set() and self.executor.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        except Exception as err:      # handed to the main thread by stop(), not lost in this one
            self.failure = err

    def start(self) -> "PlannerThread":
        self.thread.start()
        return self

    def halt(self, timeout: float = 10.0):
        """Stop spinning and wait for the thread, without judging how it ended (error paths)."""
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout)

    def stop(self, timeout: float = 10.0):
        """Stop spinning (a solve under way finishes first: IPOPT's max_wall_time bounds it, or
        with planner_node's solve_deadline_clock ros its iteration limit)."""
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout)
        if self.thread.is_alive():
            raise RuntimeError(f"the planner's executor did not stop within {timeout:g} s")
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        if self.failure is not None:
            raise RuntimeError(f"the planner's executor failed: {type(self.failure).__name__}: "
                               f"{self.failure}") from self.failure


class PlannerWatch(NodeWithoutPublisherEvents):
    """What the runner needs to know of a planner_node in another process: the mission it flies
    (the latched mission_active) and that mission's time 0 (the latched mission_start record).
    Not its /diagnostics: every node's status goes there (a fleet's MPCs at 50 Hz each), and
    every watch made a Python message of each one."""

    def __init__(self, mission, robot: str = DEFAULT_ROBOT_NAME, **kwargs):
        super().__init__("planner_watch", **kwargs)
        self.mission = mission
        self.announced, self.digest, self.records = 0, None, {}
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, f"/{robot}/stl_plan/mission_active", self._on_mission, latched)
        self.create_subscription(String, f"/{robot}/stl_plan/mission_start", self._on_start, latched)

    def _on_mission(self, msg: String):
        try:
            self.mission = mission_from_yaml(msg.data, "/stl_plan/mission_active")
        except MissionError as err:     # the planner accepted it, so this is not expected
            self.get_logger().error(f"cannot read the planner's mission: {err}")
            return
        self.announced += 1
        self.digest = mission_digest(msg.data)

    def _on_start(self, msg: String):
        try:
            record = parse_start_record(msg.data)
        except Rejected as err:          # the planner wrote it, so this is not expected
            self.get_logger().error(f"cannot read the planner's mission start: {err}")
            return
        self.records[record["seq"]] = record     # (mpc_node latches the last record too)

    @property
    def mission_start(self) -> float | None:
        """The time 0 of the mission announced last, once its start is recorded: the latest
        record, if it is of that text and no older than the announcements heard (the planner
        numbers its missions 1, 2, ...; the same text sent again waits for its own start)."""
        if not self.records:
            return None
        latest = self.records[max(self.records)]
        if latest["mission_sha256"] != self.digest or latest["seq"] < self.announced:
            return None
        return latest["start_s"]


class PlannerProcess:
    """planner_node as a process of its own (python -m stl_planner.executables planner_node), in the same
    ROS domain (in `namespace`, a fleet's vehicle), its parameters from a parameter file (typed as YAML)."""

    def __init__(self, parameters: dict, domain_id: int, namespace: str | None = None):
        import yaml

        self.workdir = Path(tempfile.mkdtemp(prefix="stl_planner_params_"))
        self.params_file = self.workdir / "planner_params.yaml"
        # (/**: the one node of the process, in whichever namespace)
        self.params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}))
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
        scope = ["-r", f"__ns:=/{namespace}"] if namespace else []
        self.proc = subprocess.Popen([sys.executable, "-m", "stl_planner.executables", "planner_node", "--ros-args",
                                      *scope, "--params-file", str(self.params_file)], env=env)

    def check(self):
        code = self.proc.poll()
        if code is not None:
            raise RuntimeError(f"planner_node (process {self.proc.pid}) exited with status {code}")

    def stop(self, timeout: float = 10.0, grace: float = 0.0):
        """SIGINT (a clean ROS shutdown), then SIGKILL if it does not end within `timeout`.
        grace: first give it this long to end by itself (a terminal's Ctrl-C reached it too)."""
        stop_processes([self], timeout, grace)


def stop_processes(children: list, timeout: float = 10.0, grace: float = 0.0):
    """PlannerProcess.stop of several at once: one grace period shared by all, then SIGINT to
    every one still running, then each one's wait (SIGKILL after `timeout`). One after the other,
    a fleet's three planners took 8 s to end after a SIGINT sent to stl-mission alone."""
    deadline = time.monotonic() + grace
    for child in children:
        try:
            child.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    running = [child for child in children if child.proc.poll() is None]
    for child in running:
        child.proc.send_signal(signal.SIGINT)
    for child in running:
        try:
            child.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            child.proc.kill()
            child.proc.wait(timeout)
    for child in children:
        shutil.rmtree(child.workdir, ignore_errors=True)


def _wait_for_processes(executor, recorder, nodes, children: dict, stop: InterruptFlag,
                        timeout: float = PROCESS_START_TIMEOUT_S):
    """Until every planner process (children: namespace -> PlannerProcess) has latched its
    mission and hears its odometry and the clock: each of our publishers (`nodes`: this
    process's) on /<namespace>/odom has a subscription more than ours, on /clock one per process."""
    listeners = {"/clock": len(children), **{f"/{ns}/odom": 1 for ns in children}}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if stop.is_set():                     # a terminal's Ctrl-C reaches the children too
            return
        for child in children.values():
            child.check()
        if (all(recorder.counts[f"/{ns}/stl_plan/mission_active"] > 0 for ns in children)
                and not unmatched_topics(nodes, remote_subscriptions=listeners)):
            return
    raise RuntimeError(f"the planner process{'es were' if len(children) > 1 else ' was'} not ready "
                       f"after {timeout:g} s")


def start_when_recorded(executor, recorder, latched: list, sims: list, stop: InterruptFlag, timeout: float = 10.0):
    """Spin until the latched topics are in the bag (recorded before anything moves, so a
    replay has them), then start the simulators (unless interrupted)."""
    deadline = time.monotonic() + timeout
    while not stop.is_set() and any(recorder.counts[t] == 0 for t in latched) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    if not stop.is_set():
        for sim in sims:
            sim.start()


INTERRUPT_POLL_S = 0.01   # wall seconds between the flight loop's looks for a held Ctrl-C


def fly_until_covered(executor, recorder, planners: dict, stop: InterruptFlag, wall_timeout: float | None,
                      keep_going=None) -> tuple[float, float | None]:
    """Spin the flight until the recorded poses of every vehicle (planners: namespace -> its
    planner, or a PlannerWatch) cover its mission, from the planner's mission_start over the
    mission's horizon (so the report can judge all of it); or until an interrupt (stop.is_set(),
    or a KeyboardInterrupt out of a callback), or keep_going() is false (it may raise instead,
    to say why). TimeoutError after wall_timeout seconds. Returns (the wall time flown [s], the
    earliest mission start [ROS s], None if no mission started)."""
    wall_start = time.monotonic()
    first_start = None
    while not stop.is_set(at_most_every=INTERRUPT_POLL_S):
        try:
            executor.spin_once(timeout_sec=0.1)
        except KeyboardInterrupt:         # an interrupt raised from inside a callback
            stop.set()
            break
        if keep_going is not None and not keep_going():
            break
        if wall_timeout is not None and time.monotonic() - wall_start > wall_timeout:
            raise TimeoutError(f"the mission did not finish within {wall_timeout:g} s of wall time")
        starts = {ns: planner.mission_start for ns, planner in planners.items()}
        if any(t0 is None for t0 in starts.values()):
            continue
        first_start = min(starts.values()) if first_start is None else first_start
        if all(recorder.last_stamp.get(f"/{ns}/pose", -math.inf)
               >= starts[ns] + planner.mission.horizon - STAMP_TOLERANCE_S for ns, planner in planners.items()):
            break
    return time.monotonic() - wall_start, first_start


def release_nodes(executor) -> None:
    """The executor lets go of its nodes before they are destroyed (an EventsExecutor that still
    holds a node's subscriptions when they are destroyed is what ros2/rclpy#1644 reports crash)."""
    if executor is None:
        return
    for node in executor.get_nodes():
        executor.remove_node(node)


def _drain(executor, recorder, others, idle_spins: int = 5, timeout: float = 1.0):
    """Record what is still on its way (the flight itself stops: only the recorder spins)."""
    for node in others:
        executor.remove_node(node)
    idle, deadline = 0, time.monotonic() + timeout
    while idle < idle_spins and time.monotonic() < deadline:
        before = sum(recorder.counts.values())
        executor.spin_once(timeout_sec=0.01)
        idle = idle + 1 if sum(recorder.counts.values()) == before else 0


def parse_node_params(items, specs: dict, flag: str) -> dict:
    """`NAME=VALUE` overrides of a node's parameters (`specs`: the node's PARAMETERS), typed as
    the node declares them (VALUE in YAML: `0.1`, `true`, `[1.0, 0, 0]`); ValueError naming the
    bad one."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        spec = specs.get(key)
        if not sep or spec is None:
            raise ValueError(f"{flag} {item}: expected NAME=VALUE with NAME one of {', '.join(sorted(specs))}")
        try:
            value = text if isinstance(spec.default, str) else yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"{flag} {item}: {text!r} is not a value") from None
        try:
            out[key] = coerce(key, value, spec)
        except ParameterError as err:
            raise ValueError(f"{flag} {item}: {err}") from None
    return out


def parse_planner_params(items) -> dict:
    return parse_node_params(items, PLANNER_PARAMETERS, "--planner-param")


def run_mission(mission_file, bag=None, lockstep: bool = True, realtime_factor: float = 1.0,
                report=None, spline: str = "catmull_rom", N: int = 0, altitude_2d: float = 0.5,
                domain_id: int | None = None, wall_timeout: float | None = None, quiet: bool = False,
                planner_params: dict | None = None, planner_executor: str = "auto",
                sim_params: dict | None = None, executor: str = DEFAULT_EXECUTOR) -> dict:
    """Fly `mission_file` and return the report (also written to `report` if given).

    planner_params: planner_node parameters to override (e.g. {"safety_margin": 0.1}).
    sim_params: sim_node parameters to override (e.g. {"wind": [0.5, 0, 0], "seed": 3}).
    planner_executor: "process", "thread", "shared" or "auto" (shared in lockstep, else process;
    see the module docstring).
    executor: the flight's executor, "single", "events" or "auto" (events in lockstep, else
    single; FLIGHT_EXECUTORS).
    SIGINT while this runs ends the flight (see the module docstring); the report then has
    `interrupted` true."""
    if planner_executor not in VEHICLE_PLANNER_EXECUTORS:
        raise ValueError(f"planner_executor must be one of {', '.join(VEHICLE_PLANNER_EXECUTORS)}, got {planner_executor!r}"
                         + (" (vehicle: for fleets)" if planner_executor == "vehicle" else ""))
    if planner_executor == "auto":
        planner_executor = "shared" if lockstep else "process"
    executor = checked_executor(executor, lockstep)
    path = resolve_mission(mission_file)
    mission = load_mission(path)
    start = world_start(mission.start, altitude_2d)

    def fly(ctx, bag_dir, stop, domain):
        return _fly(ctx, path, mission, start, bag_dir, lockstep, realtime_factor, spline, N,
                    altitude_2d, wall_timeout, planner_params, stop, planner_executor, domain, sim_params,
                    executor_kind=executor)

    return run_session(fly, bag, report, domain_id, quiet)


def world_start(start, altitude_2d: float) -> list:
    """A mission's start in the world: a 2D mission flies at altitude_2d."""
    return [float(x) for x in start] + ([float(altitude_2d)] if len(start) == 2 else [])


def run_session(fly, bag=None, report=None, domain_id: int | None = None, quiet: bool = False,
                summary=None) -> dict:
    """What every flight shares around `fly(ctx, bag_dir, stop, domain_id) -> report`: a ROS
    context, SIGINT as a flag (`stop`, an InterruptFlag) so every path out closes the bag, a fresh bag name
    if `bag` exists (a temporary bag without one), the report written to `report` and printed
    (`summary`, default print_summary)."""
    keep_bag = bag is not None
    bag_dir = Path(bag) if keep_bag else Path(tempfile.mkdtemp(prefix="stl_mission_")) / "bag"
    if bag_dir.exists():   # never overwrite a recording: take a fresh name beside it
        bag_dir = bag_dir.with_name(f"{bag_dir.name}_{time.strftime('%Y%m%d-%H%M%S')}")
        if not quiet:
            print(f"stl-mission: {bag} exists, recording to {bag_dir}")
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    domain = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    stop = InterruptFlag()
    previous = signal.getsignal(signal.SIGINT)
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        # from here on an interrupt only raises the flag: every path out closes the bag
        signal.signal(signal.SIGINT, stop.set)
        result = fly(ctx, bag_dir, stop, domain)
        result["bag"] = str(bag_dir) if keep_bag else None
        result["interrupted"] = stop.is_set()
        if report:
            Path(report).parent.mkdir(parents=True, exist_ok=True)
            Path(report).write_text(json.dumps(result, indent=1))
    finally:
        signal.signal(signal.SIGINT, previous)
        if not keep_bag:
            shutil.rmtree(bag_dir.parent, ignore_errors=True)
    if not quiet:
        (summary or print_summary)(result)
    return result


def _fly(ctx, path, mission, start, bag_dir, lockstep, realtime_factor, spline, N, altitude_2d,
         wall_timeout, planner_params, stop, planner_executor="shared", domain_id=0,
         sim_params=None, *, executor_kind: str) -> dict:
    mode = "lockstep" if lockstep else f"real time x{realtime_factor:g}"
    nodes, recorder, planner_thread, child, executor = [], None, None, None, None
    try:
        recorder = Recorder(bag_dir, context=ctx)
        sim = SimNode(context=ctx, parameter_overrides=sim_overrides(lockstep, realtime_factor, start, sim_params))
        nodes = [recorder, sim]
        mpc = MPCNode(context=ctx, parameter_overrides=mpc_overrides(lockstep, path))
        nodes.append(mpc)
        planner_values = planner_parameters(path, spline, N, altitude_2d, planner_params, lockstep)
        if planner_executor == "process":
            child = PlannerProcess(planner_values, domain_id)
            planner = PlannerWatch(mission, context=ctx)
        else:
            planner = PlannerNode(context=ctx, parameter_overrides=[
                Parameter(k, value=v) for k, v in planner_values.items()])
        nodes.append(planner)
        executor = flight_executor(executor_kind, ctx)
        for node in nodes:
            if node is not planner or planner_executor != "thread":   # a PlannerWatch spins here
                executor.add_node(node)
        if planner_executor == "thread":
            planner_thread = PlannerThread(ctx, planner).start()
        _wait_for_discovery(executor, nodes, stop=stop)
        if child is not None:
            _wait_for_processes(executor, recorder, nodes, {DEFAULT_ROBOT_NAME: child}, stop)
        start_when_recorded(executor, recorder, [f"/{DEFAULT_ROBOT_NAME}/stl_plan/mission_active"], [sim], stop)

        def planner_alive() -> bool:        # (a Ctrl-C from a terminal ends the child too)
            if child is not None:
                child.check()                 # raises if it exited
            # a planner thread that ended: its stop() below says why
            return planner_thread is None or planner_thread.thread.is_alive()

        wall, first_start = fly_until_covered(executor, recorder, {DEFAULT_ROBOT_NAME: planner}, stop,
                                              wall_timeout, planner_alive)
        if planner_thread is not None:
            planner_thread, stopping = None, planner_thread
            stopping.stop()
        if child is not None:
            child.stop(grace=2.0 if stop.is_set() else 0.0)
        _drain(executor, recorder, [n for n in nodes if n is not recorder and n in executor.get_nodes()])
        flown = sim.sim.time - (first_start if first_start is not None else sim.sim.time)
        info = {"wall_time_s": wall, "real_time_factor": flown / wall if wall > 0 and flown > 0 else None,
                "time_mode": mode, "planner_executor": planner_executor, "executor": executor_kind,
                "disturbances": sim.sim.config.disturbances.active()}
        write_run_info(recorder, RUN_INFO_TOPIC.format(name=DEFAULT_ROBOT_NAME), info)
    finally:
        if planner_thread is not None:          # an error on the way: stop it before anything else
            planner_thread.halt()
        if child is not None:
            child.stop()
        if recorder is not None:
            recorder.close()
        release_nodes(executor)
        for node in nodes:
            node.destroy_node()
        shutdown(context=ctx)
    topics, first = metric_topics()
    return flight_metrics(read_bag(bag_dir, topics, first), fallback=mission)


def sim_overrides(lockstep: bool, realtime_factor: float, start, sim_params=None) -> list:
    """sim_node's parameters in a flight: started by the runner (autostart false) hovering at `start`."""
    return ([Parameter("lockstep", value=lockstep), Parameter("real_time_factor", value=float(realtime_factor)),
             Parameter("initial_position", value=[float(x) for x in start]),
             Parameter("start_hovering", value=True), Parameter("autostart", value=False)]
            + [Parameter(k, value=v) for k, v in (sim_params or {}).items()])


def mpc_overrides(lockstep: bool, path) -> list:
    return [Parameter("use_sim_time", value=True), Parameter("run_on_odometry", value=lockstep),
            Parameter("mission", value=str(path))]


def planner_parameters(path, spline, N, altitude_2d, planner_params=None, lockstep: bool = False) -> dict:
    """planner_node's parameters in a flight; a fresh run: no recorded mission start to wait for
    (resume_wait_s 0). In lockstep the solve deadline is in simulated time (solve_deadline_clock
    ros): which replans are in time then does not depend on how busy the machine is, and the
    same run flies the same flight."""
    return {"use_sim_time": True, "mission": str(path), "spline": spline, "N": int(N),
            "altitude_2d": float(altitude_2d), "resume_wait_s": 0.0,
            **({"solve_deadline_clock": "ros"} if lockstep else {}), **(planner_params or {})}


def write_run_info(recorder, topic: str, info: dict):
    """A JSON std_msgs/String written straight into the bag (analysis.RUN_INFO_TOPIC)."""
    raw = recorder.typestore.serialize_cdr(recorder.typestore.types["std_msgs/msg/String"](
        data=json.dumps(info)), "std_msgs/msg/String")
    recorder.write_unpublished(topic, "std_msgs/msg/String", raw)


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
          f"max {ms(r['mpc_solve_time_max_s'])}; tick interval p99 {ms(r.get('mpc_tick_interval_p99_s'))}, "
          f"max {ms(r.get('mpc_tick_interval_max_s'))}; RMS tracking error "
          f"{'-' if r['rms_tracking_error_m'] is None else format(r['rms_tracking_error_m'] * 1e3, '.1f') + ' mm'}",
          file=out)
    rtf = r["real_time_factor"]
    wall = r["wall_time_s"]
    print(f"  {r['flight_time_s']:.1f} s flown in {'-' if wall is None else format(wall, '.1f')} s wall "
          f"({'-' if rtf is None else format(rtf, '.1f')}x, {r['time_mode'] or '-'}, planner executor "
          f"{r.get('planner_executor') or '-'}{', events executor' if r.get('executor') == 'events' else ''})"
          + (f"; bag {r['bag']}" if r.get("bag") else ""), file=out)
    for m in r.get("missions", [])[:-1]:
        print(f"  earlier mission {verdict_line(m)} (replaced after {m['flight_time_s']:.1f} s)", file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-mission", description=__doc__.split("\n\n")[0], epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mission", nargs="?",
                    help="mission YAML file, or the name of a shipped mission (none with --fleet FILE)")
    ap.add_argument("--bag", help="record to this rosbag2 directory (MCAP)")
    time_mode = ap.add_mutually_exclusive_group()
    time_mode.add_argument("--lockstep", action="store_true", help="deterministic, as fast as possible (default)")
    time_mode.add_argument("--realtime", type=float, metavar="FACTOR", help="simulated time at FACTOR x wall time")
    ap.add_argument("--report", help="write the JSON report here")
    ap.add_argument("--spline", choices=("catmull_rom", "rest_to_rest"), default="catmull_rom")
    ap.add_argument("--N", type=int, default=0, help="control points (default 0: the mission's planner.N hint, else automatic)")
    ap.add_argument("--altitude", type=float, default=0.5, help="flight altitude of 2D missions [m]")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME=VALUE",
                    help="override a planner_node parameter (repeatable), e.g. safety_margin=0.1")
    ap.add_argument("--sim-param", action="append", default=[], metavar="NAME=VALUE",
                    help="override a sim_node parameter (repeatable), e.g. wind=[0.5,0,0] seed=3 "
                         "(disturbances: see `sim_node --help`)")
    ap.add_argument("--planner-executor", choices=PLANNER_EXECUTORS, default="auto",
                    help="process: planner_node in a process of its own, so nothing it does delays an "
                         "MPC tick or a simulator step; thread: in a thread of this process; shared: one "
                         "executor for all nodes (auto, the default: shared in lockstep, process in real time; --fleet: "
                         "not thread)")
    ap.add_argument("--executor", choices=FLIGHT_EXECUTORS, default=DEFAULT_EXECUTOR,
                    help="the executor that spins the flight's nodes: single (rclpy's "
                         "SingleThreadedExecutor), events (rclpy.experimental.EventsExecutor: the same "
                         "lockstep flights, faster; experimental in Jazzy) or auto (the default: events in "
                         "lockstep, single in real time)")
    ap.add_argument("--fleet", metavar="N|FILE",
                    help="several vehicles in one world (stl_planner/fleet.py): N copies of MISSION with "
                         "their starts spread, or a fleet file (namespace, mission, start per vehicle)")
    from .batch import add_arguments as add_batch_arguments, main as main_batch
    add_batch_arguments(ap)          # --batch FILE|DIR, --jobs J (stl_planner/batch.py)
    args = ap.parse_args(argv)
    if args.mission is None and args.fleet is None and not getattr(args, "batch", None):
        ap.error("the mission is required (or --fleet FILE)")
    if args.realtime is not None and not (math.isfinite(args.realtime) and args.realtime > 0):
        ap.error(f"--realtime {args.realtime}: expected a positive factor")
    # the MPC's own band, which a 2D mission keeps (mpc_node.limits_from_mission)
    floor, ceiling = MPC_PARAMETERS["workspace_min"].default[2], MPC_PARAMETERS["workspace_max"].default[2]
    if not floor < args.altitude <= ceiling:
        ap.error(f"--altitude {args.altitude}: a 2D mission flies above the floor, within the MPC's "
                 f"altitude band ({floor:g}, {ceiling:g}] m")
    try:
        overrides = parse_planner_params(args.planner_param)
        sim_overrides = parse_node_params(args.sim_param, SIM_PARAMETERS, "--sim-param")
    except ValueError as err:
        ap.error(str(err))
    if args.batch is not None:
        return main_batch(args, ap, sim_overrides, overrides)
    if args.jobs is not None:
        ap.error(f"--jobs {args.jobs}: parallel jobs are for --batch (one mission flies in one process)")
    if args.fleet is not None:
        return _main_fleet(ap, args, overrides, sim_overrides)
    if args.planner_executor == "vehicle":
        ap.error("--planner-executor vehicle: each vehicle of a fleet in a process of its own (give --fleet)")
    try:
        result = run_mission(args.mission, args.bag, lockstep=args.realtime is None,
                             realtime_factor=args.realtime or 1.0, report=args.report, spline=args.spline,
                             N=args.N, altitude_2d=args.altitude, planner_params=overrides,
                             planner_executor=args.planner_executor, sim_params=sim_overrides,
                             executor=args.executor)
    except (MissionError, ParameterError, BagError, TimeoutError, RuntimeError) as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_CODES[result["verdict"]]


def _main_fleet(ap, args, planner_params: dict, sim_params: dict) -> int:
    """stl-mission --fleet N|FILE (stl_planner/fleet.py): the fleet's verdict as the exit status."""
    from .fleet import FLEET_PLANNER_EXECUTORS, VEHICLE_IN_REAL_TIME, FleetError, fleet_argument, run_fleet

    if args.planner_executor not in FLEET_PLANNER_EXECUTORS:
        ap.error(f"--fleet: --planner-executor {args.planner_executor} is not offered for fleets "
                 f"(one of {', '.join(FLEET_PLANNER_EXECUTORS)})")
    if args.planner_executor == "vehicle" and args.realtime is not None:
        ap.error(f"--realtime: {VEHICLE_IN_REAL_TIME}")
    try:
        fleet = fleet_argument(args.fleet, args.mission, args.altitude)
    except (FleetError, MissionError) as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return EXIT_ERROR
    try:
        result = run_fleet(fleet, args.bag, lockstep=args.realtime is None, realtime_factor=args.realtime or 1.0,
                           report=args.report, spline=args.spline, N=args.N, altitude_2d=args.altitude,
                           planner_params=planner_params, sim_params=sim_params,
                           planner_executor=args.planner_executor, executor=args.executor)
    except (MissionError, ParameterError, BagError, TimeoutError, RuntimeError) as err:
        print(f"stl-mission: {err}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_CODES[result["verdict"]]


if __name__ == "__main__":
    sys.exit(main())
