"""planner_node: plans an STL mission on a spline and replans it online while the vehicle flies.

Subscribes  /<name>/odom                      nav_msgs/Odometry (position in world)
            /<name>/stl_plan/mission          std_msgs/String: a new mission as YAML
Publishes   /<name>/reference_trajectory      trajectory_msgs/MultiDOFJointTrajectory, the spline
                                              every 20 ms with velocities and accelerations;
                                              header.stamp = the time the plan starts
            /<name>/stl_plan/path             nav_msgs/Path (the same spline, for RViz)
            /<name>/stl_plan/markers          visualization_msgs/MarkerArray: regions by role,
                                              control points, the hull bound of each segment
            /<name>/stl_plan/mission_active   std_msgs/String (latched): the mission being flown
            /diagnostics                      solve time, iterations, status, robustness, the
                                              formula still to be satisfied

Parameters (config/planner.yaml): mission, spline, mode, N, k, gamma, replan_period_s,
solve_deadline_s, altitude_2d (2D missions fly at this height), safety_margin.
"""
from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from .mission import MissionError, mission_from_yaml, resolve_mission
from .online import OnlineReplanner
from .planner import PlannerOptions, options_for
from .ros_messages import markers_msg, path_msg, reference_msg, to_seconds, to_time
from .ros_main import run_node

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class PlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("planner_node", **kwargs)
        params = self.declare_parameters("", [
            ("robot_name", "cf1"), ("world_frame", "world"), ("mission", "many_target_2d"),
            ("spline", "catmull_rom"), ("mode", "robust"), ("N", 0), ("k", 50.0), ("gamma", 0.0),
            ("replan_period_s", 0.2), ("solve_deadline_s", 0.1), ("altitude_2d", 0.5),
            ("safety_margin", 0.0), ("deadline_margin_s", 2.0), ("sample_period_s", 0.02),
        ])
        self.p = {q.name: q.value for q in params}
        self.name, self.frame = self.p["robot_name"], self.p["world_frame"]
        ns = f"/{self.name}"
        self.ref_pub = self.create_publisher(MultiDOFJointTrajectory, f"{ns}/reference_trajectory", 10)
        self.path_pub = self.create_publisher(Path, f"{ns}/stl_plan/path", 10)
        self.marker_pub = self.create_publisher(MarkerArray, f"{ns}/stl_plan/markers", 10)
        self.mission_pub = self.create_publisher(String, f"{ns}/stl_plan/mission_active", LATCHED)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, f"{ns}/odom", self.on_odometry, 10)
        self.create_subscription(String, f"{ns}/stl_plan/mission", self.on_mission, 10)
        self.position: np.ndarray | None = None
        self.mission_start: float | None = None
        self.replans = self.dropped = 0
        self.online: OnlineReplanner | None = None
        self.last_reject = ""
        path = resolve_mission(self.p["mission"])
        try:
            text = path.read_text()
        except OSError as err:
            raise MissionError(str(path), "(file)", f"cannot read: {err.strerror or err}") from None
        if not self.load(text, str(path)):
            raise MissionError(str(path), "(mission)", self.last_reject)
        self.add_on_set_parameters_callback(self.on_parameters)
        self.create_timer(self.p["replan_period_s"], self.replan)

    # ------------------------------------------------------------------ missions
    def options(self, mission) -> PlannerOptions:
        p = self.p
        return options_for(mission, spline=p["spline"], mode=p["mode"], N=p["N"] or None,
                           k=p["k"], gamma=p["gamma"] or None, safety_margin=p["safety_margin"],
                           deadline_margin_s=p["deadline_margin_s"])

    def load(self, text: str, source: str) -> bool:
        """Switch to a mission (YAML text); a bad one is rejected and the current one continues."""
        try:
            mission = mission_from_yaml(text, source)
            online = OnlineReplanner(mission, self.options(mission), self.p["solve_deadline_s"])
        except (MissionError, ValueError) as err:
            self.last_reject = str(err).splitlines()[0]
            self.get_logger().error(f"mission rejected, keeping the current one: {err}")
            self.publish_diagnostics(None, f"mission rejected: {self.last_reject}")
            return False
        self.mission, self.online, self.mission_start = mission, online, None
        self.mission_pub.publish(String(data=text))
        self.get_logger().info(f"mission '{mission.name}' ({mission.dim}D, T = {mission.horizon:g} s): "
                               f"{mission.spec_text}  [NLP built in {online.build_time * 1e3:.0f} ms]")
        return True

    def on_mission(self, msg: String):
        self.load(msg.data, "/stl_plan/mission")

    def on_parameters(self, params) -> SetParametersResult:
        """`ros2 param set /planner_node mission <file or name>` switches missions too."""
        for param in params:
            if param.name == "mission":
                path = resolve_mission(param.value)
                try:
                    text = path.read_text()
                except OSError as err:
                    return SetParametersResult(successful=False, reason=f"{path}: cannot read: {err.strerror}")
                if not self.load(text, str(path)):
                    return SetParametersResult(successful=False, reason=self.last_reject)
            elif param.name in self.p and param.name != "mission":
                return SetParametersResult(successful=False,
                                           reason=f"{param.name} is read at start-up only")
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ replanning
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odometry(self, msg: Odometry):
        p = msg.pose.pose.position
        self.position = np.array([p.x, p.y, p.z])
        if self.mission_start is not None:
            t = to_seconds(msg.header.stamp) - self.mission_start
            self.online.observe(t, self.position)

    def replan(self):
        if self.position is None:
            return
        now = self.now()
        if self.mission_start is None:
            self.mission_start = now          # mission time 0: the first plan
        t = now - self.mission_start
        if t > self.mission.horizon:
            return
        result = self.online.replan(t, self.position)
        if result.complete:
            self.publish_diagnostics(result, result.reason)
            return
        if result.accepted:
            self.replans += 1
            stamp = to_time(self.mission_start + t)
            altitude = self.p["altitude_2d"]
            plan = result.plan
            self.ref_pub.publish(reference_msg(plan, t, stamp, self.frame, altitude, self.p["sample_period_s"]))
            self.path_pub.publish(path_msg(plan, t, self.mission_start, self.frame, altitude))
            self.marker_pub.publish(markers_msg(self.mission, plan, self.frame, altitude))
        else:
            self.dropped += 1
            self.get_logger().warn(f"replan at t = {t:.2f} s dropped: {result.reason}",
                                   throttle_duration_sec=1.0)
        self.publish_diagnostics(result, "plan accepted" if result.accepted else result.reason)

    def publish_diagnostics(self, result, message: str):
        status = DiagnosticStatus(name=f"{self.name}/planner_node", hardware_id=self.name)
        ok = result is not None and (result.accepted or result.complete)
        status.level = DiagnosticStatus.OK if ok else DiagnosticStatus.WARN
        status.message = message
        values = [("mission", self.mission.name if hasattr(self, "mission") else ""),
                  ("replans", self.replans), ("dropped", self.dropped)]
        if result is not None and result.complete:
            values.append(("complete", True))
        elif result is not None:
            plan = result.plan
            values += [("accepted", result.accepted), ("solve_time_ms", f"{result.solve_time * 1e3:.3f}"),
                       ("iterations", plan.iterations if plan else -1),
                       ("status", plan.status if plan else ""),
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
