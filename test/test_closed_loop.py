"""Closed-loop missions with real rclpy nodes: in one process (stl-mission), and as three
separate processes talking over DDS; plus the planner's mission-update path."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rosutil import Spinner, domain_id, wait_for
from stl_planner.analysis import read_bag
from stl_planner.mission import load_mission
from stl_planner.planner_node import PlannerNode
from stl_planner.robustness import SampledTrajectory, robustness

ROOT = Path(__file__).resolve().parent.parent
SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


@pytest.mark.timeout(120)
def test_short_mission_in_lockstep_satisfies_its_spec_and_records_everything(short_flight):
    bag, report, r = short_flight
    assert r["satisfied"] and r["robustness"] > 0.05
    assert r["min_obstacle_clearance"] > 0
    assert r["replans"] >= 10 and r["planner_solve_time_max_s"] < 1.0
    assert json.loads(report.read_text()) == r
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    data = read_bag(bag)
    n = {topic: len(msgs) for topic, msgs in data.messages.items()}
    steps = n["/cf1/pose"]
    assert steps >= 24 / 0.02                              # 50 Hz of simulated time, 24 s
    assert n["/cf1/odom"] == n["/clock"] == steps
    assert abs(n["/cf1/cmd_vel_legacy"] - steps) <= 1      # one command per period
    assert n["/cf1/reference_trajectory"] == n["/cf1/stl_plan/path"] == n["/cf1/stl_plan/markers"] == r["replans"]
    assert n["/cf1/stl_plan/run_info"] == 1
    assert n["/cf1/stl_plan/mission_active"] == 1
    assert n["/cf1/mpc/predicted_path"] >= steps // 5 - 1
    assert data.types["/cf1/reference_trajectory"] == "trajectory_msgs/msg/MultiDOFJointTrajectory"
    # a flown trajectory re-evaluated here agrees with the report
    m = load_mission(SHORT)
    t0 = data.get("/cf1/reference_trajectory")[0][1].header.stamp
    t0 = t0.sec + t0.nanosec * 1e-9
    poses = data.get("/cf1/pose")
    T = np.array([p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 - t0 for _, p in poses])
    P = np.array([[p.pose.position.x, p.pose.position.y] for _, p in poses])
    keep = T >= -1e-9
    assert robustness(m.formula, SampledTrajectory(T[keep], P[keep]), m.regions) == pytest.approx(r["robustness"])


class MissionProbe(Node):
    def __init__(self, context):
        super().__init__("mission_probe", context=context)
        self.diags, self.refs, self.active = [], [], []
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        self.create_subscription(MultiDOFJointTrajectory, "/cf1/reference_trajectory", self.refs.append, 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, "/cf1/stl_plan/mission_active", self.active.append, latched)
        self.mission = self.create_publisher(String, "/cf1/stl_plan/mission", 10)
        self.odom = self.create_publisher(__import__("nav_msgs.msg", fromlist=["Odometry"]).Odometry, "/cf1/odom", 10)

    def planner_status(self):
        for msg in reversed(self.diags):
            for st in msg.status:
                if st.name == "cf1/planner_node":
                    return st.message, {kv.key: kv.value for kv in st.values}
        return None, {}


@pytest.mark.timeout(60)
def test_a_new_mission_while_flying_and_a_bad_one_rejected(tmp_path):
    with Spinner() as ros:
        ros.add(PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(SHORT)), Parameter("replan_period_s", value=0.1)]))
        probe = ros.add(MissionProbe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0 and probe.mission.get_subscription_count() > 0
                 and probe.active, 20, "discovery")
        from nav_msgs.msg import Odometry

        def send_odom(xy):
            msg = Odometry()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.pose.pose.position.x, msg.pose.pose.position.y = xy
            msg.pose.pose.position.z = 0.5
            probe.odom.publish(msg)

        for _ in range(5):
            send_odom((-1.0, -1.0))
            time.sleep(0.05)
        wait_for(lambda: probe.refs, 10, "the first plan")
        assert probe.planner_status()[1]["mission"] == "short_mission"
        bad = SHORT.read_text().replace("F[0,10] A", "F[0,8] Q")
        probe.mission.publish(String(data=bad))
        wait_for(lambda: (probe.planner_status()[0] or "").startswith("mission rejected"), 10, "rejection")
        assert "unknown region 'Q'" in probe.planner_status()[0]
        n = len(probe.refs)
        send_odom((-1.0, -1.0))
        wait_for(lambda: len(probe.refs) > n, 10, "planning to go on")
        assert probe.planner_status()[1]["mission"] == "short_mission"
        good = SHORT.read_text().replace("name: short_mission", "name: second_mission").replace(
            "F[0,24] B", "F[0,16] (B | A)")
        probe.mission.publish(String(data=good))
        wait_for(lambda: len(probe.active) >= 2, 10, "the new mission to be latched")
        send_odom((-1.0, -1.0))
        wait_for(lambda: probe.planner_status()[1].get("mission") == "second_mission", 10, "the new mission")
        # and through a parameter update: a bad file is refused, a good one switches
        planner = next(n for n in ros.executor.get_nodes() if n.get_name() == "planner_node")
        bad_file = Path(tmp_path) / "bad.yaml"
        bad_file.write_text(bad)
        result = planner.set_parameters([Parameter("mission", value=str(bad_file))])[0]
        assert not result.successful and "unknown region 'Q'" in result.reason
        assert planner.mission.name == "second_mission"
        assert planner.set_parameters([Parameter("mission", value=str(SHORT))])[0].successful
        assert planner.mission.name == "short_mission"


@pytest.mark.timeout(150)
def test_three_separate_processes_fly_the_mission_over_dds(tmp_path):
    """The three `ros2 run` nodes as processes of their own, in real time. Not in lockstep: there
    the simulator and the MPC wait for each other but not for the planner, whose replans land
    later in simulated time the faster that pair runs and the less CPU it leaves the planner (a
    CI run flew -0.48 after the MPC's ticks got 7x cheaper; 5 runs by hand, 5 satisfied, settled
    at 13.8-19.7 s: a race, not a test). In real time a replan is late by its own wall time."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    domain = (domain_id() + 7) % 200 + 20
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cfg = ROOT / "config"
    common = ["-p", "use_sim_time:=true"]
    mpc = [sys.executable, "-m", "stl_planner.executables", "mpc_node", "--ros-args", "--params-file", str(cfg / "mpc.yaml"),
           *common, "-p", f"mission:={SHORT}"]
    planner = [sys.executable, "-m", "stl_planner.executables", "planner_node", "--ros-args", "--params-file",
               str(cfg / "planner.yaml"), *common, "-p", f"mission:={SHORT}"]
    sim = [sys.executable, "-m", "stl_planner.executables", "sim_node", "--ros-args", "--params-file", str(cfg / "sim.yaml"),
           "-p", "lockstep:=false", "-p", "initial_position:=[-1.0, -1.0, 0.5]"]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node("observer", context=ctx)
    poses, refs = [], []
    node.create_subscription(PoseStamped, "/cf1/pose", poses.append, 100)
    node.create_subscription(MultiDOFJointTrajectory, "/cf1/reference_trajectory", refs.append, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    running, logs = [], []

    def launch(cmd, name):
        logs.append(open(tmp_path / f"{name}.log", "w"))
        running.append(subprocess.Popen(cmd, env=env, stdout=logs[-1], stderr=subprocess.STDOUT, cwd=ROOT))

    def spin_until(predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if predicate():
                return
            assert all(p.poll() is None for p in running), f"a node died while waiting for {what}"
        raise AssertionError(f"timed out waiting for {what}")

    try:
        # the simulator holds its clock until the first setpoint, and only the MPC sends one:
        # so start it and the planner first, and the MPC once the observer hears them both
        launch(sim, "sim")
        spin_until(lambda: len(poses) > 0, 60, "the simulator")
        launch(planner, "planner")
        spin_until(lambda: matched(node, "/cf1/reference_trajectory")
                   and node.count_subscribers("/cf1/odom") >= 1, 60, "the planner")
        launch(mpc, "mpc")

        def done():
            if not (refs and poses):
                return False
            t0 = refs[0].header.stamp.sec + refs[0].header.stamp.nanosec * 1e-9
            return poses[-1].header.stamp.sec + poses[-1].header.stamp.nanosec * 1e-9 > t0 + 24.5

        spin_until(done, 90, "the end of the mission")
        m = load_mission(SHORT)
        t0 = refs[0].header.stamp.sec + refs[0].header.stamp.nanosec * 1e-9
        T = np.array([p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 - t0 for p in poses])
        P = np.array([[p.pose.position.x, p.pose.position.y] for p in poses])
        keep = T >= 0
        assert robustness(m.formula, SampledTrajectory(T[keep], P[keep]), m.regions) > 0
    finally:
        for p in running:
            p.terminate()
        for p in running:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        for log in logs:
            log.close()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def matched(node, topic) -> bool:
    return all(sub.get_publisher_count() >= 1 for sub in node.subscriptions if sub.topic_name == topic)


DRIVER = """
import atexit, sys
sys.path.insert(0, {testdir!r})
from test_faults_interrupt import inject_inside_mpc_solve
log = []
inject_inside_mpc_solve(150, log)              # Ctrl-C lands inside the 150th OSQP solve
atexit.register(lambda: print("INJECTED", log, flush=True))
from stl_planner.mission_runner import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.timeout(120)
def test_ctrl_c_leaves_a_complete_readable_bag(tmp_path):
    """The interrupt lands on purpose inside an MPC solve, where OSQP's own SIGINT handler takes
    it (this used to end in a CasADi error, the QP on the terminal and exit status 2)."""
    from stl_planner.mission_runner import EXIT_CODES

    bag, report = tmp_path / "bag", tmp_path / "report.json"
    env = dict(os.environ, ROS_DOMAIN_ID=str((domain_id() + 13) % 200 + 20),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.run([sys.executable, "-c", DRIVER.format(testdir=str(Path(__file__).parent)), str(SHORT),
                           "--bag", str(bag), "--report", str(report)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=100)
    out = proc.stdout + proc.stderr
    assert "INJECTED [(True, 'interrupted')]" in proc.stdout, out
    r = json.loads(report.read_text())
    assert r["interrupted"] and 0 < r["flight_time_s"] < 24 and r["verdict"] == "undecided"
    assert proc.returncode == EXIT_CODES["undecided"] == 3, out
    assert "Traceback" not in out and "Input 0" not in out and "UNDECIDED" in proc.stdout
    data = read_bag(bag)                                  # metadata.yaml and MCAP summary intact
    assert (bag / "metadata.yaml").is_file()
    assert len(data.get("/cf1/pose")) > 50 and data.get("/cf1/stl_plan/run_info")
