"""stl-mission's planner executors (issue 10, "deadlines that hold"): the planner in a thread of
its own or in a process of its own, so its solves never delay an MPC tick or a simulator step.
Real time at 2x (the point of these modes); the assertions are about behaviour (the run ends,
plans arrive, the thread or process is gone, the report says which mode ran), never timing."""
import json
import signal
import sys
import time
from pathlib import Path

import pytest

from rosutil import domain_id, interrupt_after_mpc_ticks

SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


def _fly(tmp_path, mode, **kwargs):
    from stl_planner.mission_runner import run_mission

    bag, report = tmp_path / "bag", tmp_path / "report.json"
    r = run_mission(SHORT, bag=bag, lockstep=False, realtime_factor=2.0, report=report, domain_id=domain_id(),
                    wall_timeout=90, quiet=True, planner_executor=mode, **kwargs)
    assert json.loads(report.read_text()) == r
    return r, bag


def _planner_processes(monkeypatch) -> list:
    """Every PlannerProcess the runner makes from here on, appended to the list returned."""
    from stl_planner import mission_runner

    made = []
    real = mission_runner.PlannerProcess.__init__

    def init(self, *args, **kwargs):
        real(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(mission_runner.PlannerProcess, "__init__", init)
    return made


def _recorded(bag):
    from stl_planner.analysis import read_bag

    data = read_bag(bag)
    return {topic: len(msgs) for topic, msgs in data.messages.items()}


@pytest.mark.timeout(120)
def test_the_planner_in_a_thread_of_its_own(tmp_path, monkeypatch):
    from stl_planner import mission_runner

    made = []
    real = mission_runner.PlannerThread.start

    def start(self):
        made.append(self)
        return real(self)

    monkeypatch.setattr(mission_runner.PlannerThread, "start", start)
    r, bag = _fly(tmp_path, "thread")
    (thread,) = made
    assert not thread.thread.is_alive() and thread.failure is None
    assert r["planner_executor"] == "thread" and r["planned"] and r["replans"] > 0
    assert r["flight_time_s"] >= 24.0 - 1e-6 and r["interrupted"] is False
    assert r["verdict"] in ("satisfied", "violated")      # flown to the time bound: settled
    assert r["mpc_tick_interval_p99_s"] > 0 and r["mpc_tick_interval_max_s"] >= r["mpc_tick_interval_p99_s"]
    n = _recorded(bag)
    assert n["/cf1/reference_trajectory"] == r["replans"] and n["/cf1/stl_plan/mission_active"] == 1


@pytest.mark.timeout(120)
def test_the_planner_in_a_process_of_its_own(tmp_path, monkeypatch):
    made = _planner_processes(monkeypatch)
    r, bag = _fly(tmp_path, "process", planner_params={"safety_margin": 0.05})
    (child,) = made
    assert child.proc.poll() == 0                       # ended by its SIGINT, cleanly
    assert not child.workdir.exists()
    assert r["planner_executor"] == "process" and r["planned"] and r["replans"] > 0
    assert r["flight_time_s"] >= 24.0 - 1e-6 and r["verdict"] in ("satisfied", "violated")
    n = _recorded(bag)
    assert n["/cf1/reference_trajectory"] == r["replans"] and n["/cf1/stl_plan/mission_active"] == 1
    assert n["/cf1/stl_plan/mission_start"] >= 1        # the planner's record (and the MPC's copy)


@pytest.mark.timeout(120)
def test_an_interrupt_stops_the_planner_process_too(tmp_path, monkeypatch):
    made, stray = _planner_processes(monkeypatch), []
    interrupt_after_mpc_ticks(monkeypatch, 150)
    previous = signal.signal(signal.SIGINT, lambda *_: stray.append(time.monotonic()))
    try:
        r, bag = _fly(tmp_path, "process")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not stray and r["interrupted"] and r["verdict"] == "undecided"
    (child,) = made
    assert child.proc.poll() is not None
    assert (bag / "metadata.yaml").is_file()


def test_unknown_planner_executors_are_refused(capsys):
    from stl_planner.mission_runner import main, run_mission

    with pytest.raises(ValueError, match="planner_executor must be one of"):
        run_mission(SHORT, planner_executor="fibre")
    with pytest.raises(SystemExit) as exit_:
        main([str(SHORT), "--planner-executor", "fibre"])
    assert exit_.value.code == 2 and "invalid choice" in capsys.readouterr().err


@pytest.mark.timeout(120)
def test_ctrl_c_from_a_terminal_ends_runner_and_planner_process(tmp_path):
    """A terminal's Ctrl-C goes to the whole process group: the runner and its planner process
    both get it. The run still ends by its verdict, with the report and the bag."""
    import os
    import subprocess
    import sys

    from stl_planner.mission_runner import EXIT_CODES

    bag, report = tmp_path / "bag", tmp_path / "report.json"
    env = dict(os.environ, ROS_DOMAIN_ID=str((domain_id() + 61) % 200 + 20), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-m", "stl_planner.mission_runner", str(SHORT), "--realtime", "2",
                             "--planner-executor", "process", "--bag", str(bag), "--report", str(report)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        for line in proc.stderr:                        # the planner process is up and planning
            if "[planner_node]: mission 'short_mission'" in line:
                break
        time.sleep(1.0)                                 # any moment will do; this one is mid-flight
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    r = json.loads(report.read_text())
    assert r["interrupted"] and r["planner_executor"] == "process"
    assert proc.returncode == EXIT_CODES[r["verdict"]], err
    assert "Traceback" not in err and "exited with status" not in err, err
    assert (bag / "metadata.yaml").is_file()


@pytest.mark.timeout(180)
def test_a_real_time_fleet_has_each_planner_in_a_process_of_its_own(tmp_path, monkeypatch, capsys):
    """On one executor a real-time fleet's replans held up every MPC (the shipped fleet's ticks
    came up to 1.08 s apart, 173 mm RMS tracking): in real time each planner_node is a process of
    its own in its vehicle's namespace. Behaviour only: both vehicles planned, both processes
    ended cleanly, the report says so. Threads are refused for fleets."""
    from stl_planner import mission_runner
    from stl_planner.fleet import load_fleet, run_fleet
    from test_fleet import write_swap

    made = _planner_processes(monkeypatch)
    fleet = load_fleet(write_swap(tmp_path))
    r = run_fleet(fleet, bag=tmp_path / "bag", lockstep=False, realtime_factor=1.0, domain_id=domain_id(),
                  wall_timeout=120, quiet=True)
    assert len(made) == 2 and all(child.proc.poll() == 0 for child in made)
    assert sorted(arg for child in made for arg in child.proc.args if arg.startswith("__ns:=")) == \
        ["__ns:=/cf1", "__ns:=/cf2"]
    for vehicle in r["vehicles"]:
        assert vehicle["planner_executor"] == "process" and vehicle["planned"] and vehicle["replans"] > 0
    with pytest.raises(SystemExit) as exit_:
        mission_runner.main(["--fleet", str(tmp_path / "swap.yaml"), "--planner-executor", "thread"])
    assert exit_.value.code == 2 and "not offered for fleets" in capsys.readouterr().err


def test_planner_processes_are_stopped_together(monkeypatch, tmp_path):
    """After a SIGINT sent to stl-mission alone, a fleet's three planner processes were stopped
    one after the other, each first given the whole 2 s grace to end by itself: 8 s to exit.
    One grace period is shared by all, then every one still running gets its SIGINT, then the
    waits."""
    import subprocess

    from stl_planner import mission_runner

    clock, events = [100.0], []

    class Proc:
        def __init__(self, name):
            self.name, self.running = name, True

        def wait(self, timeout=None):
            events.append(("wait", self.name, round(timeout, 6)))
            if self.running and timeout is not None and self.name != "ends":
                clock[0] += timeout          # waited it out
                raise subprocess.TimeoutExpired("planner_node", timeout)
            self.running = False
            return 0

        def poll(self):
            return None if self.running else 0

        def send_signal(self, sig):
            events.append(("signal", self.name))
            self.running = False

    class Child:
        def __init__(self, name):
            self.proc, self.workdir = Proc(name), tmp_path / name
            self.workdir.mkdir()

    monkeypatch.setattr(mission_runner.time, "monotonic", lambda: clock[0])
    children = [Child("a"), Child("ends"), Child("b")]
    mission_runner.stop_processes(children, timeout=5.0, grace=2.0)
    assert events[:3] == [("wait", "a", 2.0), ("wait", "ends", 0.0), ("wait", "b", 0.0)]   # one grace
    assert events[3:] == [("signal", "a"), ("signal", "b"), ("wait", "a", 5.0), ("wait", "b", 5.0)]
    assert not any(child.workdir.exists() for child in children)


@pytest.mark.timeout(240)
def test_the_events_executor_flies_the_same_lockstep_flight(tmp_path):
    """stl-mission --executor events (rclpy.experimental.EventsExecutor): in lockstep every
    callback still runs in the same order of simulated time, so the flight is the one the
    default executor flies: the same replans, robustness and recorded messages."""
    from stl_planner.mission_runner import run_mission

    reports, bags = {}, {}
    for kind in ("single", "events"):
        bags[kind] = tmp_path / kind
        reports[kind] = run_mission(SHORT, bag=bags[kind], lockstep=True, domain_id=domain_id(), wall_timeout=150,
                                    quiet=True, executor=kind)
    single, events = reports["single"], reports["events"]
    assert single["executor"] == "single" and events["executor"] == "events"
    assert events["satisfied"] and events["verdict"] == single["verdict"]
    for key in ("replans", "robustness", "min_obstacle_clearance", "rms_tracking_error_m"):
        assert events[key] == single[key], key
    # the same plans, byte for byte, and the same messages on every topic, but for the one that
    # may be on its way when the flight ends (recorded or not: 1220 and 1221 commands in one
    # run; the two executors order the callbacks of one instant differently) and /diagnostics
    # (sim_node's own statuses come on a wall-clock timer: the faster run makes fewer)
    from stl_planner.analysis import read_bag

    plans = {kind: read_bag(bag, {"/cf1/reference_trajectory"}).get("/cf1/reference_trajectory")
             for kind, bag in bags.items()}
    common = min(len(plans["events"]), len(plans["single"]))
    assert common > 10
    assert all(plans["events"].raw(k) == plans["single"].raw(k) for k in range(common))
    counts = {kind: _recorded(bag) for kind, bag in bags.items()}
    assert set(counts["events"]) == set(counts["single"])
    for topic, n in counts["single"].items():
        if topic != "/diagnostics":
            assert abs(counts["events"][topic] - n) <= 1, topic


def test_lockstep_flights_spin_the_events_executor_unless_told_otherwise():
    """--executor auto, the default: the events executor in lockstep (its flights are the single
    executor's, above, and faster), rclpy's SingleThreadedExecutor in real time."""
    from stl_planner.mission_runner import DEFAULT_EXECUTOR, checked_executor

    assert DEFAULT_EXECUTOR == "auto"
    assert checked_executor("auto", lockstep=True) == "events"
    assert checked_executor("auto", lockstep=False) == "single"
    for kind in ("single", "events"):
        assert checked_executor(kind, lockstep=True) == checked_executor(kind, lockstep=False) == kind


def test_unknown_flight_executors_are_refused(capsys):
    from stl_planner.fleet import run_fleet
    from stl_planner.mission_runner import main, run_mission

    with pytest.raises(ValueError, match="executor must be one of"):
        run_mission(SHORT, executor="fibre")
    with pytest.raises(ValueError, match="executor must be one of"):
        run_fleet(None, executor="fibre")
    with pytest.raises(SystemExit) as exit_:
        main([str(SHORT), "--executor", "fibre"])
    assert exit_.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_the_events_executor_is_made_where_stderr_is_no_file(monkeypatch):
    """rclpy's EventsExecutor enables faulthandler on sys.stderr, which raised
    io.UnsupportedOperation where that is no file (a notebook's stream, pytest's capsys): a
    lockstep flight, now on it by default, failed before its first step."""
    import io

    import rclpy

    from stl_planner.mission_runner import flight_executor

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id())
    try:
        executor = flight_executor("events", context)
        executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)
    assert sys.stderr.getvalue() == ""


class _Entity:
    def __init__(self, topic, matched):
        self.topic_name, self._matched = topic, matched

    def get_subscription_count(self):
        return self._matched

    get_publisher_count = get_subscription_count


class _Node:
    def __init__(self, publishers=(), subscriptions=()):
        self.publishers, self.subscriptions = list(publishers), list(subscriptions)


def test_a_topic_is_unmatched_until_every_local_and_remote_peer_is():
    """unmatched_topics, the one count of every wait for discovery: a publisher must see every
    subscription of ours on its topic plus the remote ones; a subscription on a topic with
    remote publishers must see those plus ours; a topic nobody else is on is never waited for."""
    from stl_planner.mission_runner import unmatched_topics

    sim = _Node(publishers=[_Entity("/cf1/odom", 1), _Entity("/clock", 2), _Entity("/cf1/diag", 0)])
    mpc = _Node(subscriptions=[_Entity("/cf1/odom", 1), _Entity("/clock", 1)])
    recorder = _Node(subscriptions=[_Entity("/clock", 1), _Entity("/cf2/pose", 0)])
    nodes = [sim, mpc, recorder]
    assert unmatched_topics(nodes) == []               # /cf1/diag: nobody of ours listens
    assert unmatched_topics(nodes, remote_subscriptions={"/cf1/odom": 1, "/cf1/diag": 1}) == ["/cf1/diag",
                                                                                                "/cf1/odom"]
    assert unmatched_topics(nodes, remote_publishers={"/cf2/pose": 1}) == ["/cf2/pose"]
    assert unmatched_topics(nodes, remote_publishers={"/clock": 0}) == []     # each sees our one publisher
    assert unmatched_topics(nodes, remote_publishers={"/clock": 1}) == ["/clock"]
    sim.publishers[1] = _Entity("/clock", 1)                                  # one of our two listeners missing
    assert unmatched_topics(nodes) == ["/clock"]
