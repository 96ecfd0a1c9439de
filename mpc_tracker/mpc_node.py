"""mpc_node: tracks the planner's reference with a 50 Hz QP MPC and flies the Crazyflie.

Subscribes  /<name>/odom                  nav_msgs/Odometry  (pose in world, twist in the body frame)
            /<name>/reference_trajectory  trajectory_msgs/MultiDOFJointTrajectory
                                          header.stamp = plan start; per point time_from_start,
                                          transforms[0].translation, velocities[0].linear,
                                          accelerations[0].linear
Publishes   /<name>/cmd_vel_legacy        geometry_msgs/Twist (roll/pitch deg, yaw rate deg/s, thrust PWM)
            /<name>/mpc/predicted_path    nav_msgs/Path, the predicted 2 s
            /diagnostics                  diagnostic_msgs/DiagnosticArray: solve time, status,
                                          iterations, tracking error, mode (fallback state)

Runs on a `rate_hz` timer, or (run_on_odometry, for the simulator's lockstep) once per odometry
message. With use_sim_time the timer follows /clock.
"""
from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

from crazyflie_sim.dynamics import euler_from_quaternion, rotation_matrix

from .conversion import ConversionParams
from .mpc import Limits, MPCConfig
from .reference import Reference
from .tracker import Tracker, TrackerConfig, VehicleState
from stl_planner.ros_main import run_node
from stl_planner.ros_messages import to_seconds, to_time


def reference_from_msg(msg: MultiDOFJointTrajectory) -> Reference:
    pts = msg.points
    offsets = np.array([to_seconds(p.time_from_start) for p in pts])

    def vec(items, attr):
        out = []
        for p in pts:
            seq = getattr(p, items)
            v = getattr(seq[0], attr) if seq else None
            out.append([v.x, v.y, v.z] if v is not None else [0.0, 0.0, 0.0])
        return np.array(out, float).reshape(len(pts), 3)

    return Reference(to_seconds(msg.header.stamp), offsets, vec("transforms", "translation"),
                     vec("velocities", "linear"), vec("accelerations", "linear"))


def limits_from_mission(name_or_path: str, base: Limits) -> Limits:
    """The mission file's workspace and per-axis limits take precedence over the parameters
    (a 2D mission keeps the parameters' altitude band)."""
    from stl_planner.mission import load_mission, resolve_mission

    m = load_mission(resolve_mission(name_or_path))
    lo, hi = list(base.workspace_min), list(base.workspace_max)
    lo[:m.dim], hi[:m.dim] = m.workspace.lo.tolist(), m.workspace.hi.tolist()
    return Limits(tuple(lo), tuple(hi), (m.limits.velocity,) * 3, (m.limits.acceleration,) * 3)


class MPCNode(Node):
    def __init__(self, **kwargs):
        super().__init__("mpc_node", **kwargs)
        params = self.declare_parameters("", [
            ("robot_name", "cf1"), ("world_frame", "world"), ("rate_hz", 50.0),
            ("run_on_odometry", False), ("dt", 0.02), ("horizon_steps", 100),
            ("q_position", 10.0), ("q_velocity", 1.0), ("r_input", 0.5), ("r_rate", 2.0),
            ("terminal_weight", 10.0), ("solver", "osqp"),
            ("workspace_min", [-1.5, -1.5, 0.0]), ("workspace_max", [1.5, 1.5, 2.0]),
            ("max_velocity", [0.5, 0.5, 0.5]), ("max_acceleration", [0.25, 0.25, 0.25]),
            ("mass", 0.034), ("max_angle_deg", 20.0), ("thrust_trim", 0.0),
            ("tilt_compensation", True), ("command_lookahead_s", 0.0), ("yaw_gain", 2.0),
            ("odom_timeout_s", 0.25), ("reference_timeout_s", 1.0), ("max_replay_ticks", 10),
            ("mission", ""), ("path_every_ticks", 5),
        ])
        v = {p.name: p.value for p in params}
        self.name, self.frame = v["robot_name"], v["world_frame"]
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
            self.tracker.set_limits(limits_from_mission(v["mission"], self.tracker.limits))
        self.state: VehicleState | None = None
        self.cmd_pub = self.create_publisher(Twist, f"/{self.name}/cmd_vel_legacy", 10)
        self.path_pub = self.create_publisher(Path, f"/{self.name}/mpc/predicted_path", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, f"/{self.name}/odom", self.on_odometry, 10)
        self.create_subscription(MultiDOFJointTrajectory, f"/{self.name}/reference_trajectory",
                                 self.on_reference, 10)
        self.run_on_odometry = v["run_on_odometry"]
        self.path_every = max(1, int(v["path_every_ticks"]))
        if not self.run_on_odometry:
            self.create_timer(1.0 / v["rate_hz"], self.control_tick)
        self.ticks = 0
        timing = "on odometry" if self.run_on_odometry else f"{v['rate_hz']:g} Hz"
        self.get_logger().info(f"MPC tracking /{self.name} with {v['solver']} ({timing})")

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odometry(self, msg: Odometry):
        q = msg.pose.pose.orientation
        quat = (q.w, q.x, q.y, q.z)
        R = rotation_matrix(quat)
        tl = msg.twist.twist.linear
        body = (tl.x, tl.y, tl.z)
        world_v = np.array([sum(R[i][j] * body[j] for j in range(3)) for i in range(3)])  # twist is in the body frame
        pp = msg.pose.pose.position
        self.state = VehicleState(to_seconds(msg.header.stamp), np.array([pp.x, pp.y, pp.z]),
                                  world_v, euler_from_quaternion(quat)[2])
        if self.run_on_odometry or self.ticks == 0:
            # the first tick (the unlock) answers the first odometry: a simulator that holds its
            # clock until the first setpoint would otherwise never let a sim-time timer fire
            self.control_tick(now=self.state.time)

    def on_reference(self, msg: MultiDOFJointTrajectory):
        try:
            self.tracker.set_reference(reference_from_msg(msg))
        except ValueError as err:
            self.get_logger().warn(f"ignored a reference: {err}")

    def control_tick(self, now: float | None = None):
        now = self.now() if now is None else now
        result = self.tracker.tick(now, self.state)
        cmd = Twist()
        c = result.command
        cmd.linear.y, cmd.linear.x, cmd.angular.z, cmd.linear.z = c.roll_deg, c.pitch_deg, c.yaw_rate_deg, c.thrust
        self.cmd_pub.publish(cmd)
        self.ticks += 1
        if result.predicted is not None and self.ticks % self.path_every == 0:
            self.publish_path(now, result.predicted)      # for RViz; 10 Hz is plenty
        self.publish_diagnostics(now, result)

    def publish_path(self, now: float, positions: np.ndarray):
        path = Path()
        path.header.stamp = to_time(now)
        path.header.frame_id = self.frame
        dt = self.tracker.cfg.mpc.dt
        for k, p in enumerate(positions):
            pose = PoseStamped()
            pose.header.frame_id = self.frame
            pose.header.stamp = to_time(now + k * dt)
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, p)
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self.path_pub.publish(path)

    def publish_diagnostics(self, now: float, r):
        status = DiagnosticStatus(name=f"{self.name}/mpc_node", hardware_id=self.name)
        fallback = r.mode not in ("tracking", "reference_ended", "unlock", "no_odometry")
        status.level = DiagnosticStatus.WARN if fallback else DiagnosticStatus.OK
        status.message = r.mode
        status.values = [KeyValue(key=k, value=str(val)) for k, val in (
            ("mode", r.mode), ("solve_time_ms", f"{r.solve_time * 1e3:.3f}"),
            ("solver_status", r.solver_status), ("iterations", r.iterations),
            ("tracking_error_m", "nan" if math.isnan(r.tracking_error) else f"{r.tracking_error:.4f}"),
            ("state_bounds_widened", r.widened), ("ticks", self.ticks))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_time(now)
        self.diag_pub.publish(msg)


def main(args=None):
    run_node(MPCNode, args)


if __name__ == "__main__":
    main()
