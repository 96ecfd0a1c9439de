"""sim_node: a simulated Crazyflie 2.1 on Crazyswarm2's topics.

Subscribes  /<name>/cmd_vel_legacy  geometry_msgs/Twist   linear.y roll [deg], linear.x pitch [deg]
                                                          (+ accelerates toward +x), angular.z yaw
                                                          rate [deg/s], linear.z thrust [PWM 0..60000]
            /<name>/controller/cmd_vel_legacy  the same, before a fleet's barrier (lockstep_barrier)
Publishes   /<name>/pose            geometry_msgs/PoseStamped   frame `world`
            /<name>/odom            nav_msgs/Odometry     pose in `world`; twist in the body frame
                                                          (child_frame_id = <name>), as REP-105 says
            /clock                  rosgraph_msgs/Clock   the simulator owns time
            /diagnostics            diagnostic_msgs/DiagnosticArray  1 Hz

Time modes (parameter `lockstep`):
* real time: simulated time follows the wall clock times `real_time_factor`; pose and odometry
  at `publish_rate_hz`, /clock with every publication.
* lockstep: after each received command the simulator advances one `control_period_s` and
  publishes /clock, pose and odometry once; with no command for `lockstep_timeout_s` of wall
  time it advances anyway (the firmware watchdog then acts), so runs are deterministic and as
  fast as the nodes compute. Behind a fleet's barrier (`lockstep_barrier`) it does not while the
  controller's own command for the step is on its way (another vehicle is still computing) and
  a barrier publishes the commands.
With `wait_for_first_command`, time stands still until the first setpoint, so a vehicle that
starts hovering does not fall while the other nodes come up.
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from .disturbances import DisturbanceConfig
from .dynamics import rotation_matrix
from .params import VehicleParams
from .simulator import SimConfig, Simulator
from ros_common.naming import robot_scope
from ros_common.node import NodeWithoutPublisherEvents, naming_parameters, run_node
from ros_common.params import Spec, changed, check_set, declare
from ros_common.stamps import time_parts, to_time

# the defaults are the cores' (SimConfig, VehicleParams, DisturbanceConfig): one place
_SIM, _VEHICLE, _DIST = SimConfig(), VehicleParams(), DisturbanceConfig()
_BUILT = "the simulated vehicle is built with it at start-up (restart the node)"
_SEEDED = ("drawn into the seeded disturbance streams at start-up: a live change would break "
           "`seed`'s promise that a run repeats exactly")
PARAMETERS = {
    **naming_parameters("topics <robot_name>/cmd_vel_legacy, pose, odom", "frame_id of pose and odometry"),
    "initial_position": Spec(list(_SIM.initial_position), "[m]", read_only="where the vehicle starts"),
    "start_hovering": Spec(_SIM.start_hovering, "false: resting on the ground at initial_position",
                           read_only="how the vehicle starts"),
    "physics_rate_hz": Spec(_SIM.physics_rate_hz, ">= 500; a whole multiple of the 500 Hz onboard "
                            "controller", low=500.0, read_only=_BUILT),
    "publish_rate_hz": Spec(100.0, "pose/odom rate in real-time mode", positive=True, high=1000.0,
                            read_only="the publishing timer is created at start-up"),
    "real_time_factor": Spec(1.0, "simulated time per wall time, real-time mode (set live: the "
                             "simulated clock goes on from where it is at the new rate)", positive=True),
    "lockstep": Spec(False, "advance control_period_s per received command",
                     read_only="the time mode is chosen at start-up"),
    "control_period_s": Spec(0.02, "lockstep: simulated time per command [s] (the next command uses it)",
                             positive=True, high=1.0),
    "lockstep_timeout_s": Spec(0.5, "lockstep: advance anyway after this much wall time [s] (checked "
                               "every 50 ms at most)", positive=True),
    "wait_for_first_command": Spec(True, "time stands still until the first setpoint (once one came, "
                                   "setting it changes nothing)"),
    "lockstep_barrier": Spec(False, "lockstep: the commands on cmd_vel_legacy come through a fleet's barrier "
                             "(fleet_clock), the controller's own on controller/cmd_vel_legacy; a step the "
                             "controller has commanded does not time out while the barrier holds it",
                             read_only="the subscriptions are made at start-up"),
    "position_noise": Spec(_SIM.position_noise, "std [m]", low=0.0, read_only=_SEEDED),
    "velocity_noise": Spec(_SIM.velocity_noise, "std [m/s]", low=0.0, read_only=_SEEDED),
    "seed": Spec(_SIM.seed, "seed of the noise and of every disturbance (the same seed repeats a run "
                 "exactly)", low=0, high=2 ** 32 - 1, read_only=_SEEDED),
    # seeded disturbances (disturbances.DisturbanceConfig), all off by default
    "wind": Spec(list(_DIST.wind), "constant wind, world frame [m/s]", read_only=_SEEDED),
    "gust_rms": Spec(_DIST.gust_rms, "RMS of the first-order Gauss-Markov gusts per axis [m/s]", low=0.0,
                     read_only=_SEEDED),
    "gust_time_constant": Spec(_DIST.gust_time_constant, "gust correlation time [s]", positive=True,
                               read_only=_SEEDED),
    "wind_drag_coefficient": Spec(_DIST.drag_coefficient, "drag per m/s of relative air speed [N s/m]",
                                  low=0.0, read_only=_SEEDED),
    "motor_thrust_std": Spec(_DIST.motor_thrust_std, "std of each motor's thrust factor, drawn once from "
                             "N(1, std)", low=0.0, read_only=_SEEDED),
    "motor_thrust_factors": Spec([1.0, 1.0, 1.0, 1.0], "explicit thrust factors M1..M4 (all 1: none)",
                                 low=0.0, read_only=_SEEDED),
    "payload_mass": Spec(_DIST.payload_mass, "extra mass the controller is not told about [kg]", low=0.0,
                         read_only=_BUILT),
    "payload_offset": Spec(_DIST.payload_offset, "payload below the centre of mass [m]", low=0.0,
                           read_only=_BUILT),
    "pose_position_std": Spec(_DIST.pose_position_std, "noise on the published position [m]", low=0.0,
                              read_only=_SEEDED),
    "pose_velocity_std": Spec(_DIST.pose_velocity_std, "noise on the published velocity [m/s]", low=0.0,
                              read_only=_SEEDED),
    "pose_yaw_std": Spec(_DIST.pose_yaw_std, "noise on the published yaw [rad]", low=0.0, read_only=_SEEDED),
    "pose_latency": Spec(_DIST.pose_latency, "delay of pose and odometry [s]", low=0.0, read_only=_BUILT),
    "motor_time_constant": Spec(_VEHICLE.motor_time_constant, "first-order rpm lag [s] (0: none)", low=0.0,
                                read_only=_BUILT),
    "linear_drag": Spec(_VEHICLE.linear_drag, "N per m/s", low=0.0, read_only=_BUILT),
    "autostart": Spec(True, "start publishing at once (a runner may start it later)",
                      read_only="read once, when the node is constructed"),
}


def disturbance_config(val: dict) -> DisturbanceConfig:
    """The node's disturbance parameters as the simulator's settings."""
    factors = tuple(val["motor_thrust_factors"])
    return DisturbanceConfig(
        seed=val["seed"], wind=tuple(val["wind"]), gust_rms=val["gust_rms"],
        gust_time_constant=val["gust_time_constant"], drag_coefficient=val["wind_drag_coefficient"],
        motor_thrust_std=val["motor_thrust_std"],
        motor_thrust_factors=None if factors == (1.0, 1.0, 1.0, 1.0) else factors,
        payload_mass=val["payload_mass"], payload_offset=val["payload_offset"],
        pose_position_std=val["pose_position_std"], pose_velocity_std=val["pose_velocity_std"],
        pose_yaw_std=val["pose_yaw_std"], pose_latency=val["pose_latency"])


class SimNode(NodeWithoutPublisherEvents):
    def __init__(self, **kwargs):
        super().__init__("sim_node", **kwargs)
        val = self.p = declare(self, PARAMETERS)
        self.add_on_set_parameters_callback(self.on_parameters)
        self.name, prefix = robot_scope(self, val["robot_name"])
        self.frame = val["world_frame"]
        self.lockstep, self.period = val["lockstep"], val["control_period_s"]
        self.rtf, self.timeout = val["real_time_factor"], val["lockstep_timeout_s"]
        self.wait_first = val["wait_for_first_command"]
        self.sim = Simulator(SimConfig(
            initial_position=tuple(val["initial_position"]), start_hovering=val["start_hovering"],
            physics_rate_hz=val["physics_rate_hz"], position_noise=val["position_noise"],
            velocity_noise=val["velocity_noise"], seed=val["seed"],
            vehicle=VehicleParams(motor_time_constant=val["motor_time_constant"],
                                  linear_drag=val["linear_drag"]),
            disturbances=disturbance_config(val)))
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pose_pub = self.create_publisher(PoseStamped, f"{prefix}pose", qos)
        self.odom_pub = self.create_publisher(Odometry, f"{prefix}odom", qos)
        self.clock_pub = self.create_publisher(Clock, "/clock", qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._commands_in = self.create_subscription(Twist, f"{prefix}cmd_vel_legacy", self.on_command, qos)
        # behind a fleet's barrier a step waits for the slowest vehicle's command, not for this
        # controller's: only a controller that has not answered the last step times out
        # (otherwise every replan longer than the timeout let the other vehicles run ahead)
        self.commanded = False     # the controller answered the last step; the barrier holds it
        if self.lockstep and val["lockstep_barrier"]:
            self.create_subscription(Twist, f"{prefix}controller/cmd_vel_legacy", self.on_controller_command,
                                     qos, raw=True)
        # the state's messages, made once and refilled for every publication (a lockstep step
        # publishes all three; publish() copies them out)
        self._clock_msg, self._pose_msg, self._odom_msg = Clock(), PoseStamped(), Odometry()
        self._pose_msg.header.frame_id = self._odom_msg.header.frame_id = self.frame
        self._odom_msg.child_frame_id = self.name
        self.commands = 0
        self.rejected_logged_at = -math.inf
        self.wall_start: float | None = None
        self.sim_at_wall_start = 0.0
        self.wall_clock = time.monotonic     # (a test replaces it)
        self.timeout_check_period = 0.05
        self.last_step_wall = self.last_timeout_check = self.wall_clock()
        self.publish_period = 1.0 / val["publish_rate_hz"]
        self.started = False
        mode = "lockstep" if self.lockstep else f"real time x{self.rtf:g}"
        self.get_logger().info(f"simulating {self.name} on {self.pose_pub.topic_name} ({mode})")
        if val["autostart"]:
            self.start()

    def start(self):
        """Begin publishing (a runner that records everything starts us once its recorder
        has discovered every publisher)."""
        if self.started:
            return
        self.started = True
        if self.lockstep:
            self.timeout_check_period = min(self.timeout, 0.05)
            self.create_timer(self.timeout_check_period, self.on_lockstep_timeout)
        else:
            self.create_timer(self.publish_period, self.on_realtime_tick)
        self.create_timer(1.0, self.publish_diagnostics)
        self.last_step_wall = self.last_timeout_check = self.wall_clock()
        self.publish_state()

    def on_parameters(self, params):
        """real_time_factor, control_period_s, lockstep_timeout_s and wait_for_first_command
        take effect at once; the others are read-only (their descriptors refuse a set)."""
        checked = check_set(PARAMETERS, params)
        if not checked.successful:
            return checked
        new = changed(PARAMETERS, params, self.p)
        if "real_time_factor" in new:
            self.set_real_time_factor(new["real_time_factor"])
        self.period = self.p["control_period_s"]
        self.timeout = self.p["lockstep_timeout_s"]
        self.wait_first = self.p["wait_for_first_command"]
        if new:
            self.get_logger().info("parameters set: " + ", ".join(f"{k} = {x}" for k, x in new.items()))
        return checked

    def set_real_time_factor(self, rtf: float):
        """From now on simulated time runs `rtf` times the wall clock, from where it is (no jump)."""
        if self.wall_start is not None:
            self.wall_start, self.sim_at_wall_start = time.monotonic(), self.sim.time
        self.rtf = rtf

    # ------------------------------------------------------------------ inputs
    def on_command(self, msg: Twist):
        if not self.started:
            return
        ok = self.sim.command(msg.linear.y, msg.linear.x, msg.angular.z, msg.linear.z)
        if not ok:
            now = time.monotonic()
            if now - self.rejected_logged_at > 1.0:
                self.rejected_logged_at = now
                self.get_logger().warn(
                    f"rejected {self.sim.controller.rejected} setpoint(s) so far: non-finite or out "
                    f"of range (roll {msg.linear.y}, pitch {msg.linear.x}, yaw rate {msg.angular.z}, "
                    f"thrust {msg.linear.z})")
            if self.lockstep:
                self.commanded = False    # refused: the step waits for the timeout, as with no command
                return
        self.commands += ok
        if self.lockstep:
            self.step_lockstep()

    def on_controller_command(self, _raw: bytes):
        """The controller's command on its way through the barrier (lockstep_barrier)."""
        self.commanded = self.started

    # ------------------------------------------------------------------ time
    def step_lockstep(self):
        self.commanded = False
        self.sim.advance(self.period)
        self.last_step_wall = self.wall_clock()
        self.publish_state()

    def on_lockstep_timeout(self):
        now = self.wall_clock()
        if now - self.last_timeout_check > max(self.timeout, 2.0 * self.timeout_check_period):
            # this timer itself ran late: the executor was busy with another node's long
            # callback (a replan on stl-mission's shared executor), and the command that
            # callback held up may be queued behind us; advancing without it made a lockstep
            # run depend on how long a replan took. The timeout counts from here.
            self.last_step_wall = now
        self.last_timeout_check = now
        if now - self.last_step_wall < self.timeout:
            return
        if self.commands == 0 and self.wait_first:
            # nobody is flying yet: say where we are, keep time still (also behind a barrier: a
            # first command may have gone out before fleet_clock heard the controller)
            self.last_step_wall = now
            self.publish_state()
            return
        if self.commanded and self.count_publishers(self._commands_in.topic_name):
            # the barrier holds the controller's answer (lockstep_barrier); with no barrier there
            # (fleet_clock gone) nothing would ever let it through: time goes on as without one
            return
        self.step_lockstep()

    def on_realtime_tick(self):
        now = time.monotonic()
        if self.wall_start is None:
            if self.wait_first and self.commands == 0:
                self.publish_state()
                return
            self.wall_start, self.sim_at_wall_start = now, self.sim.time
        target = self.sim_at_wall_start + (now - self.wall_start) * self.rtf
        if target > self.sim.time:
            self.sim.advance(target - self.sim.time)
        self.publish_state()

    # ------------------------------------------------------------------ outputs
    def publish_state(self):
        m = self.sim.measure()
        sec, nanosec = time_parts(m.time)
        clock, pose, odom = self._clock_msg, self._pose_msg, self._odom_msg
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        self.clock_pub.publish(clock)
        for stamp in (pose.header.stamp, odom.header.stamp):
            stamp.sec, stamp.nanosec = sec, nanosec
        for target in (pose.pose, odom.pose.pose):
            pp, po = target.position, target.orientation
            pp.x, pp.y, pp.z = m.position
            po.w, po.x, po.y, po.z = m.quaternion
        self.pose_pub.publish(pose)
        R = rotation_matrix(m.quaternion)
        vb = [sum(R[i][j] * m.velocity[i] for i in range(3)) for j in range(3)]   # R^T v
        tl, ta = odom.twist.twist.linear, odom.twist.twist.angular
        tl.x, tl.y, tl.z = vb
        ta.x, ta.y, ta.z = m.body_rates
        self.odom_pub.publish(odom)

    def publish_diagnostics(self):
        ctrl = self.sim.controller
        status = DiagnosticStatus(name=f"{self.name}/sim_node", hardware_id=self.name)
        watchdog = ctrl.watchdog_state(self.sim.time)
        status.level = DiagnosticStatus.OK if watchdog == "ok" else DiagnosticStatus.WARN
        status.message = "flying" if watchdog == "ok" else f"watchdog: {watchdog}"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ("sim_time_s", f"{self.sim.time:.3f}"), ("commands", self.commands),
            ("rejected_commands", ctrl.rejected), ("thrust_locked", ctrl.thrust_locked),
            ("nonfinite_state_resets", self.sim.nonfinite_resets),
            ("watchdog", watchdog), ("mode", "lockstep" if self.lockstep else f"real time x{self.rtf:g}"))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_time(self.sim.time)
        self.diag_pub.publish(msg)


def main(args=None):
    run_node(SimNode, args)


if __name__ == "__main__":
    main()
