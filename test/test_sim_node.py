"""sim_node with real rclpy and Fast DDS: topics, units, lockstep and real-time clocks."""
import threading

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from crazyflie_sim.params import hover_pwm
from crazyflie_sim.sim_node import SimNode
from rosutil import Spinner, wait_for


class Probe(Node):
    def __init__(self, context):
        super().__init__("probe", context=context)
        self.poses, self.odoms, self.clocks, self.diags = [], [], [], []
        self.lock = threading.Lock()
        self.create_subscription(PoseStamped, "/cf1/pose", lambda m: self._add(self.poses, m), 50)
        self.create_subscription(Odometry, "/cf1/odom", lambda m: self._add(self.odoms, m), 50)
        self.create_subscription(Clock, "/clock", lambda m: self._add(self.clocks, m), 50)
        self.create_subscription(DiagnosticArray, "/diagnostics", lambda m: self._add(self.diags, m), 10)
        self.cmd = self.create_publisher(Twist, "/cf1/cmd_vel_legacy", 10)

    def _add(self, store, msg):
        with self.lock:
            store.append(msg)

    def send(self, roll=0.0, pitch=0.0, yaw_rate=0.0, thrust=0.0):
        msg = Twist()
        msg.linear.y, msg.linear.x, msg.angular.z, msg.linear.z = roll, pitch, yaw_rate, thrust
        self.cmd.publish(msg)


def t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def clock_s(msg: Clock) -> float:
    return msg.clock.sec + msg.clock.nanosec * 1e-9


@pytest.mark.timeout(60)
def test_lockstep_advances_one_period_per_command():
    with Spinner() as ros:
        ros.add(SimNode(context=ros.context, parameter_overrides=[
            Parameter("lockstep", value=True), Parameter("start_hovering", value=True),
            Parameter("initial_position", value=[0.5, -0.5, 1.0]),
            Parameter("lockstep_timeout_s", value=5.0)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.poses and probe.odoms and probe.clocks, 20, "the simulator's first state")
        wait_for(lambda: probe.cmd.get_subscription_count() > 0, 20, "the simulator's subscription")
        assert t(probe.odoms[-1]) == 0.0 and probe.poses[-1].header.frame_id == "world"
        assert probe.odoms[-1].child_frame_id == "cf1"
        probe.send(thrust=0.0)                     # release the thrust lock
        for k in range(1, 51):
            wait_for(lambda: t(probe.odoms[-1]) >= 0.02 * k - 1e-9, 10, f"odometry of period {k}")
            probe.send(pitch=2.0, thrust=hover_pwm())
        # each topic's last message of the last period: DDS orders one topic's messages, not
        # the three topics' among them (the clock's 1.02 came after the odometry's, under load)
        wait_for(lambda: min(t(probe.odoms[-1]), t(probe.poses[-1]), clock_s(probe.clocks[-1])) >= 1.02 - 1e-9,
                 10, "the last period on /cf1/odom, /cf1/pose and /clock")
        stamps = [t(m) for m in probe.odoms]
        steps = [round(b - a, 6) for a, b in zip(stamps, stamps[1:]) if b > a]
        assert set(steps) == {0.02} and len(steps) == 51
        pose = probe.poses[-1].pose.position
        assert pose.x > 0.5 + 0.05                 # +pitch flies toward +x
        # the unlock period (motors off for 20 ms) starts a slow sink that open-loop hover PWM keeps
        assert pose.y == pytest.approx(-0.5, abs=0.02) and 0.6 < pose.z < 1.0
        assert round(clock_s(probe.clocks[-1]), 6) == pytest.approx(1.02)     # and not past it
        # twist is in the body frame: nearly all of it forward
        assert probe.odoms[-1].twist.twist.linear.x > 0.05


@pytest.mark.timeout(60)
def test_realtime_clock_follows_the_wall_and_rejects_bad_input():
    with Spinner() as ros:
        ros.add(SimNode(context=ros.context, parameter_overrides=[
            Parameter("real_time_factor", value=2.0), Parameter("start_hovering", value=True),
            Parameter("initial_position", value=[0.0, 0.0, 1.0])]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.cmd.get_subscription_count() > 0 and probe.clocks, 20, "discovery")
        assert all(c.clock.sec == 0 and c.clock.nanosec == 0 for c in probe.clocks)  # waits for a setpoint
        probe.send(thrust=0.0)
        import time
        start = time.monotonic()
        while time.monotonic() - start < 1.0:
            probe.send(thrust=hover_pwm())
            probe.send(roll=float("nan"), thrust=hover_pwm())
            time.sleep(0.02)
        sim_t = t(probe.poses[-1])
        assert 1.4 < sim_t < 2.3                   # factor 2 over ~1 s of wall time
        assert probe.poses[-1].pose.position.z == pytest.approx(1.0, abs=0.05)
        wait_for(lambda: probe.diags, 5, "diagnostics")
        values = {kv.key: kv.value for kv in probe.diags[-1].status[0].values}
        assert int(values["rejected_commands"]) > 10 and values["thrust_locked"] == "False"


@pytest.mark.timeout(60)
def test_a_lockstep_timeout_after_a_busy_executor_waits_for_the_held_up_command():
    """stl-mission spins every node on one executor: a replan longer than lockstep_timeout_s
    held up the simulator's timeout timer and the MPC's command alike, and the timer, first in
    line, advanced without the command (a 40 ms tick interval in the report; the flight then
    depended on how long the replan took). A timer that itself ran that late now restarts the
    timeout; run on time without a command, it still advances (a dead MPC)."""
    with Spinner() as ros:
        sim = SimNode(context=ros.context, parameter_overrides=[
            Parameter("lockstep", value=True), Parameter("lockstep_timeout_s", value=0.5),
            Parameter("wait_for_first_command", value=False)])
        wall = [100.0]
        sim.wall_clock = lambda: wall[0]
        sim.last_step_wall = sim.last_timeout_check = wall[0]
        t0 = sim.sim.time
        wall[0] += 0.9                     # the executor was busy for 0.9 s
        sim.on_lockstep_timeout()
        assert sim.sim.time == t0
        restarted = wall[0]
        while sim.sim.time == t0 and wall[0] < restarted + 2.0:    # then on time, no command
            wall[0] += 0.05
            sim.on_lockstep_timeout()
        assert sim.sim.time == pytest.approx(t0 + sim.period)
        assert 0.5 - 1e-6 <= wall[0] - restarted <= 0.55 + 1e-6
        sim.destroy_node()


@pytest.mark.timeout(60)
def test_behind_a_fleet_barrier_a_commanded_step_waits_for_the_barrier_not_the_timeout():
    """A fleet's vehicles in processes of their own: while one vehicle's planner replanned for
    longer than lockstep_timeout_s, the others' simulators, their own commands held at
    fleet_clock's barrier, advanced on their timeouts without them (40-100 such steps per
    vehicle in one run of a random sequenced mission flown x3; their clocks 1.1 s apart, peer
    plans refused as "in the future", the separation broken). With lockstep_barrier a step
    whose command the controller has sent waits for the barrier; a silent controller still
    times out, and so does one whose command was refused, or held by no barrier at all (its
    fleet_clock gone: nothing would ever let the command through)."""
    with Spinner() as ros:
        sim = SimNode(context=ros.context, cli_args=["--ros-args", "-r", "__ns:=/cf1"], parameter_overrides=[
            Parameter("lockstep", value=True), Parameter("lockstep_timeout_s", value=0.5),
            Parameter("lockstep_barrier", value=True), Parameter("wait_for_first_command", value=False)])
        assert "/cf1/controller/cmd_vel_legacy" in {s.topic_name for s in sim.subscriptions}
        barrier = Node("fleet_clock", context=ros.context)
        gate = barrier.create_publisher(Twist, "/cf1/cmd_vel_legacy", 10)       # (fleet_clock's, here)
        wait_for(lambda: sim.count_publishers("/cf1/cmd_vel_legacy") == 1, 10, "the barrier's publisher")
        sim.start()
        wall = [100.0]
        sim.wall_clock = lambda: wall[0]
        sim.last_step_wall = sim.last_timeout_check = wall[0]

        def idle(seconds):             # the timer on time, every 50 ms
            for _ in range(round(seconds / 0.05)):
                wall[0] += 0.05
                sim.on_lockstep_timeout()

        t0 = sim.sim.time
        sim.on_controller_command(b"")        # the MPC answered; the barrier waits for a peer
        idle(2.0)
        assert sim.sim.time == t0
        hover = Twist()
        hover.linear.z = float(hover_pwm())
        sim.on_command(hover)                  # the barrier lets the round through
        assert sim.sim.time == pytest.approx(t0 + sim.period)
        idle(0.6)                              # and now the controller is silent: a dead MPC
        assert sim.sim.time == pytest.approx(t0 + 2 * sim.period)
        sim.on_controller_command(b"")
        bad = Twist()
        bad.linear.z = -1.0                    # refused by the firmware: as if none came
        sim.on_command(bad)
        idle(0.6)
        assert sim.sim.time == pytest.approx(t0 + 3 * sim.period)
        barrier.destroy_publisher(gate)        # fleet_clock gone: a held answer cannot come through
        wait_for(lambda: sim.count_publishers("/cf1/cmd_vel_legacy") == 0, 10, "the barrier gone")
        sim.on_controller_command(b"")
        idle(0.6)
        assert sim.sim.time == pytest.approx(t0 + 4 * sim.period)
        barrier.destroy_node()
        sim.destroy_node()


@pytest.mark.timeout(60)
def test_behind_a_barrier_the_state_is_said_again_until_the_first_command_comes_through():
    """Before the first round, a command may go out before fleet_clock hears the controller (a
    launch file brings the nodes up in any order) and never come through: the simulator keeps
    saying where it is on its timeout, time still, so that the controller answers again
    (fleet.launch.py in lockstep stalled with no odometry for minutes without this)."""
    with Spinner() as ros:
        sim = SimNode(context=ros.context, parameter_overrides=[
            Parameter("lockstep", value=True), Parameter("lockstep_timeout_s", value=0.5),
            Parameter("lockstep_barrier", value=True)])
        sim.start()
        said = []
        sim.publish_state = lambda: said.append(sim.sim.time)
        wall = [100.0]
        sim.wall_clock = lambda: wall[0]
        sim.last_step_wall = sim.last_timeout_check = wall[0]
        sim.on_controller_command(b"")        # an answer fleet_clock may never have heard
        for _ in range(round(1.2 / 0.05)):
            wall[0] += 0.05
            sim.on_lockstep_timeout()
        assert len(said) == 2 and said == [0.0, 0.0]
        sim.destroy_node()
