"""planner_node: plans an STL mission on a spline and replans it online while the vehicle flies.

Subscribes  /<name>/odom                      nav_msgs/Odometry (position in world)
            /<name>/stl_plan/mission          std_msgs/String: a new mission as YAML
            /<peer>/reference_trajectory      each of `peers` (fleets): the other vehicles' plans,
                                              kept separation_m away from at the same moment
                                              (peer_plan: checked, on the shared /clock)
Publishes   /<name>/reference_trajectory      trajectory_msgs/MultiDOFJointTrajectory, the spline
                                              every sample_period_s and at each control
                                              point's time, with velocities and accelerations
                                              (cubic Hermite between points is the spline);
                                              header.stamp = the time the plan starts
                                              (latched: TRANSIENT_LOCAL, depth 1)
            /<name>/stl_plan/path             nav_msgs/Path (the same spline, for RViz)
            /<name>/stl_plan/markers          visualization_msgs/MarkerArray: regions by role,
                                              control points, the hull bound of each segment
            /<name>/stl_plan/mission_active   std_msgs/String (latched): the mission being flown
            /<name>/stl_plan/mission_start    std_msgs/String (latched, JSON): each mission's time 0
                                              (boundary.start_record); also subscribed: see below
            /diagnostics                      solve time, iterations, status, robustness, the
                                              formula still to be satisfied

Parameters (config/planner.yaml, `PARAMETERS` below): mission, spline, mode, N, k, gamma,
replan_period_s, solve_deadline_s, solve_deadline_clock, altitude_2d (2D missions fly at this
height), safety_margin, deadline_margin_s, sample_period_s, clock_timeout_s, odometry_margin_m,
resume_wait_s, peers, separation_m, peer_wait_s. N, k and gamma at 0 take the mission's planner hints; the
mission's timing hint is always used; IPOPT's max_wall_time is solve_deadline_s (a slower solve
is dropped anyway), unless solve_deadline_clock is ros: then the deadline is on the node's clock
(simulated time under use_sim_time) and IPOPT stops at its iteration limit. `mission`,
sample_period_s, clock_timeout_s and odometry_margin_m can change while running, the others are
read-only (`ros2 param describe` says why); a parameter of the wrong type or range is refused with
the reason (at start-up: one line and exit status 2; an integer where a double is declared is
taken as that double).

Faults: an odometry message with a non-finite position, a stamp from the future or a position far
outside the workspace is rejected (throttled log, /diagnostics) and the current plan stays; a
mission that does not load or whose NLP does not build is rejected with its reason and the
current mission continues. With use_sim_time, a /clock that stops advancing for more than
clock_timeout_s of wall time is reported as a diagnostics ERROR.

Restarts: mission time 0 is the replan after the first plan of a mission was solved (the
vehicle holds its start meanwhile; the plan is published then), and is latched on
/<name>/stl_plan/mission_start (mpc_node keeps the last record latched as well). A planner
started with a mission whose text matches a recorded start, and whose horizon has not passed
since, resumes that mission time instead of starting again at 0; before its first plan it waits
up to resume_wait_s (its own clock) for such a record. A mission sent while flying always starts at 0. The resumed planner sees the flight
only from its own start: conjuncts the flight settled before the restart are judged again from
what it sees (a deadline that passed counts as missed).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ros_common.boundary import Watchdog
from ros_common.interrupts import sigint_pending
from ros_common.naming import robot_scope
from ros_common.node import (LastLine, NodeWithoutPublisherEvents, naming_parameters, reference_qos,
                             run_node)
from ros_common.params import Spec, changed, check_set, declare
from ros_common.stamps import to_seconds, to_time

from .boundary import (Rejected, in_mission_time, mission_digest, odometry_position, parse_peers,
                       parse_start_record, peer_plan, read_mission_text, resumed_start, start_record)
from .mission import Mission, MissionError, mission_from_yaml
from .online import OnlineReplanner, ReplanResult
from .planner import MODES, SPLINE_KINDS, PlannerOptions, options_for
from .timing import TIMINGS
from .ros_messages import (REFERENCE_SPACING_S, markers_msg, path_msg, read_trajectory, reference_msg,
                           region_markers)
from .separation import DEFAULT_SEPARATION_M, PeerPlan

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

_OPT = PlannerOptions()      # the defaults of the spline, mode and safety margin: the planner's
DEADLINE_CLOCKS = ("wall", "ros")    # solve_deadline_clock
_NLP = ("the mission's NLP is built with it; a live change would need a new NLP mid-flight and "
        "lose what the replanner has seen of the flight (set it at start-up)")
PARAMETERS = {
    **naming_parameters("topics <robot_name>/...", "frame_id of every published pose"),
    "mission": Spec("many_target_2d", "a mission file, or the name of a shipped one (set while flying: "
                    "switches to it, mission time 0; one that does not load is refused)"),
    "spline": Spec(_OPT.spline, "spline kind", choices=SPLINE_KINDS, read_only=_NLP),
    "mode": Spec(_OPT.mode, "robust or boolean encoding", choices=MODES, read_only=_NLP),
    "timing": Spec("", "Catmull-Rom time stamps: free, centripetal, or hermite (free, and free "
                       "tangents too); '': the mission's planner.timing hint, else free",
                   choices=("",) + TIMINGS, read_only=_NLP),
    "N": Spec(0, "control points; 0: the mission's planner.N hint, else automatic", low=0, high=1000,
              read_only=_NLP),
    "k": Spec(0.0, "log-sum-exp sharpness; 0: the mission's planner.k hint, else 50", low=1.0, unset=0.0,
              read_only=_NLP),
    "gamma": Spec(0.0, "Catmull-Rom time scale (4.2); 0: the mission's planner.gamma hint, else from its "
                  "limits", low=0.0, read_only=_NLP),
    "replan_period_s": Spec(0.2, "seconds between replans", positive=True,
                            read_only="the replan timer is created at start-up"),
    "solve_deadline_s": Spec(0.1, "a replan slower than this is dropped (IPOPT's max_wall_time)",
                             positive=True, read_only=_NLP),
    "solve_deadline_clock": Spec("wall", "what solve_deadline_s is measured on: wall (and IPOPT's "
                                 "max_wall_time), or ros: the node's clock (simulated time under "
                                 "use_sim_time), IPOPT then stopping at its iteration limit only, so "
                                 "that a lockstep flight is the same on a busy machine as on an idle one",
                                 choices=DEADLINE_CLOCKS, read_only=_NLP),
    "altitude_2d": Spec(0.5, "2D missions fly at this height [m]", positive=True,
                        read_only="a change mid-flight would be a step in the reference the MPC tracks"),
    "safety_margin": Spec(_OPT.safety_margin, "extra clearance demanded from always-avoid hulls [m]",
                          low=0.0, read_only=_NLP),
    "deadline_margin_s": Spec(2.0, "plan 'eventually' deadlines this early [s]", low=0.0, read_only=_NLP),
    "sample_period_s": Spec(REFERENCE_SPACING_S, "reference_trajectory point spacing [s], besides a point "
                            "on each control point's time (the next plan uses it)",
                            positive=True, high=1.0),
    "clock_timeout_s": Spec(1.0, "use_sim_time: report a /clock stopped this long (wall) [s]", positive=True),
    "odometry_margin_m": Spec(1.0, "odometry further than this outside the workspace is rejected [m]",
                              low=0.0),
    "resume_wait_s": Spec(1.0, "before the first plan, wait this long for a recorded start of the same "
                               "mission to resume [s] (0: do not wait)", low=0.0,
                          read_only="it matters before the first plan only"),
    "peer_wait_s": Spec(5.0, "fleets: before a mission's first plan, wait this long (its clock) for a plan of "
                        "every peer whose name sorts before this vehicle's, so that first plans are made "
                        "in turn, each knowing those before it [s] (0: do not wait)", low=0.0,
                        read_only="it matters before the first plan only"),
    "peers": Spec("", "fleets: namespaces of the other vehicles whose reference_trajectory plans are kept "
                  "separation_m away from, e.g. 'cf2,cf3' ('': none)",
                  read_only="the peers' subscriptions and the NLP's peer slots are made at start-up"),
    "separation_m": Spec(DEFAULT_SEPARATION_M, "fleets: distance kept from each peer's plan at the same "
                         "moment [m]", positive=True, read_only=_NLP),
}
WATCHDOG_PERIOD_S = 0.25
REJECTION_REPORT_PERIOD_S = 1.0


@dataclass
class Rejections:
    """One kind of input rejected at the boundary: how many, the last reason, and when
    /diagnostics last heard of it."""
    what: str
    keeping: str             # what the node does instead
    count: int = 0
    last: str = ""
    reported_at: float = -math.inf


def settled_line(mission: str, t: float, verdicts: dict) -> str:
    """The INFO line when every conjunct of a mission is decided."""
    violated = [c for c, v in verdicts.items() if v == "violated"]
    verdict = "violated" if violated else "satisfied"
    detail = f" ({len(violated)} of {len(verdicts)} conjuncts violated: {'; '.join(violated)})" if violated \
        else f" (all {len(verdicts)} conjuncts)"
    return f"mission settled: {verdict} '{mission}' at mission time {t:.2f} s{detail}"


@dataclass(frozen=True)
class ActiveMission:
    """The mission being flown, swapped as a whole: a replan works on the one it started with."""
    mission: Mission
    online: OnlineReplanner
    seq: int                      # 1 for the first mission accepted, +1 for every switch
    start: float | None = None    # ROS time of mission time 0 (the replan after the first plan)
    digest: str = ""              # boundary.mission_digest of its YAML text
    resumed: bool = False         # start taken from a recorded start (a restarted planner)
    first: ReplanResult | None = None   # the first plan, solved, waiting for mission time 0
    peers_awaited_since: float | None = None   # ROS time it began to wait for the peers' first plans
    region_markers: tuple = ()    # its regions for RViz (ros_messages.region_markers), made once


class PlannerNode(NodeWithoutPublisherEvents):
    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        self.guard = LastLine(self, lambda why: self.publish_diagnostics(
            None, f"internal error: {why}", DiagnosticStatus.ERROR))
        self.p = declare(self, PARAMETERS)
        self.name, ns = robot_scope(self, self.p["robot_name"])
        self.frame = self.p["world_frame"]
        self._ns = ns
        self.ref_pub = self.create_publisher(MultiDOFJointTrajectory, f"{ns}reference_trajectory", reference_qos())
        self.path_pub = self.create_publisher(Path, f"{ns}stl_plan/path", 10)
        self.marker_pub = self.create_publisher(MarkerArray, f"{ns}stl_plan/markers", 10)
        self.mission_pub = self.create_publisher(String, f"{ns}stl_plan/mission_active", LATCHED)
        self.start_pub = self.create_publisher(String, f"{ns}stl_plan/mission_start", LATCHED)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, f"{ns}odom", self.guard.wrap("odometry callback")(self.on_odometry), 10)
        self.create_subscription(String, f"{ns}stl_plan/mission",
                                 self.guard.wrap("mission callback")(self.on_mission), 10)
        self.position: np.ndarray | None = None
        self.replans = self.dropped = 0
        self.last_reject = ""                # why the last mission was rejected
        self.odometry_rejections = Rejections("odometry", "keeping the current plan")
        self._lock = threading.Lock()
        self._active: ActiveMission | None = None
        self._seq = 0
        self._start_records: list[dict] = []     # recorded mission starts heard (the last few)
        self._ready_since: float | None = None   # when the first plan could have been made
        self._replan_began_at = -math.inf        # this node's clock when the last replan began
        self._settled_seq = 0                    # the mission whose settling was logged
        # fleets: the other vehicles' last plans (ROS time, world), by namespace
        self.peers = parse_peers(self.p["peers"], self.name)
        self._peer_plans: dict[str, PeerPlan] = {}
        self.peer_rejections = Rejections("peer plan", "keeping its last one")
        for peer in self.peers:
            self.create_subscription(MultiDOFJointTrajectory, f"/{peer}/reference_trajectory",
                                     self.guard.wrap("peer plan callback")(
                                         lambda raw, peer=peer: self.on_peer_plan(peer, raw)),
                                     reference_qos(), raw=True)
        self.create_subscription(String, f"{ns}stl_plan/mission_start",
                                 self.guard.wrap("mission start callback")(self.on_mission_start), LATCHED)
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_watchdog = Watchdog(self.p["clock_timeout_s"])
        self._clock_reported_at = -math.inf
        text, path = read_mission_text(self.p["mission"])
        if not self.load(text, str(path)):
            raise MissionError(str(path), "(mission)", self.last_reject)
        self.add_on_set_parameters_callback(self.guard.wrap(
            "parameter callback", lambda why: SetParametersResult(successful=False, reason=f"internal error: {why}"))(
            self.on_parameters))
        self.create_timer(self.p["replan_period_s"], self.guard.wrap("replan timer")(self.replan))
        if self.use_sim_time:   # on the wall clock: a sim-time timer stops with the clock it watches
            self.create_timer(WATCHDOG_PERIOD_S, self.guard.wrap("clock watchdog")(self.check_clock),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------------ the active mission
    @property
    def mission(self) -> Mission:
        return self._active.mission

    @property
    def online(self) -> OnlineReplanner:
        return self._active.online

    @property
    def mission_start(self) -> float | None:
        active = self._active
        return None if active is None else active.start

    @property
    def resumed(self) -> bool:
        active = self._active
        return active is not None and active.resumed

    # ------------------------------------------------------------------ missions
    def options(self, mission) -> PlannerOptions:
        p = self.p
        return options_for(mission, spline=p["spline"], mode=p["mode"], N=p["N"] or None,
                           k=p["k"] or None, gamma=p["gamma"] or None, safety_margin=p["safety_margin"],
                           deadline_margin_s=p["deadline_margin_s"], timing=p["timing"] or None,
                           max_wall_time_s=p["solve_deadline_s"] if p["solve_deadline_clock"] == "wall" else None,
                           max_peers=len(self.peers), separation_m=p["separation_m"])

    def _reject_mission(self, reason: str) -> bool:
        self.last_reject = reason.splitlines()[0]
        self.get_logger().error(f"mission rejected, keeping the current one: {reason}")
        self.publish_diagnostics(None, f"mission rejected: {self.last_reject}")
        return False

    def load(self, text: str, source: str) -> bool:
        """Switch to a mission (YAML text); a bad one is rejected and the current one continues."""
        try:
            mission = mission_from_yaml(text, source)
        except MissionError as err:
            return self._reject_mission(str(err))
        try:
            clock = time.perf_counter if self.p["solve_deadline_clock"] == "wall" else self.now
            online = OnlineReplanner(mission, self.options(mission), self.p["solve_deadline_s"], clock=clock,
                                     should_stop=sigint_pending)
        except (ValueError, RuntimeError) as err:   # invalid options, or CasADi cannot build the NLP
            return self._reject_mission(f"{source}: the planner cannot be built for it: {err}")
        with self._lock:
            self._seq += 1
            self._active = ActiveMission(mission, online, self._seq, digest=mission_digest(text),
                                         region_markers=tuple(region_markers(mission, self.frame,
                                                                             self.p["altitude_2d"])))
        self.mission_pub.publish(String(data=text))
        self.get_logger().info(f"mission '{mission.name}' ({mission.dim}D, T = {mission.horizon:g} s): "
                               f"{mission.spec_text}  [NLP built in {online.build_time * 1e3:.0f} ms]")
        self.publish_diagnostics(None, f"mission accepted: {mission.name}", DiagnosticStatus.OK)
        return True

    def on_mission(self, msg: String):
        self.load(msg.data, self.resolve_topic_name(f"{self._ns}stl_plan/mission"))

    def on_parameters(self, params) -> SetParametersResult:
        """`ros2 param set /planner_node mission <file or name>` switches missions too;
        sample_period_s, clock_timeout_s and odometry_margin_m apply from their next use. The
        others are read-only (their descriptors refuse a set, with the reason described)."""
        checked = check_set(PARAMETERS, params)
        if not checked.successful:
            return checked
        for param in params:
            if param.name == "mission":
                try:
                    text, path = read_mission_text(param.value)
                except MissionError as err:
                    self._reject_mission(str(err))
                    return SetParametersResult(successful=False, reason=self.last_reject)
                if not self.load(text, str(path)):
                    return SetParametersResult(successful=False, reason=self.last_reject)
        values = dict(self.p)
        changed(PARAMETERS, params, values)       # the others are read where they are used
        self.p = values
        self.clock_watchdog.timeout = values["clock_timeout_s"]
        return SetParametersResult(successful=True)

    def on_mission_start(self, msg: String):
        try:
            record = parse_start_record(msg.data)
        except Rejected as err:
            self.get_logger().warn(f"ignored on mission_start: {err}", throttle_duration_sec=5.0)
            return
        self._start_records = (self._start_records + [record])[-16:]

    def time_zero(self, active: ActiveMission, now: float) -> tuple[float | None, bool]:
        """(mission time 0 for a mission not yet started, resumed?); (None, False) while waiting
        for a recorded start (the start-up mission only, at most resume_wait_s)."""
        if active.seq != 1:
            return now, False
        recorded = resumed_start(self._start_records, active.digest, now, active.mission.horizon)
        if recorded is not None:
            return recorded, True
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < self.p["resume_wait_s"]:
            return None, False
        return now, False

    # ------------------------------------------------------------------ inputs
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def clock_known(self, now: float) -> bool:
        """Whether stamps can be judged against `now` (this node's clock): not before the first
        /clock, and not while the clock still reads what it read when the last replan began.
        A replan holds the executor, and with it the /clock that moves this node's clock, while
        the messages queued meanwhile may be taken before that /clock: after the door puzzle's 9 s
        first plan in real time, odometry 9 s ahead of the held clock was rejected "from the
        future". Judged again from the next /clock on."""
        return not (self.use_sim_time and (now == 0.0 or now <= self._replan_began_at))

    def on_odometry(self, msg: Odometry):
        active = self._active
        p = msg.pose.pose.position
        stamp, now = to_seconds(msg.header.stamp), self.now()
        clock_known = self.clock_known(now)
        ws = active.mission.workspace
        try:
            position = odometry_position((p.x, p.y, p.z), stamp, now if clock_known else math.inf,
                                         ws.lo, ws.hi, self.p["odometry_margin_m"])   # inf: any stamp
        except Rejected as err:
            self.reject(self.odometry_rejections, str(err))
            return
        self.position = position
        if active.start is not None:
            active.online.observe(stamp - active.start, position)

    def reject(self, rejections: "Rejections", reason: str):
        """An input rejected at the boundary: counted, logged (throttled) and on /diagnostics
        at most every REJECTION_REPORT_PERIOD_S."""
        rejections.count += 1
        rejections.last = reason
        self.get_logger().warn(f"{rejections.what} rejected ({rejections.count} so far), {rejections.keeping}: "
                               f"{reason}", throttle_duration_sec=REJECTION_REPORT_PERIOD_S)
        wall = time.monotonic()
        if wall - rejections.reported_at >= REJECTION_REPORT_PERIOD_S:
            rejections.reported_at = wall
            self.publish_diagnostics(None, f"{rejections.what} rejected: {reason}")

    def on_peer_plan(self, peer: str, raw: bytes):
        """Another vehicle's reference_trajectory (serialised): its plan, kept as a moving obstacle."""
        now = self.now()
        try:
            frame, stamp, offsets, positions = read_trajectory(raw)
            plan = peer_plan(peer, frame, stamp, offsets, positions, self.frame,
                             now if self.clock_known(now) else None)
        except Rejected as err:
            reason = str(err) if str(err).startswith(f"peer {peer}:") else f"peer {peer}: {err}"
            self.reject(self.peer_rejections, reason)
            return
        with self._lock:
            self._peer_plans[peer] = plan

    # ------------------------------------------------------------------ replanning
    def _replan(self, active: ActiveMission, t: float, position, provisional_start: float):
        """One replan at mission time t; the peers' plans are put in mission time by the start
        known when it begins (a first plan's: the time its solve began)."""
        if self.peers:
            with self._lock:
                peers = [in_mission_time(plan, provisional_start, active.mission.dim)
                         for plan in self._peer_plans.values()]
            active.online.set_peers(peers)
        return active.online.replan(t, position)

    def _start(self, active: ActiveMission, now: float, position):
        """The first replans of a mission not yet started: (the started mission, its first plan's
        result, None if it resumed a recorded start), or None while it is not started yet.
        Mission time 0 is when the first plan is ready, not when its solve began (the vehicle
        holds its start meanwhile: in real time the door puzzle T=30's 8 s first solve was taken
        from its 30 s, -4.07 flown). It is the next replan's time: this node's clock has not
        moved while the solve held its executor, and a timer on it fires only after the /clock
        that moved it."""
        if active.first is None:
            start, resumed = self.time_zero(active, now)
            if start is None:
                return None
            if not resumed:
                if not self._peers_before_planned(active, now):
                    return None
                first = self._replan(active, 0.0, position, provisional_start=now)
                with self._lock:
                    if self._active is active:
                        self._active = replace(active, first=first)
                return None
        else:                             # (a start recorded since is not resumed now)
            start, resumed = now, False
        with self._lock:
            if self._active is not active:
                return None
            started = self._active = replace(active, start=start, resumed=resumed, first=None)
        self.start_pub.publish(String(data=start_record(active.mission.name, active.digest, active.seq, start)))
        if resumed:
            self.get_logger().info(f"resuming mission '{active.mission.name}' at mission time "
                                   f"{now - start:.2f} s (its recorded start, {start:.3f} s)")
        return started, active.first

    def _peers_before_planned(self, active: ActiveMission, now: float) -> bool:
        """Whether a first plan may be made now: every peer whose name sorts before this
        vehicle's has a plan here, or peer_wait_s has passed. Fleet vehicles then make their first
        plans in turn, each knowing those before it; made at the same moment, none knowing
        another's, the three of the shipped fleet needed 50 % more replans to part (the least
        robust vehicle 0.209 -> 0.115 m, lockstep)."""
        with self._lock:
            missing = [peer for peer in self.peers if peer < self.name and peer not in self._peer_plans]
            if not missing:
                return True
            if active.peers_awaited_since is None and self._active is active:
                active = self._active = replace(active, peers_awaited_since=now)
                self.get_logger().info(f"first plan: waiting up to {self.p['peer_wait_s']:g} s for the plans "
                                       f"of {', '.join(missing)} (the peers before {self.name})")
        if active.peers_awaited_since is None or now - active.peers_awaited_since < self.p["peer_wait_s"]:
            return False          # (None: another mission took over meanwhile)
        self.get_logger().warn(f"first plan without a plan of {', '.join(missing)}: none within "
                               f"peer_wait_s ({self.p['peer_wait_s']:g} s)", throttle_duration_sec=5.0)
        return True

    def replan(self):
        active = self._active
        position = self.position
        if position is None or active is None:
            return
        now = self._replan_began_at = self.now()
        result = None
        if active.start is None:
            started = self._start(active, now, position)
            if started is None:
                return
            active, result = started
        t = 0.0 if result is not None else now - active.start
        if t > active.mission.horizon:
            return
        if result is None:
            result = self._replan(active, t, position, active.start)
        if self._active is None or self._active.online is not active.online:
            self.get_logger().info("a new mission arrived during the replan: its result is dropped")
            return
        if result.complete:
            if self._settled_seq != active.seq:      # the terminal line, once per mission
                self._settled_seq = active.seq
                self.get_logger().info(settled_line(active.mission.name, t, result.settled))
            self.publish_diagnostics(result, result.reason)
            return
        if result.accepted:
            self.replans += 1
            if result.reason.startswith("first plan ("):    # taken late, or without the margin
                self.get_logger().warn(f"{result.reason} at t = {t:.2f} s")
            stamp = to_time(active.start + t)
            altitude = self.p["altitude_2d"]
            plan = result.plan
            self.ref_pub.publish(reference_msg(plan, t, stamp, self.frame, altitude, self.p["sample_period_s"]))
            self.path_pub.publish(path_msg(plan, t, active.start, self.frame, altitude))
            self.marker_pub.publish(markers_msg(active.mission, plan, self.frame, altitude,
                                                list(active.region_markers)))
        else:
            self.dropped += 1
            self.get_logger().warn(f"replan at t = {t:.2f} s dropped: {result.reason}",
                                   throttle_duration_sec=1.0)
        self.publish_diagnostics(result, "plan accepted" if result.accepted else result.reason)

    # ------------------------------------------------------------------ faults
    def check_clock(self):
        """Wall-clock timer: is /clock still advancing?"""
        wall = time.monotonic()
        if self.clock_watchdog.feed(self.get_clock().now().nanoseconds, wall):
            self.get_logger().info("/clock advances again")
        idle = self.clock_watchdog.stalled_for(wall)
        if idle is None or wall - self._clock_reported_at < 1.0:
            return
        self._clock_reported_at = wall
        self.clock_watchdog.reported = True
        message = (f"clock stopped: simulated time {self.now():.3f} s has not advanced for "
                   f"{idle:.1f} s of wall time (is the simulator running?)")
        self.get_logger().error(message, throttle_duration_sec=5.0)
        self.publish_diagnostics(None, message, DiagnosticStatus.ERROR)

    def publish_diagnostics(self, result, message: str, level: int | None = None):
        status = DiagnosticStatus(name=f"{self.name}/planner_node", hardware_id=self.name)
        ok = result is not None and (result.accepted or result.complete)
        if level is None:
            level = DiagnosticStatus.OK if ok else DiagnosticStatus.WARN
        status.level = level
        status.message = message
        active = self._active
        values = [("mission", active.mission.name if active else ""),
                  ("replans", self.replans), ("dropped", self.dropped),
                  ("mission_seq", active.seq if active else 0),
                  ("mission_start_s", repr(active.start) if active and active.start is not None else ""),
                  ("mission_resumed", bool(active and active.resumed)),
                  ("odometry_rejected", self.odometry_rejections.count),
                  ("last_odometry_rejection", self.odometry_rejections.last),
                  ("peer_plans_rejected", self.peer_rejections.count),
                  ("internal_errors", self.guard.count)]
        if self.peers:     # what a fleet's bag is judged against when no run_info says (fleet_analysis)
            values.append(("separation_m", self.p["separation_m"]))
        if result is not None and result.complete:
            values.append(("complete", True))
        elif result is not None:
            plan = result.plan
            values += [("accepted", result.accepted), ("solve_time_ms", f"{result.solve_time * 1e3:.3f}"),
                       ("iterations", plan.iterations if plan else -1),
                       ("status", plan.status if plan else ""),
                       ("ipopt_status", plan.solver_status if plan else ""),
                       ("smooth_robustness", f"{plan.smooth_robustness:.4f}" if plan else "nan"),
                       ("robustness", f"{result.predicted_robustness:.4f}"
                        if math.isfinite(result.predicted_robustness) else "nan"),
                       ("remaining", result.remaining),
                       ("mission_time_s", f"{plan.times[0]:.3f}" if plan else "nan")]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)


def main(args=None):
    run_node(PlannerNode, args)


if __name__ == "__main__":
    main()
