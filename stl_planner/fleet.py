"""Fleets: several vehicles in one world, flown and judged together (issue 12).

    stl-mission --fleet config/fleets/three_many_target.yaml --bag runs/fleet --report runs/fleet.json
    stl-mission many_target_2d --fleet 3
    stl-analyze runs/fleet                 # per vehicle, plus the minimum pairwise distance

A fleet file (YAML, no duplicate keys):

    separation_m: 0.3                      # optional; planner_node's default separation_m
    vehicles:                              # one or more
      - {namespace: cf1, mission: many_target_2d, start: [-1.5, -1.5]}
      - {namespace: cf2, mission: ../missions/my_mission.yaml, start: [1.5, 1.5]}

`namespace` names the vehicle's topics (/cf2/pose, ...) and nodes (/cf2/sim_node, ...);
`mission` is a shipped mission's name or a file (relative to the fleet file); `start`
(optional, the mission's dimensions) replaces the mission's start. A start must lie in its
mission's workspace, outside its always-avoid regions, and at least separation_m from every
other vehicle's start (2D missions fly at the runner's altitude). `--fleet N` flies N copies of
one mission, cf1..cfN: vehicle k starts at the mission's start turned by k * 360/N degrees about
the workspace centre (in the horizontal plane), pulled toward the centre as far as needed to
stay inside the workspace (spread_starts).

Each vehicle gets its own sim_node, mpc_node and planner_node in its namespace (the planner's
`peers` are the other namespaces, `separation_m` the fleet's; the k-th simulator (from 0) the
sim_node parameters given with seed + k, so that disturbances differ between vehicles and still
repeat), all recorded to one bag. Where they spin (`--planner-executor`):
* shared (the default in lockstep): every node on one executor, the same flight every run;
* process (the default in real time): each planner_node a process of its own, as a single
  vehicle's in real time, so that no replan holds up an MPC tick: on one executor the shipped
  fleet's ticks came up to 0.7-1.1 s apart in real time;
* vehicle (lockstep only): each vehicle's three nodes a process of their own (stl_planner/fleet_vehicle.py),
  the recorder and FleetClock in stl-mission's: the vehicles' loops and replans run on every
  core, the barrier below still holds them in lockstep, and the shipped fleet flies faster
  (README, "Fleets"). The MPC and the planner of such a vehicle take their time from its own
  simulator's clock (in lockstep never more than the round in progress ahead of /clock), and
  the recorder logs its topics at that time. A peer's plan reaches a planner over DDS from
  another process, a round sooner or later by how the processes were scheduled, so two runs
  differ in their replans and what they fly (README, "Fleets"), each judged by the same exact
  monitor.
Threads are not offered for fleets.

One /clock (FleetClock): every sim_node publishes its clock on /<ns>/sim_clock instead (a
remapping: no sim_node publishes a competing /clock), and FleetClock publishes /clock as the
earliest of them, so time never runs ahead of a vehicle and never jumps back. The MPCs'
commands (/<ns>/cmd_vel_legacy, recorded as ever) reach their simulators through FleetClock
(/<ns>/fleet/cmd_vel_legacy). In lockstep it is the barrier: a simulator advances on each
command it receives, so every round of commands goes through only once every vehicle has sent
its own, and all of them advance together; without it the vehicles' loops would drift apart by
however many steps the executor happened to serve one more often, and one clock could not be
every vehicle's time. In real time only the first round is held: a simulator's clock starts
at its first command (wait_for_first_command), so the simulators start theirs together even
when the nodes come up seconds apart (a launch file), and then run on the wall clock. In lockstep
stl-mission scales the simulators' lockstep_timeout_s (advance anyway without a command) by the
number of vehicles, unless it is given: one round waits for every planner's replan on the one
executor.

The fleet report keeps the single-vehicle fields for the whole run (`satisfied` only if every
vehicle's mission is satisfied and no two vehicles came closer than separation_m; `verdict` the
worst vehicle's, violated as well if the separation was; robustness and clearances the smallest;
solve-time, tick and tracking figures the worst vehicle's; replans summed) and adds `vehicles`
(each vehicle's report, with its `namespace`), `separation_m` with `separation_source`
(fleet_analysis.recorded_separation), `min_separation_m` (from the
recorded poses, every pair at the same moments) with `min_separation_pair`/`_time_s`, and
`separation_ok`.
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from geometry_msgs.msg import Twist
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ros_common.node import NodeWithoutPublisherEvents, run_node
from ros_common.params import ParameterError, Spec, declare

from . import spec as stl
from .analysis import read_bag
from .fleet_analysis import FLEET_INFO_TOPIC, fleet_metrics, fleet_topics, print_fleet_summary
from .fleet_vehicle import START_LINE
from .mission import Mission, MissionError, UniqueKeyLoader, load_mission, resolve_mission
from .recorder import Recorder, leading_time
from .separation import DEFAULT_SEPARATION_M

FLEET_FIELDS = ("vehicles", "separation_m")
VEHICLE_FIELDS = ("namespace", "mission", "start")
NAMESPACE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
MAX_VEHICLES = 16
# where the planners run (stl-mission --planner-executor); not in threads: each would still share
# this process's interpreter with every MPC and simulator
FLEET_PLANNER_EXECUTORS = ("auto", "shared", "process", "vehicle")
VEHICLE_IN_REAL_TIME = ("planner executor vehicle is for lockstep: in real time a vehicle's replans would hold up its "
                        "own MPC (ticks up to 1.9 s apart in a run of the shipped fleet); real time takes process")
SIM_CLOCK = "sim_clock"                       # /<ns>/sim_clock: a fleet sim_node's own clock
CONTROLLER_COMMAND = "controller/cmd_vel_legacy"   # sim_node's name for its MPC's own commands (lockstep_barrier)
GATED_COMMAND = "fleet/cmd_vel_legacy"        # /<ns>/fleet/cmd_vel_legacy: lockstep commands let through


class FleetError(ValueError):
    """A fleet that cannot be flown: str() names the file, the field and why."""


@dataclass(frozen=True)
class Vehicle:
    namespace: str
    mission_path: Path
    mission: Mission              # its start replaced by the fleet's


@dataclass(frozen=True)
class Fleet:
    name: str
    vehicles: tuple
    separation_m: float = DEFAULT_SEPARATION_M
    source: str = "<fleet>"

    @property
    def namespaces(self) -> list:
        return [v.namespace for v in self.vehicles]


def _short(value, n: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= n else text[:n - 3] + "..."


def _numbers(where: str, value, dim: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                   for v in value):
        raise FleetError(f"{where}: expected a list of {dim} numbers, got {_short(value)}")
    vec = np.array(value, float)
    if vec.shape != (dim,):
        raise FleetError(f"{where}: expected {dim} numbers (the mission is {dim}D), got {len(vec)}")
    if not np.all(np.isfinite(vec)):
        raise FleetError(f"{where}: numbers must be finite, got {_short(value)}")
    return vec


def obstacles(mission: Mission) -> dict:
    """The mission's always-avoid regions (top-level G !region conjuncts), by name."""
    _, avoid = stl.split_avoidance(mission.fragment)
    return {a.region: mission.regions[a.region] for t in avoid for a in stl.atoms(t.state)}


def check_start(where: str, mission: Mission, start: np.ndarray) -> None:
    ws = mission.workspace
    if not np.all((start >= ws.lo) & (start <= ws.hi)):
        raise FleetError(f"{where}: {start.tolist()} is outside the workspace of {mission.name} "
                         f"({ws.lo.tolist()}..{ws.hi.tolist()})")
    for name, box in obstacles(mission).items():
        if np.all((start >= box.lo) & (start <= box.hi)):
            raise FleetError(f"{where}: {start.tolist()} is inside {mission.name}'s obstacle {name}")


def _world(vehicle: Vehicle, altitude_2d: float) -> np.ndarray:
    s = vehicle.mission.start
    return np.append(s, altitude_2d) if len(s) == 2 else s


def check_fleet(fleet: Fleet, altitude_2d: float = 0.5) -> Fleet:
    """Every pair of starts at least separation_m apart (in the world: 2D missions at altitude_2d)."""
    vs = fleet.vehicles
    for i in range(len(vs)):
        for j in range(i + 1, len(vs)):
            d = float(np.linalg.norm(_world(vs[i], altitude_2d) - _world(vs[j], altitude_2d)))
            if d < fleet.separation_m:
                raise FleetError(f"{fleet.source}: vehicles: {vs[i].namespace} and {vs[j].namespace} start "
                                 f"{d:.3g} m apart, closer than separation_m {fleet.separation_m:g} m")
    return fleet


def fleet_from_dict(data, source: str = "<fleet>", base: Path | None = None,
                    altitude_2d: float = 0.5, name: str = "fleet") -> Fleet:
    """A fleet from its YAML document (see the module docstring); FleetError with the reason."""
    if not isinstance(data, dict):
        raise FleetError(f"{source}: (top level): expected a mapping with fields {', '.join(FLEET_FIELDS)}")
    unknown = sorted(str(k) for k in set(data) - set(FLEET_FIELDS))
    if unknown:
        raise FleetError(f"{source}: {unknown[0][:40]}: unknown field (allowed: {', '.join(FLEET_FIELDS)})")
    sep = data.get("separation_m", DEFAULT_SEPARATION_M)
    if isinstance(sep, bool) or not isinstance(sep, (int, float)) or not (math.isfinite(sep) and sep > 0):
        raise FleetError(f"{source}: separation_m: expected a positive number of metres, got {_short(sep)}")
    raw = data.get("vehicles")
    if not isinstance(raw, list) or not raw:
        raise FleetError(f"{source}: vehicles: expected a non-empty list of "
                         f"{{namespace, mission, start}}, got {_short(raw)}")
    if len(raw) > MAX_VEHICLES:
        raise FleetError(f"{source}: vehicles: {len(raw)} vehicles, at most {MAX_VEHICLES}")
    vehicles, seen = [], set()
    for k, entry in enumerate(raw):
        where = f"{source}: vehicles[{k}]"
        if not isinstance(entry, dict):
            raise FleetError(f"{where}: expected a mapping with namespace, mission and start, got {_short(entry)}")
        extra = sorted(str(key) for key in set(entry) - set(VEHICLE_FIELDS))
        if extra:
            raise FleetError(f"{where}: {extra[0][:40]}: unknown field (allowed: {', '.join(VEHICLE_FIELDS)})")
        for key in ("namespace", "mission"):
            if key not in entry:
                raise FleetError(f"{where}: {key}: missing required field")
        ns = entry["namespace"]
        if not isinstance(ns, str) or not NAMESPACE.match(ns):
            raise FleetError(f"{where}: namespace: expected a name of letters, digits and _ (not starting "
                             f"with a digit), got {_short(ns)}")
        if ns in seen:
            raise FleetError(f"{where}: namespace: {ns} is given twice")
        seen.add(ns)
        if not isinstance(entry["mission"], str) or not entry["mission"]:
            raise FleetError(f"{where}: mission: expected a mission file or a shipped mission's name, "
                             f"got {_short(entry['mission'])}")
        mission_path = Path(entry["mission"])
        if base is not None and not mission_path.is_absolute() and (base / mission_path).exists():
            mission_path = base / mission_path
        try:
            mission_path = resolve_mission(mission_path)
            mission = load_mission(mission_path)
        except MissionError as err:
            raise FleetError(f"{where}: mission: {err}") from None
        except ValueError as err:            # e.g. an embedded NUL byte in the name
            raise FleetError(f"{where}: mission: not a usable file name: {err}") from None
        if entry.get("start") is not None:
            start = _numbers(f"{where}: start", entry["start"], mission.dim)
            check_start(f"{where}: start", mission, start)
            mission = replace(mission, start=start)
        else:
            check_start(f"{where}: start (the mission's)", mission, mission.start)
        vehicles.append(Vehicle(ns, mission_path, mission))
    return check_fleet(Fleet(name, tuple(vehicles), float(sep), source), altitude_2d)


def load_fleet(path, altitude_2d: float = 0.5) -> Fleet:
    """Read and validate a fleet file; FleetError with the reason (a missing or unreadable file
    too)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise FleetError(f"{path}: (file): cannot read it ({type(err).__name__}: {err})") from None
    try:
        data = yaml.load(text, Loader=UniqueKeyLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or "not valid YAML"
        raise FleetError(f"{path}: (yaml): {problem}{where}") from None
    return fleet_from_dict(data, str(path), path.parent, altitude_2d, path.stem)


def spread_starts(mission: Mission, n: int) -> list:
    """n starts for copies of `mission`: its start turned by k * 360/n degrees (k = 0..n-1) about
    the workspace centre in the x-y plane, each pulled toward the centre as far as needed to lie
    inside the workspace (z, of 3D missions, kept)."""
    ws = mission.workspace
    centre, half = ws.center, 0.5 * (ws.hi - ws.lo)
    offset = mission.start[:2] - centre[:2]
    out = []
    for k in range(n):
        a = 2 * math.pi * k / n
        d = np.array([math.cos(a) * offset[0] - math.sin(a) * offset[1],
                      math.sin(a) * offset[0] + math.cos(a) * offset[1]])
        scale = min([1.0] + [half[i] / abs(d[i]) for i in range(2) if abs(d[i]) > half[i]])
        start = mission.start.copy()
        start[:2] = centre[:2] + d * scale
        out.append(np.clip(start, ws.lo, ws.hi))
    return out


def copies(mission_file, n: int, separation_m: float = DEFAULT_SEPARATION_M,
           altitude_2d: float = 0.5) -> Fleet:
    """`--fleet N`: n copies of one mission, cf1..cfn, their starts spread (spread_starts)."""
    if not 1 <= n <= MAX_VEHICLES:
        raise FleetError(f"--fleet {n}: expected 1 to {MAX_VEHICLES} vehicles")
    path = resolve_mission(mission_file)
    mission = load_mission(path)
    vehicles = []
    for k, start in enumerate(spread_starts(mission, n)):
        check_start(f"--fleet {n}: cf{k + 1}'s start", mission, start)
        vehicles.append(Vehicle(f"cf{k + 1}", path, replace(mission, start=start)))
    return check_fleet(Fleet(f"{mission.name}_x{n}", tuple(vehicles), separation_m, f"--fleet {n}"),
                       altitude_2d)


def fleet_argument(value: str, mission_file=None, altitude_2d: float = 0.5) -> Fleet:
    """The value of --fleet: a number of copies of `mission_file`, or a fleet file."""
    if re.fullmatch(r"[+-]?\d+", value.strip()):      # a count, even one out of range
        if mission_file is None:
            raise FleetError(f"--fleet {value}: give the mission to copy (stl-mission MISSION --fleet N)")
        return copies(mission_file, int(value), altitude_2d=altitude_2d)
    if mission_file is not None:
        raise FleetError(f"--fleet {value}: a fleet file names every vehicle's mission; give no MISSION")
    return load_fleet(value, altitude_2d)


# ---------------------------------------------------------------------------- ROS: the flight
PARAMETERS = {      # FleetClock's, as a node of its own (python -m stl_planner.fleet; fleet.launch.py)
    "namespaces": Spec("cf1", "the fleet's namespaces, comma-separated: /<ns>/sim_clock and "
                              "/<ns>/cmd_vel_legacy in, /<ns>/fleet/cmd_vel_legacy out",
                       read_only="the fleet is fixed at start-up"),
    "lockstep": Spec(True, "hold every vehicle's command until each vehicle has sent its own (false: "
                           "only the first ones, so that the simulators start their clocks together)",
                     read_only="the fleet is fixed at start-up"),
}


class FleetClock(NodeWithoutPublisherEvents):
    """The fleet's one /clock, and in lockstep its barrier (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("fleet_clock", **kwargs)
        p = declare(self, PARAMETERS)
        namespaces = [n.strip() for n in p["namespaces"].split(",") if n.strip()]
        bad = [n for n in namespaces if not NAMESPACE.match(n)]
        if bad or not namespaces or len(set(namespaces)) != len(namespaces):
            raise ParameterError(f"parameter namespaces: expected distinct names of letters, digits "
                                 f"and _, comma-separated, got {p['namespaces']!r}")
        lockstep = p["lockstep"]
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)   # sim_node's
        self.clock_pub = self.create_publisher(Clock, "/clock", qos)
        self.times: dict = {ns: None for ns in namespaces}
        self.now_ns = -1
        self.steps = 0
        # both taken and passed on serialised (raw): no message made or converted in Python, on
        # the path of every lockstep round
        for ns in namespaces:
            self.create_subscription(Clock, f"/{ns}/{SIM_CLOCK}",
                                     lambda raw, ns=ns: self.on_clock(ns, raw), qos, raw=True)
        self.lockstep = lockstep
        self.released = False       # real time: the first round went through, the rest passes
        self.gated: dict = {}
        self.pending: dict = {}
        for ns in namespaces:
            self.gated[ns] = self.create_publisher(Twist, f"/{ns}/{GATED_COMMAND}", qos)
            self.create_subscription(Twist, f"/{ns}/cmd_vel_legacy",
                                     lambda raw, ns=ns: self.on_command(ns, raw), qos, raw=True)

    def on_clock(self, ns: str, raw: bytes):
        """raw: a serialised rosgraph_msgs/Clock of vehicle `ns`."""
        sec, nanosec = leading_time(raw)
        self.times[ns] = sec * 1_000_000_000 + nanosec
        if any(t is None for t in self.times.values()):
            return
        earliest = min(self.times.values())
        if earliest > self.now_ns:
            self.now_ns = earliest
            out = Clock()
            out.clock.sec, out.clock.nanosec = divmod(earliest, 1_000_000_000)
            self.clock_pub.publish(out)

    def on_command(self, ns: str, msg: bytes):
        """msg: a serialised geometry_msgs/Twist of vehicle `ns`, passed on as it is."""
        if self.released:
            self.gated[ns].publish(msg)
            return
        self.pending[ns] = msg          # a second one before the others: the newer counts
        if len(self.pending) < len(self.gated):
            return
        pending, self.pending = self.pending, {}
        for name, cmd in pending.items():
            self.gated[name].publish(cmd)
        self.steps += 1
        self.released = not self.lockstep


def vehicle_parameters(fleet: Fleet, k: int, lockstep: bool, realtime_factor: float, spline: str, N: int,
                       altitude_2d: float, planner_params=None, sim_params=None) -> dict:
    """The k-th vehicle's node parameters, {"sim": ..., "mpc": ..., "planner": ...}, each
    name -> value (the same whether its nodes spin here or in a process of their own)."""
    from crazyflie_sim.sim_node import PARAMETERS as SIM_PARAMETERS

    from .mission_runner import mpc_overrides, planner_parameters, sim_overrides, world_start

    v, namespaces = fleet.vehicles[k], fleet.namespaces
    # the k-th vehicle's disturbances from seed + k: its own gusts and noise, still repeatable
    seeded = {**(sim_params or {}), "seed": (sim_params or {}).get("seed", SIM_PARAMETERS["seed"].default) + k}
    if lockstep:    # a round waits for every planner's replan
        seeded.setdefault("lockstep_timeout_s", SIM_PARAMETERS["lockstep_timeout_s"].default * len(namespaces))
    sim = sim_overrides(lockstep, realtime_factor, world_start(v.mission.start, altitude_2d), seeded)
    barrier = {"lockstep_barrier": True} if lockstep else {}     # (sim_node: the timeout behind FleetClock)
    return {"sim": {**barrier, **{p.name: p.value for p in sim}},     # (a --sim-param of the same name wins)
            "mpc": {p.name: p.value for p in mpc_overrides(lockstep, v.mission_path)},
            "planner": {**planner_parameters(v.mission_path, spline, N, altitude_2d, planner_params, lockstep),
                        "peers": ",".join(p for p in namespaces if p != v.namespace),
                        "separation_m": fleet.separation_m}}


def sim_remappings(ns: str) -> list:
    """(from, to) topic remappings of a fleet vehicle's sim_node (stl-mission and fleet.launch.py):
    its clock on /<ns>/sim_clock, its commands from FleetClock, and its MPC's own commands, before
    FleetClock, as controller/cmd_vel_legacy (sim_node's lockstep_barrier). The first is also an
    MPC's and a planner's that take their time from their own simulator."""
    return [("/clock", f"/{ns}/{SIM_CLOCK}"), (f"/{ns}/cmd_vel_legacy", f"/{ns}/{GATED_COMMAND}"),
            (f"/{ns}/{CONTROLLER_COMMAND}", f"/{ns}/cmd_vel_legacy")]


def vehicle_nodes(ctx, ns: str, values: dict, with_planner: bool = True, own_clock: bool = False) -> list:
    """[sim_node, mpc_node(, planner_node)] of vehicle `ns`, with `values` (vehicle_parameters):
    the simulator's clock on /<ns>/sim_clock and its commands from FleetClock (the module
    docstring). own_clock: the MPC and the planner take their time from /<ns>/sim_clock too, not
    from FleetClock's /clock (a vehicle in a process of its own: in lockstep the two differ by at
    most the round in progress, and the fleet's /clock need not cross to every process)."""
    from rclpy.parameter import Parameter

    from crazyflie_sim.sim_node import SimNode
    from mpc_tracker.mpc_node import MPCNode

    from .planner_node import PlannerNode

    def overrides(which):
        return [Parameter(k, value=val) for k, val in values[which].items()]

    def rules(remappings):
        return [arg for source, target in remappings for arg in ("-r", f"{source}:={target}")]

    scope = ["--ros-args", "-r", f"__ns:=/{ns}"]
    remaps = sim_remappings(ns)
    nodes = [SimNode(context=ctx, cli_args=scope + rules(remaps), parameter_overrides=overrides("sim"))]
    clocked = scope + (rules(remaps[:1]) if own_clock else [])       # (its /clock: /<ns>/sim_clock)
    nodes.append(MPCNode(context=ctx, cli_args=clocked, parameter_overrides=overrides("mpc")))
    if with_planner:
        nodes.append(PlannerNode(context=ctx, cli_args=clocked, parameter_overrides=overrides("planner")))
    return nodes


class VehicleProcess:
    """A vehicle's three nodes in a process of their own (stl_planner/fleet_vehicle.py, which
    says how the two talk); stop_processes ends it as it ends a PlannerProcess."""

    def __init__(self, ns: str, values: dict, domain_id: int, executor_kind: str, peers: list):
        self.namespace = ns
        self.workdir = Path(tempfile.mkdtemp(prefix="stl_planner_vehicle_"))
        config = self.workdir / "vehicle.json"
        expect = {f"/{ns}/{GATED_COMMAND}": 1, **{f"/{p}/reference_trajectory": 1 for p in peers}}
        config.write_text(json.dumps({"namespace": ns, "domain_id": domain_id, "executor": executor_kind,
                                      "expect": expect, **values}))
        self.proc = subprocess.Popen([sys.executable, "-m", "stl_planner.executables", "fleet_vehicle", str(config)],
                                     env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)), text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.ready: dict | None = None        # the child's ready line, once it came
        self._reader = threading.Thread(target=self._read, name=f"{ns}_ready", daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith("{"):
                self.ready = json.loads(line)

    def check(self):
        code = self.proc.poll()
        if code is not None:
            raise RuntimeError(f"vehicle {self.namespace} (process {self.proc.pid}) exited with status {code}")

    def start(self):
        """Tell the child to start its simulator."""
        try:
            self.proc.stdin.write(START_LINE + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            raise RuntimeError(f"vehicle {self.namespace} (process {self.proc.pid}) ended before its start "
                               f"(status {self.proc.wait()})") from None


def _wait_for_vehicles(executor, nodes, children: dict, stop):
    """Until every vehicle process is ready (fleet_vehicle: its subscriptions hear FleetClock
    and its peers) and each of our subscriptions (the recorder's) is matched to every publisher
    it has over there, each of our publishers (FleetClock's) to every subscription."""
    from .mission_runner import PROCESS_START_TIMEOUT_S, unmatched_topics

    deadline = time.monotonic() + PROCESS_START_TIMEOUT_S
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if stop.is_set():
            return
        for child in children.values():
            child.check()
        if any(child.ready is None for child in children.values()):
            continue
        remote_pubs = sum((Counter(child.ready["publishers"]) for child in children.values()), Counter())
        remote_subs = sum((Counter(child.ready["subscriptions"]) for child in children.values()), Counter())
        if not unmatched_topics(nodes, remote_pubs, remote_subs):
            return
    raise RuntimeError(f"the vehicle processes were not ready after {PROCESS_START_TIMEOUT_S:g} s")


def _fly_fleet(ctx, fleet: Fleet, bag_dir, lockstep, realtime_factor, spline, N, altitude_2d,
               wall_timeout, planner_params, stop, sim_params=None, planner_executor: str = "shared",
               domain_id: int = 0, *, executor_kind: str) -> dict:
    from ros_common.node import shutdown

    from .analysis import RUN_INFO_TOPIC
    from .mission_runner import (PlannerProcess, PlannerWatch, _drain, _wait_for_discovery, _wait_for_processes,
                                 flight_executor, fly_until_covered, release_nodes, start_when_recorded,
                                 stop_processes, write_run_info)

    namespaces = fleet.namespaces
    mode = "lockstep" if lockstep else f"real time x{realtime_factor:g}"
    nodes, recorder, sims, planners, children, vehicles, executor = [], None, {}, {}, {}, {}, None
    try:
        recorder = Recorder(bag_dir, robot_name=namespaces, context=ctx,
                            vehicle_time=planner_executor == "vehicle" and executor_kind == "events")
        clock = FleetClock(context=ctx, parameter_overrides=[
            Parameter("namespaces", value=",".join(namespaces)), Parameter("lockstep", value=lockstep)])
        nodes = [recorder, clock]
        for k, v in enumerate(fleet.vehicles):
            ns = v.namespace
            values = vehicle_parameters(fleet, k, lockstep, realtime_factor, spline, N, altitude_2d,
                                        planner_params, sim_params)
            scope = ["--ros-args", "-r", f"__ns:=/{ns}"]
            if planner_executor == "vehicle":
                vehicles[ns] = VehicleProcess(ns, values, domain_id, executor_kind,
                                              [p for p in namespaces if p != ns])
                planners[ns] = PlannerWatch(v.mission, robot=ns, context=ctx, cli_args=scope)
                nodes.append(planners[ns])
                continue
            made = vehicle_nodes(ctx, ns, values, with_planner=planner_executor != "process")
            sims[ns] = made[0]
            nodes.extend(made)
            if planner_executor == "process":
                children[ns] = PlannerProcess(values["planner"], domain_id, namespace=ns)
                planners[ns] = PlannerWatch(v.mission, robot=ns, context=ctx, cli_args=scope)
                nodes.append(planners[ns])
            else:
                planners[ns] = made[2]
        executor = flight_executor(executor_kind, ctx)
        for node in nodes:
            executor.add_node(node)
        _wait_for_discovery(executor, nodes, stop=stop)
        if vehicles:
            _wait_for_vehicles(executor, nodes, vehicles, stop)
        if children:
            _wait_for_processes(executor, recorder, nodes, children, stop)
        start_when_recorded(executor, recorder, [f"/{ns}/stl_plan/mission_active" for ns in namespaces],
                            list(sims.values()) + list(vehicles.values()), stop)

        looked = [-math.inf]

        def processes_alive() -> bool:         # each raises if its process exited (a look every 0.1 s)
            if time.monotonic() - looked[0] > 0.1:
                looked[0] = time.monotonic()
                for child in [*children.values(), *vehicles.values()]:
                    child.check()
            return True

        wall, first_start = fly_until_covered(executor, recorder, planners, stop, wall_timeout, processes_alive)
        stop_processes([*children.values(), *vehicles.values()], grace=2.0 if stop.is_set() else 0.0)
        _drain(executor, recorder, [n for n in nodes if n is not recorder], timeout=2.0)
        now = max(clock.now_ns, 0) * 1e-9
        flown = now - (first_start if first_start is not None else now)
        for ns in namespaces:
            disturbances = (sims[ns].sim.config.disturbances.active() if ns in sims
                            else (vehicles[ns].ready or {}).get("disturbances", []))
            info = {"wall_time_s": wall, "real_time_factor": flown / wall if wall > 0 and flown > 0 else None,
                    "time_mode": mode, "planner_executor": planner_executor, "executor": executor_kind,
                    "disturbances": disturbances}
            write_run_info(recorder, RUN_INFO_TOPIC.format(name=ns), info)
        write_run_info(recorder, FLEET_INFO_TOPIC, {"name": fleet.name, "namespaces": namespaces,
                                                    "separation_m": fleet.separation_m,
                                                    "lockstep_steps": clock.steps})
    finally:
        stop_processes([*children.values(), *vehicles.values()])     # (those stopped already: at once)
        if recorder is not None:
            recorder.close()
        release_nodes(executor)
        for node in nodes:
            node.destroy_node()
        shutdown(context=ctx)
    topics, first = fleet_topics(namespaces)
    return fleet_metrics(read_bag(bag_dir, topics, first), namespaces, fleet.separation_m, fleet.name,
                         {v.namespace: v.mission for v in fleet.vehicles})


def run_fleet(fleet: Fleet, bag=None, lockstep: bool = True, realtime_factor: float = 1.0, report=None,
              spline: str = "catmull_rom", N: int = 0, altitude_2d: float = 0.5,
              domain_id: int | None = None, wall_timeout: float | None = None, quiet: bool = False,
              planner_params: dict | None = None, sim_params: dict | None = None,
              planner_executor: str = "auto", executor: str | None = None) -> dict:
    """Fly a fleet (load_fleet, copies) and return the fleet report (also written to `report`).
    As run_mission otherwise (SIGINT ends the flight; the report then has `interrupted` true).
    planner_executor: "shared" (every node on one executor), "process" (each planner_node a
    process of its own) or "auto": shared in lockstep, process in real time. executor: the
    flight's executor, as run_mission's (None: its default, auto)."""
    from .mission_runner import DEFAULT_EXECUTOR, checked_executor, run_session

    executor = checked_executor(DEFAULT_EXECUTOR if executor is None else executor, lockstep)
    if planner_executor not in FLEET_PLANNER_EXECUTORS:
        raise ValueError(f"planner_executor must be one of {', '.join(FLEET_PLANNER_EXECUTORS)} for a fleet, "
                         f"got {planner_executor!r}")
    if planner_executor == "vehicle" and not lockstep:
        raise ValueError(VEHICLE_IN_REAL_TIME)
    if planner_executor == "auto":
        planner_executor = "shared" if lockstep else "process"

    def fly(ctx, bag_dir, stop, domain):
        return _fly_fleet(ctx, fleet, bag_dir, lockstep, realtime_factor, spline, N, altitude_2d,
                          wall_timeout, planner_params, stop, sim_params, planner_executor, domain,
                          executor_kind=executor)

    return run_session(fly, bag, report, domain_id, quiet, summary=print_fleet_summary)


def main(args=None):
    """FleetClock as a node of its own (fleet.launch.py): python -m stl_planner.fleet --ros-args
    -p namespaces:=cf1,cf2 [-p lockstep:=false]."""
    run_node(FleetClock, args)


if __name__ == "__main__":
    main()
