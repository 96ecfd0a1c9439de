"""mpc_node: tracks the planner's reference with a 50 Hz QP MPC and flies the Crazyflie.

Subscribes  /<name>/odom                  nav_msgs/Odometry  (pose in world, twist in the body frame)
            /<name>/reference_trajectory  trajectory_msgs/MultiDOFJointTrajectory
                                          header.stamp = plan start; per point time_from_start,
                                          transforms[0].translation, velocities[0].linear,
                                          accelerations[0].linear (read from its CDR bytes:
                                          reference.reference_from_cdr)
            /<name>/stl_plan/mission_start  std_msgs/String (latched): the planner's record
Publishes   /<name>/cmd_vel_legacy        geometry_msgs/Twist (roll/pitch deg, yaw rate deg/s, thrust PWM)
            /<name>/mpc/predicted_path    nav_msgs/Path, the predicted 2 s
            /diagnostics                  diagnostic_msgs/DiagnosticArray: solve time, status,
                                          iterations, tracking error, mode (fallback state)
            /<name>/stl_plan/mission_start  the last record heard, latched again (from the
                                          first one on): a planner restarted after a kill
                                          finds its mission's start here and resumes it

Runs on a `rate_hz` timer, or (run_on_odometry, for the simulator's lockstep) once per odometry
message. With use_sim_time the timer follows /clock.

Faults: a reference that is not plausible (non-finite, a point without a transform, points more
than reference_margin_m outside the workspace, speeds or accelerations far above the limits, a
start more than max_reference_ahead_s ahead or one that ended before it arrived) is rejected
with the reason in the log and on /diagnostics, and the last good one stays; so is odometry
with non-finite numbers. A wall-clock watchdog reports a diagnostics ERROR when /clock
(use_sim_time) or, with run_on_odometry, the odometry stops for more than clock_timeout_s:
the last word of a node whose simulator died is then that, never "tracking".
"""
from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .conversion import ConversionParams
from .mpc import Limits, MPCConfig
from .reference import Reference, check_reference, reference_from_cdr
from .tracker import Tracker, TrackerConfig, VehicleState, vehicle_state
from ros_common.boundary import MAX_START_RECORD_CHARS, Watchdog, mission_limits
from ros_common.messages import poses_msg
from ros_common.naming import robot_scope
from ros_common.node import (LastLine, NodeWithoutPublisherEvents, naming_parameters, reference_qos,
                             run_node)
from ros_common.params import Spec, changed, check_set, declare
from ros_common.stamps import time_parts, to_seconds, to_time

# the defaults are the cores' (MPCConfig, Limits, ConversionParams, TrackerConfig): one place
_MPC, _LIMITS, _CONV, _TRACK = MPCConfig(), Limits(), ConversionParams(), TrackerConfig()
PATH_STRIDE = 5   # mpc/predicted_path: every 5th of the horizon's positions (0.1 s apart)
_QP_SIZE = "the QP's size and discretisation are built into the solver at start-up (restart the node)"
_LIVE_LIMITS = ("live: the braking trajectory widens the state bounds if the vehicle is outside the "
                "new limits; a set `mission` overrides the workspace and limits")
PARAMETERS = {
    **naming_parameters("topics <robot_name>/...", "frame_id of the predicted path"),
    "rate_hz": Spec(50.0, "control rate of the timer (not with run_on_odometry)", positive=True, high=1000.0,
                    read_only="the control timer is created at start-up"),
    "run_on_odometry": Spec(False, "one tick per odometry message (simulator lockstep)",
                            read_only="the timer or the lockstep is chosen at start-up"),
    "dt": Spec(_MPC.dt, "ZOH discretisation [s]", positive=True, high=1.0, read_only=_QP_SIZE),
    "horizon_steps": Spec(_MPC.horizon, "MPC horizon [steps]", low=1, high=10000, read_only=_QP_SIZE),
    "q_position": Spec(_MPC.q_position, "position tracking weight (a QP parameter: the next solve uses it)",
                       low=0.0),
    "q_velocity": Spec(_MPC.q_velocity, "velocity tracking weight (the next solve uses it)", low=0.0),
    "r_input": Spec(_MPC.r_input, "weight on u - a_ref (the next solve uses it)", low=0.0),
    "r_rate": Spec(_MPC.r_rate, "weight on u_k - u_{k-1} (the next solve uses it)", low=0.0),
    "terminal_weight": Spec(_MPC.terminal_weight, "factor on the last state's cost (the next solve uses it)",
                            low=0.0),
    "solver": Spec(_MPC.solver, "CasADi conic plugin", read_only="the solver is built at start-up"),
    "workspace_min": Spec(list(_LIMITS.workspace_min), f"state limit (5.7) [m]; {_LIVE_LIMITS}"),
    "workspace_max": Spec(list(_LIMITS.workspace_max), f"state limit (5.7) [m]; {_LIVE_LIMITS}"),
    "max_velocity": Spec(list(_LIMITS.velocity), f"per axis [m/s]; {_LIVE_LIMITS}", positive=True),
    "max_acceleration": Spec(list(_LIMITS.acceleration), f"per axis [m/s^2]; {_LIVE_LIMITS}", positive=True),
    "mass": Spec(_CONV.mass, "kg, of the thrust model (the next command uses it)", positive=True),
    "max_angle_deg": Spec(_CONV.max_angle_deg, "roll/pitch limit [deg]", positive=True, high=90.0),
    "thrust_trim": Spec(_CONV.thrust_trim, "PWM added to the model's hover thrust"),
    "tilt_compensation": Spec(_CONV.tilt_compensation, "divide thrust by cos(roll) cos(pitch)"),
    "command_lookahead_s": Spec(_TRACK.command_lookahead_s, "send the input planned this far ahead [s] "
                                "(rounded to whole dt, at most the horizon)", low=0.0),
    "yaw_gain": Spec(_TRACK.yaw_gain, "yaw rate [deg/s] per deg of yaw error"),
    "odom_timeout_s": Spec(_TRACK.odom_timeout_s, "older odometry is stale: level hover [s]", positive=True),
    "reference_timeout_s": Spec(_TRACK.reference_timeout_s, "hold position this long after a reference "
                                "ended [s]", low=0.0),
    "max_replay_ticks": Spec(_TRACK.max_replay_ticks, "solver failure: replay the previous solution this "
                             "many ticks", low=0),
    "mission": Spec("", "a mission file (or shipped name): its workspace and limits win over the "
                    "workspace_*/max_* parameters ('': those); a set that does not load is refused"),
    "path_every_ticks": Spec(5, "publish the predicted path every n-th tick", low=1),
    "reference_margin_m": Spec(0.5, "a reference point further outside the workspace is refused [m]", low=0.0),
    "reference_limit_factor": Spec(5.0, "a reference faster than this times the limits is refused", positive=True),
    "max_reference_ahead_s": Spec(60.0, "a reference starting further in the future is refused [s]", positive=True),
    "clock_timeout_s": Spec(1.0, "report /clock (or odometry, run_on_odometry) stopped this long [s]",
                            positive=True),
}
# live parameters by what applies them (on_parameters); every other one is read-only
_TRACKER_LIVE = ("q_position", "q_velocity", "r_input", "r_rate", "terminal_weight", "mass", "max_angle_deg",
                 "thrust_trim", "tilt_compensation", "command_lookahead_s", "yaw_gain", "odom_timeout_s",
                 "reference_timeout_s", "max_replay_ticks")
_LIMIT_PARAMETERS = ("workspace_min", "workspace_max", "max_velocity", "max_acceleration", "mission")
WATCHDOG_PERIOD_S = 0.25
REPORT_PERIOD_S = 1.0
# the values of every tick's DiagnosticStatus (publish_diagnostics), in this order
TICK_DIAGNOSTICS = ("mode", "solve_time_ms", "solver_status", "iterations", "tracking_error_m",
                    "state_bounds_widened", "ticks", "rejected_references", "rejected_odometry", "last_rejection",
                    "internal_errors")


def reference_from_msg(msg: MultiDOFJointTrajectory) -> Reference:
    """The reference in a message; ValueError if a point has no transform (a position is never
    made up) or the values are not a valid reference. Missing velocities or accelerations are 0
    (and then not used as tangents: the reference interpolates that level linearly)."""
    pts = msg.points
    missing = [k for k, p in enumerate(pts) if not p.transforms]
    if missing:
        raise ValueError(f"point {missing[0]} has no transform ({len(missing)} of {len(pts)} points)")
    offsets = np.array([to_seconds(p.time_from_start) for p in pts])

    def vec(items, attr):
        out = []
        for p in pts:
            seq = getattr(p, items)
            v = getattr(seq[0], attr) if seq else None
            out.append([v.x, v.y, v.z] if v is not None else [0.0, 0.0, 0.0])
        return np.array(out, float).reshape(len(pts), 3)

    return Reference(to_seconds(msg.header.stamp), offsets, vec("transforms", "translation"),
                     vec("velocities", "linear"), vec("accelerations", "linear"),
                     velocities_given=all(p.velocities for p in pts),
                     accelerations_given=all(p.accelerations for p in pts))


LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def reference_from_raw(raw: bytes) -> Reference:
    """reference_from_cdr, or for a layout it does not read, the ordinary deserialisation."""
    ref = reference_from_cdr(raw)
    return ref if ref is not None else reference_from_msg(deserialize_message(raw, MultiDOFJointTrajectory))


def limits_from_mission(name_or_path: str, base: Limits) -> Limits:
    """The mission file's workspace and per-axis limits take precedence over the parameters
    (a 2D mission keeps the parameters' altitude band). The file is read by the installed
    mission reader (ros_common.boundary.mission_limits: stl_planner's), so this package does
    not import the planner's."""
    m = mission_limits(name_or_path)
    lo, hi = list(base.workspace_min), list(base.workspace_max)
    lo[:m["dim"]], hi[:m["dim"]] = m["workspace_min"], m["workspace_max"]
    return Limits(tuple(lo), tuple(hi), (m["velocity"],) * 3, (m["acceleration"],) * 3)


def parameter_limits(v: dict) -> Limits:
    """The limits of the parameters, and over them the mission's (if `mission` is set)."""
    limits = Limits(tuple(v["workspace_min"]), tuple(v["workspace_max"]), tuple(v["max_velocity"]),
                    tuple(v["max_acceleration"]))
    return limits_from_mission(v["mission"], limits) if v["mission"] else limits


class MPCNode(NodeWithoutPublisherEvents):
    def __init__(self, **kwargs):
        super().__init__("mpc_node", **kwargs)
        self.guard = LastLine(self, lambda why: self.publish_status(
            DiagnosticStatus.ERROR, f"internal error: {why}", "internal_error"))
        v = self.p = declare(self, PARAMETERS)
        self.name, self.prefix = robot_scope(self, v["robot_name"])
        self.frame = v["world_frame"]
        self.tracker = Tracker(TrackerConfig(
            mpc=MPCConfig(dt=v["dt"], horizon=v["horizon_steps"], q_position=v["q_position"],
                          q_velocity=v["q_velocity"], r_input=v["r_input"], r_rate=v["r_rate"],
                          terminal_weight=v["terminal_weight"], solver=v["solver"]),
            limits=Limits(tuple(v["workspace_min"]), tuple(v["workspace_max"]),
                          tuple(v["max_velocity"]), tuple(v["max_acceleration"])),
            conversion=ConversionParams(mass=v["mass"], max_angle_deg=v["max_angle_deg"],
                                        thrust_trim=v["thrust_trim"],
                                        tilt_compensation=v["tilt_compensation"]),
            odom_timeout_s=v["odom_timeout_s"], reference_timeout_s=v["reference_timeout_s"],
            command_lookahead_s=v["command_lookahead_s"], yaw_gain=v["yaw_gain"],
            max_replay_ticks=v["max_replay_ticks"]))
        if v["mission"]:
            self.tracker.set_limits(parameter_limits(v))
        self.state: VehicleState | None = None
        self.cmd_pub = self.create_publisher(Twist, f"{self.prefix}cmd_vel_legacy", 10)
        self.path_pub = self.create_publisher(Path, f"{self.prefix}mpc/predicted_path", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, f"{self.prefix}odom",
                                 self.guard.wrap("odometry callback")(self.on_odometry), 10)
        # raw: read by reference_from_cdr, not deserialised into a Python object per point
        self.create_subscription(MultiDOFJointTrajectory, f"{self.prefix}reference_trajectory",
                                 self.guard.wrap("reference callback")(self.on_reference), reference_qos(10),
                                 raw=True)    # TRANSIENT_LOCAL: the plan published before we started
        # the keeper of the planner's mission start (stl_planner.boundary): re-latched here so a
        # restarted planner finds it (a killed planner's latched messages die with it)
        self.kept_mission_start = ""
        self._start_pub = None
        self.create_subscription(String, f"{self.prefix}stl_plan/mission_start",
                                 self.guard.wrap("mission start callback")(self.keep_mission_start), LATCHED)
        self.run_on_odometry = v["run_on_odometry"]
        self.path_every = max(1, int(v["path_every_ticks"]))
        if not self.run_on_odometry:
            self.create_timer(1.0 / v["rate_hz"], self.guard.wrap("control timer")(self.control_tick))
        self.ticks = 0
        self._ended_reference = None     # the reference whose end was logged
        self.odometry_count = 0
        self._odometry_stamp = -math.inf        # of the last odometry: equal stamps, time stands still
        self._last_command: Twist | None = None
        # every tick's messages, made once and refilled (publish() copies them out)
        self._command_msg = Twist()
        self._path_msg: Path | None = None     # refilled by publish_path
        self._tick_status = DiagnosticStatus(name=f"{self.name}/mpc_node", hardware_id=self.name)
        self._tick_values = {key: KeyValue(key=key) for key in TICK_DIAGNOSTICS}
        self._tick_status.values = list(self._tick_values.values())
        self._tick_diagnostics = DiagnosticArray(status=[self._tick_status])
        self.rejected_references = self.rejected_odometry = 0
        self.last_rejection = ""
        self._reported_at = {"reference": -math.inf, "odometry": -math.inf, "watchdog": -math.inf}
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_watchdog = Watchdog(v["clock_timeout_s"])
        self.odom_watchdog = Watchdog(v["clock_timeout_s"])
        if self.use_sim_time or self.run_on_odometry:
            self.create_timer(WATCHDOG_PERIOD_S, self.guard.wrap("watchdog")(self.check_inputs),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self.guard.wrap(
            "parameter callback", lambda why: SetParametersResult(successful=False, reason=f"internal error: {why}"))(
            self.on_parameters))
        timing = "on odometry" if self.run_on_odometry else f"{v['rate_hz']:g} Hz"
        self.get_logger().info(f"MPC tracking {self.cmd_pub.topic_name} with {v['solver']} ({timing})")

    def on_parameters(self, params) -> SetParametersResult:
        """A live parameter takes effect from the next tick (a weight: the next QP solve); a
        read-only one was refused by its descriptor, a bad value (or a mission that does not
        load) is refused with the reason and nothing changes."""
        checked = check_set(PARAMETERS, params)
        if not checked.successful:
            return checked
        values = dict(self.p)
        new = changed(PARAMETERS, params, values)
        try:
            limits = parameter_limits(values) if any(k in new for k in _LIMIT_PARAMETERS) else None
            self.tracker.update(**{k: x for k, x in new.items() if k in _TRACKER_LIVE})
        except (ValueError, LookupError) as err:       # MissionError, a weight the QP refuses
            return SetParametersResult(successful=False, reason=str(err).splitlines()[0])
        if limits is not None:
            self.tracker.set_limits(limits)
        self.p = values
        self.path_every = values["path_every_ticks"]
        self.clock_watchdog.timeout = self.odom_watchdog.timeout = values["clock_timeout_s"]
        if new:
            self.get_logger().info("parameters set: " + ", ".join(f"{k} = {x}" for k, x in new.items()))
        return SetParametersResult(successful=True)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def control_time(self) -> float | None:
        """The time a tick is computed for: the odometry's in lockstep, else the node's clock;
        None on sim time before the first /clock (and odometry)."""
        if self.run_on_odometry and self.state is not None:
            return self.state.time
        now = self.now()
        return None if self.use_sim_time and now == 0.0 and self.state is None else now

    def on_odometry(self, msg: Odometry):
        q, pp, tl = msg.pose.pose.orientation, msg.pose.pose.position, msg.twist.twist.linear
        stamp = to_seconds(msg.header.stamp)
        frozen, self._odometry_stamp = stamp <= self._odometry_stamp, stamp
        self.odometry_count += 1
        try:
            self.state = vehicle_state(stamp, (pp.x, pp.y, pp.z), (q.w, q.x, q.y, q.z), (tl.x, tl.y, tl.z))
        except ValueError as err:
            self.reject("odometry", str(err))     # the last good state stays (and goes stale)
        if self.run_on_odometry or self.ticks == 0:
            # the first tick (the unlock) answers the first odometry: a simulator that holds its
            # clock until the first setpoint would otherwise never let a sim-time timer fire
            self.control_tick(now=stamp)
        elif frozen and self._last_command is not None:
            # simulated time stands still (a simulator waiting for its first setpoint): the last
            # command again, in case it went out before its subscriber matched, or a fleet's
            # clock held it back (then neither clock nor timer would ever move again)
            self.cmd_pub.publish(self._last_command)

    def on_reference(self, msg):
        """A reference (the serialised message, or a MultiDOFJointTrajectory)."""
        p = self.p
        limits = self.tracker.limits
        try:
            ref = reference_from_raw(msg) if isinstance(msg, bytes) else reference_from_msg(msg)
            ref = check_reference(ref, self.control_time(), limits.workspace_min,
                                  limits.workspace_max, limits.velocity, limits.acceleration,
                                  p["reference_margin_m"], p["reference_limit_factor"],
                                  p["max_reference_ahead_s"], p["reference_timeout_s"])
        except ValueError as err:     # ReferenceRejected, or not a valid reference at all
            self.reject("reference", str(err))
            return
        self.tracker.set_reference(ref)

    def keep_mission_start(self, msg: String):
        """Latch the last mission start record again (its own echo is not re-published)."""
        if msg.data == self.kept_mission_start or len(msg.data) > MAX_START_RECORD_CHARS:
            return
        self.kept_mission_start = msg.data
        if self._start_pub is None:        # created only once there is something to keep
            self._start_pub = self.create_publisher(String, f"{self.prefix}stl_plan/mission_start", LATCHED)
        self._start_pub.publish(String(data=msg.data))

    def reject(self, what: str, reason: str):
        """Refuse an input: counted, logged (throttled), and on /diagnostics (at most 1 Hz)."""
        if what == "reference":
            self.rejected_references += 1
            keep = "keeping the last good reference"
        else:
            self.rejected_odometry += 1
            keep = "keeping the last good state"
        self.last_rejection = f"{what}: {reason}"
        self.get_logger().warn(f"rejected {what}, {keep}: {reason}", throttle_duration_sec=REPORT_PERIOD_S)
        wall = time.monotonic()
        if wall - self._reported_at[what] >= REPORT_PERIOD_S:
            self._reported_at[what] = wall
            self.publish_status(DiagnosticStatus.WARN, f"{what} rejected: {reason}", f"{what}_rejected")

    def check_inputs(self):
        """Wall-clock timer: do /clock (sim time) and, in lockstep, the odometry still come?"""
        wall = time.monotonic()
        problems = []
        if self.use_sim_time:
            if self.clock_watchdog.feed(self.get_clock().now().nanoseconds, wall):
                self.get_logger().info("/clock advances again")
            idle = self.clock_watchdog.stalled_for(wall)
            if idle is not None:
                problems.append(("clock_stopped", f"clock stopped: simulated time {self.now():.3f} s has "
                                                  f"not advanced for {idle:.1f} s of wall time"))
        if self.run_on_odometry:
            if self.odom_watchdog.feed(self.odometry_count, wall):
                self.get_logger().info("odometry arrives again")
            idle = self.odom_watchdog.stalled_for(wall)
            if idle is not None:
                problems.append(("odometry_stopped", f"no odometry for {idle:.1f} s of wall time: no "
                                                     f"control ticks (run_on_odometry)"))
        if not problems or wall - self._reported_at["watchdog"] < REPORT_PERIOD_S:
            return
        self._reported_at["watchdog"] = wall
        self.clock_watchdog.reported = self.odom_watchdog.reported = True
        message = "; ".join(m for _, m in problems) + " (is the simulator running?)"
        self.get_logger().error(message, throttle_duration_sec=5.0)
        self.publish_status(DiagnosticStatus.ERROR, message, problems[0][0])

    def control_tick(self, now: float | None = None):
        now = self.now() if now is None else now
        result = self.tracker.tick(now, self.state)
        cmd = self._command_msg
        c = result.command
        cmd.linear.y, cmd.linear.x, cmd.angular.z, cmd.linear.z = c.roll_deg, c.pitch_deg, c.yaw_rate_deg, c.thrust
        self.cmd_pub.publish(cmd)
        self._last_command = cmd
        self.ticks += 1
        ref = self.tracker.reference
        if result.mode == "reference_ended" and ref is not None and ref is not self._ended_reference:
            self._ended_reference = ref          # the terminal line, once per reference
            self.get_logger().info(f"reference ended at {ref.end_time:.2f} s: holding its last point "
                                   f"({', '.join(f'{x:.2f}' for x in ref.positions[-1])})")
        if result.predicted is not None and self.ticks % self.path_every == 0:
            self.publish_path(now, result.predicted)      # for RViz; 10 Hz is plenty
        self.publish_diagnostics(now, result)

    def publish_path(self, now: float, positions: np.ndarray):
        """Every PATH_STRIDE-th predicted position as a nav_msgs/Path, pose k stamped at its
        step's time (for RViz: 21 poses 0.1 s apart instead of 101 cost 5x less in the control
        thread)."""
        dt = self.tracker.cfg.mpc.dt
        steps = np.arange(0, len(positions), PATH_STRIDE)
        self._path_msg = poses_msg(now, self.frame, now + dt * steps, positions[steps], reuse=self._path_msg)
        self.path_pub.publish(self._path_msg)

    def _fault_values(self):
        return [("rejected_references", self.rejected_references),
                ("rejected_odometry", self.rejected_odometry), ("last_rejection", self.last_rejection),
                ("internal_errors", self.guard.count)]

    def publish_status(self, level: int, message: str, mode: str):
        """A diagnostic that is not a tick's (rejections, the watchdog)."""
        status = DiagnosticStatus(name=f"{self.name}/mpc_node", hardware_id=self.name, level=level,
                                  message=message)
        status.values = [KeyValue(key=k, value=str(val)) for k, val in
                         [("mode", mode), ("ticks", self.ticks)] + self._fault_values()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_time(self.now())
        self.diag_pub.publish(msg)

    def publish_diagnostics(self, now: float, r):
        """The tick's status (TICK_DIAGNOSTICS), in the message made for it at start-up."""
        status = self._tick_status
        fallback = r.mode not in ("tracking", "reference_ended", "unlock", "no_odometry")
        status.level = DiagnosticStatus.WARN if fallback else DiagnosticStatus.OK
        status.message = r.mode
        values = self._tick_values
        for key, value in (
                ("mode", r.mode), ("solve_time_ms", f"{r.solve_time * 1e3:.3f}"),
                ("solver_status", r.solver_status), ("iterations", r.iterations),
                ("tracking_error_m", "nan" if math.isnan(r.tracking_error) else f"{r.tracking_error:.4f}"),
                ("state_bounds_widened", r.widened), ("ticks", self.ticks), *self._fault_values()):
            values[key].value = str(value)
        msg = self._tick_diagnostics
        msg.header.stamp.sec, msg.header.stamp.nanosec = time_parts(now)
        self.diag_pub.publish(msg)


def main(args=None):
    run_node(MPCNode, args)


if __name__ == "__main__":
    main()
