"""Fleets (issue 12): fleet files checked with reasons, peers' plans read at the planner's
boundary, and two vehicles in lockstep swapping places without coming closer than the
separation (judged on the bag's recorded poses, not on the plans)."""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from stl_planner.fleet import (FleetError, copies, fleet_argument, fleet_from_dict, load_fleet,
                               spread_starts)
from stl_planner.mission import load_mission, resolve_mission

CONFIG = Path(__file__).resolve().parent.parent / "config"

# two 2D missions in one world whose straight lines cross at the same moment: each vehicle flies
# to where the other one starts (planned alone, both pass the centre at the same time)
SWAP = """name: {name}
horizon: 12
start: {start}
workspace: {{min: [-1.5, -1.5], max: [1.5, 1.5]}}
limits: {{velocity: 0.5, acceleration: 0.25}}
regions:
  W: {{min: [-1.3, -0.3], max: [-0.7, 0.3]}}
  E: {{min: [0.7, -0.3], max: [1.3, 0.3]}}
spec: "F[0,10] {goal}"
"""


def write_swap(tmp_path: Path, separation=0.3) -> Path:
    (tmp_path / "east.yaml").write_text(SWAP.format(name="swap_east", start="[-1.0, 0.0]", goal="E"))
    (tmp_path / "west.yaml").write_text(SWAP.format(name="swap_west", start="[1.0, 0.0]", goal="W"))
    fleet = tmp_path / "swap.yaml"
    fleet.write_text(f"separation_m: {separation}\nvehicles:\n"
                     "  - {namespace: cf1, mission: east.yaml}\n"
                     "  - {namespace: cf2, mission: west.yaml}\n")
    return fleet


# ---------------------------------------------------------------------------- fleet files, no ROS
def two(**second):
    return {"vehicles": [{"namespace": "cf1", "mission": "many_target_2d", "start": [-1.5, -1.5]},
                         {"namespace": "cf2", "mission": "many_target_2d", "start": [1.5, 1.5], **second}]}


BAD = [
    ([1, 2], "(top level): expected a mapping"),
    ({"vehicles": [], "extra": 1}, "extra: unknown field"),
    ({"separation_m": 0.3}, "vehicles: expected a non-empty list"),
    ({"vehicles": []}, "vehicles: expected a non-empty list"),
    ({**two(), "separation_m": -0.1}, "separation_m: expected a positive number"),
    ({**two(), "separation_m": True}, "separation_m: expected a positive number"),
    (two(namespace="2cf"), "vehicles[1]: namespace: expected a name"),
    (two(namespace="cf/2"), "vehicles[1]: namespace: expected a name"),
    (two(namespace="cf1"), "vehicles[1]: namespace: cf1 is given twice"),
    ({"vehicles": [{"namespace": "cf1", "start": [0, 1]}]}, "vehicles[0]: mission: missing required field"),
    (two(mission="no_such_mission"), "vehicles[1]: mission:"),
    (two(mission=3), "vehicles[1]: mission: expected a mission file"),
    (two(start=[1.0, 1.0, 0.5]), "vehicles[1]: start: expected 2 numbers (the mission is 2D)"),
    (two(start=[1.0, "x"]), "vehicles[1]: start: expected a list of 2 numbers"),
    (two(start=[1.0, math.nan]), "vehicles[1]: start: numbers must be finite"),
    (two(start=[2.0, 0.0]), "vehicles[1]: start: [2.0, 0.0] is outside the workspace"),
    (two(start=[0.0, 0.0]), "vehicles[1]: start: [0.0, 0.0] is inside many_target_2d's obstacle O"),
    (two(start=[-1.4, -1.4]), "cf1 and cf2 start 0.141 m apart, closer than separation_m 0.3 m"),
    (two(color="red"), "vehicles[1]: color: unknown field"),
]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("data, reason", BAD, ids=[r for _, r in BAD])
def test_bad_fleets_are_rejected_with_the_reason(data, reason):
    with pytest.raises(FleetError) as err:
        fleet_from_dict(data, "bad.yaml")
    assert reason in str(err.value) and str(err.value).startswith("bad.yaml: ")


@pytest.mark.timeout(60)
def test_bad_fleet_files_are_rejected_with_the_reason(tmp_path):
    cases = {"dup.yaml": ("vehicles: []\nvehicles: []\n", "duplicate key 'vehicles' at line 2"),
             "notyaml.yaml": ("vehicles: [\n", "(yaml):"),
             "missing.yaml": (None, "(file): cannot read it")}
    for name, (text, reason) in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(FleetError, match=None) as err:
            load_fleet(tmp_path / name)
        assert reason in str(err.value), str(err.value)


@pytest.mark.timeout(60)
def test_stl_mission_exits_2_on_a_bad_fleet(tmp_path, capsys):
    from stl_planner.mission_runner import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicles:\n  - {namespace: cf1, mission: many_target_2d, start: [0.0, 0.0]}\n")
    assert main(["--fleet", str(bad)]) == 2
    assert "inside many_target_2d's obstacle O" in capsys.readouterr().err
    assert main(["--fleet", "3"]) == 2                       # N copies of which mission?
    assert "give the mission to copy" in capsys.readouterr().err
    assert main(["many_target_2d", "--fleet", str(bad)]) == 2
    assert "give no MISSION" in capsys.readouterr().err


@pytest.mark.timeout(60)
def test_vehicle_processes_are_for_lockstep_and_for_fleets(capsys):
    """--planner-executor vehicle: refused in real time (a vehicle's replans would hold up its
    own MPC) and for a single vehicle, with the reason and exit status 2 (argparse)."""
    from stl_planner.fleet import copies, run_fleet
    from stl_planner.mission_runner import main, run_mission

    for argv, why in ((["many_target_2d", "--fleet", "2", "--realtime", "1", "--planner-executor", "vehicle"],
                       "planner executor vehicle is for lockstep"),
                      (["many_target_2d", "--planner-executor", "vehicle"], "give --fleet")):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2 and why in capsys.readouterr().err
    with pytest.raises(ValueError, match="is for lockstep"):
        run_fleet(copies("many_target_2d", 2), lockstep=False, planner_executor="vehicle")
    with pytest.raises(ValueError, match="vehicle: for fleets"):
        run_mission("many_target_2d", planner_executor="vehicle")


@pytest.mark.timeout(60)
def test_shipped_fleet_and_spread_copies():
    fleet = load_fleet(CONFIG / "fleets" / "three_many_target.yaml")
    assert fleet.namespaces == ["cf1", "cf2", "cf3"] and fleet.separation_m == 0.3
    starts = [tuple(v.mission.start) for v in fleet.vehicles]
    assert len(set(starts)) == 3
    obstacles = {v.mission.regions["O"].lo.tobytes() for v in fleet.vehicles}
    assert len(obstacles) == 1                               # one world, one obstacle O

    mission = load_mission(resolve_mission("many_target_2d"))
    spread = spread_starts(mission, 3)
    np.testing.assert_allclose(spread[0], mission.start)      # the first keeps the mission's start
    ws = mission.workspace
    for s in spread:
        assert np.all(s >= ws.lo - 1e-12) and np.all(s <= ws.hi + 1e-12)
    assert min(np.linalg.norm(a - b) for i, a in enumerate(spread) for b in spread[i + 1:]) > 1.0
    three = copies("many_target_2d", 3)
    assert three.namespaces == ["cf1", "cf2", "cf3"] and fleet_argument("3", "many_target_2d").namespaces == three.namespaces


def test_the_hover_fleet_has_nothing_to_plan_once_it_is_in_the_air():
    """three_hover.yaml measures the loop's floor (README, "The fleet's floor"): every vehicle
    starts inside a region of its mission deeper than the replanner's settle depth, so the
    mission is settled at once, whatever the vehicle does next."""
    from stl_planner.robustness import robustness_bounds

    fleet = load_fleet(CONFIG / "fleets" / "three_hover.yaml")
    assert fleet.namespaces == ["cf1", "cf2", "cf3"]
    for v in fleet.vehicles:
        m = v.mission

        def hold(times, start=m.start):
            return np.tile(start, (len(times), 1))

        worst, _ = robustness_bounds(m.formula, hold, m.regions, t_now=0.0)
        assert worst >= 0.1, (v.namespace, worst)


def test_a_negative_vehicle_count_is_a_count_not_a_file_name():
    """`stl-mission many_target_2d --fleet -2` said "a fleet file names every vehicle's mission;
    give no MISSION": -2 was taken for a file name."""
    for value in ("-2", "+0", " 17 "):
        with pytest.raises(FleetError, match=f"--fleet {int(value)}: expected 1 to 16 vehicles"):
            fleet_argument(value, "many_target_2d")


# ---------------------------------------------------------------------------- peers at the boundary
@pytest.mark.timeout(60)
def test_peer_plans_are_read_checked_and_put_in_mission_time():
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosutil import straight_reference
    from stl_planner.boundary import Rejected
    from stl_planner.boundary import in_mission_time, parse_peers, peer_plan
    from stl_planner.ros_messages import read_trajectory

    msg = straight_reference(Time(sec=12, nanosec=500_000_000), [-1.0, 0.0, 0.5], [1.0, 0.0, 0.5], duration=4.0)
    for raw in (serialize_message(msg),):
        frame, stamp, offsets, positions = read_trajectory(raw)
        assert frame == "world" and stamp == pytest.approx(12.5)
        plan = peer_plan("cf2", frame, stamp, offsets, positions, "world", now=13.0)
        np.testing.assert_allclose(plan.times, 12.5 + offsets)           # on the shared clock
        mine = in_mission_time(plan, mission_start=10.0, dim=2)          # this planner's time 0: 10 s
        np.testing.assert_allclose(mine.times[[0, -1]], [2.5, 6.5])
        np.testing.assert_allclose(mine.position_at([4.5])[0], [0.0, 0.0], atol=1e-9)
        assert mine.positions.shape[1] == 2
    # the slow path (a layout the CDR reader does not take): the same answer
    no_acc = straight_reference(Time(sec=12, nanosec=500_000_000), [-1.0, 0.0, 0.5], [1.0, 0.0, 0.5])
    for pt in no_acc.points:
        pt.accelerations = []
    f2, s2, o2, p2 = read_trajectory(serialize_message(no_acc))
    assert f2 == "world" and s2 == pytest.approx(12.5)
    np.testing.assert_allclose(p2, positions)

    def rejected(why, *args, **kwargs):
        with pytest.raises(Rejected, match=why):
            peer_plan(*args, **kwargs)

    rejected("frame 'map', expected 'world'", "cf2", "map", 12.5, offsets, positions, "world")
    rejected("without points", "cf2", "world", 12.5, [], np.zeros((0, 3)), "world")
    rejected("in the future", "cf2", "world", 20.0, offsets, positions, "world", now=13.0)
    rejected("not finite", "cf2", "world", math.inf, offsets, positions, "world")
    bad = positions.copy()
    bad[3, 1] = math.nan
    rejected("non-finite", "cf2", "world", 12.5, offsets, bad, "world")
    rejected("must increase", "cf2", "world", 12.5, offsets[::-1], positions, "world")
    nan_msg = straight_reference(Time(sec=1), [0, 0, 0.5], [1, 0, 0.5])
    nan_msg.points[2].transforms[0].translation.x = math.nan
    with pytest.raises(Rejected, match="non-finite"):
        read_trajectory(serialize_message(nan_msg))
    with pytest.raises(Rejected, match="no transform"):
        read_trajectory(serialize_message(straight_reference(Time(sec=1), [0, 0, 0.5], [1, 0, 0.5], transforms=False)))

    assert parse_peers("") == () and parse_peers("cf2,cf3") == ("cf2", "cf3")
    assert parse_peers("[cf2, cf3]", own="cf1") == ("cf2", "cf3") and parse_peers("swarm/cf4") == ("swarm/cf4",)
    for text, why in (("cf2,cf2", "twice"), ("cf1", "itself"), ("2cf", "not a namespace")):
        with pytest.raises(ValueError, match=why):
            parse_peers(text, own="cf1")


# ---------------------------------------------------------------------------- two vehicles, ROS
@pytest.mark.timeout(240)
@pytest.mark.parametrize("planner_executor", ["shared", "vehicle"])
def test_two_vehicles_in_lockstep_swap_places_keeping_the_separation(tmp_path, capsys, monkeypatch,
                                                                      planner_executor):
    """Both ways of spinning a lockstep fleet: every node on one executor, and each vehicle's
    nodes in a process of their own (the recorder and the fleet's clock in this one)."""
    from rosutil import domain_id
    from stl_planner.analysis import read_bag
    from stl_planner.analyze import main as analyze_main
    from stl_planner.fleet import run_fleet
    from stl_planner.fleet_analysis import FLEET_INFO_TOPIC, fleet_topics, min_separation

    fleet = load_fleet(write_swap(tmp_path))
    bag = tmp_path / "bag"
    # in lockstep simulated time waits for every solve: a longer deadline than the default 0.1 s
    # (a peer's separation makes the first solves slower) costs wall time only, not the flight
    result = run_fleet(fleet, bag=bag, report=tmp_path / "report.json", domain_id=domain_id(),
                       wall_timeout=150, quiet=True, planner_params={"solve_deadline_s": 0.3},
                       planner_executor=planner_executor)
    assert [v["namespace"] for v in result["vehicles"]] == ["cf1", "cf2"]
    assert result["planner_executor"] == planner_executor
    # each vehicle's commands logged one control period apart, as they were sent (with the
    # vehicles in processes of their own: at the vehicle's time, not the fleet's earliest)
    assert all(v["mpc_tick_interval_max_s"] == pytest.approx(0.02) for v in result["vehicles"])
    assert [v["mission"] for v in result["vehicles"]] == ["swap_east", "swap_west"]
    assert all(v["satisfied"] for v in result["vehicles"]), [v["verdict"] for v in result["vehicles"]]
    assert result["satisfied"] and result["verdict"] == "satisfied" and result["separation_m"] == 0.3

    # judged on the bag: every pair of recorded poses at the same moments
    data = read_bag(bag, *fleet_topics(fleet.namespaces))
    d, pair, _ = min_separation(data, fleet.namespaces)
    assert pair == ("cf1", "cf2") and d >= fleet.separation_m
    assert result["min_separation_m"] == pytest.approx(d) and result["separation_ok"]
    # their paths did cross: cf1 starts west of cf2 and got east of it
    from stl_planner.fleet_analysis import vehicle_poses
    (t1, p1), (t2, p2) = vehicle_poses(data, "cf1"), vehicle_poses(data, "cf2")
    ahead = p1[:, 0] - np.stack([np.interp(t1, t2, p2[:, j]) for j in range(3)], axis=1)[:, 0]
    assert ahead[0] < -1.5 and ahead.max() > 1.0
    # one shared clock that never jumps back, and the fleet recorded in the bag
    clock = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in read_bag(bag, {"/clock"}).get("/clock")]
    assert len(clock) > 100 and all(b >= a for a, b in zip(clock, clock[1:]))
    assert data.get(FLEET_INFO_TOPIC)
    # the recorder, on the flight's executor, lost none of the vehicles' /diagnostics: every
    # MPC tick's status is in the bag, one per command
    from stl_planner.analysis import diagnostics
    for ns in fleet.namespaces:
        ticks = [int(d["ticks"]) for _, d in diagnostics(data, "mpc_node", ns) if "solve_time_ms" in d]
        assert ticks == list(range(1, len(ticks) + 1)) and len(ticks) == len(data.get(f"/{ns}/cmd_vel_legacy"))

    # stl-analyze of the fleet bag: per vehicle, plus the minimum distance; the messages read
    # once for both vehicles (besides the fleet's run_info, which says it is a fleet's bag)
    from stl_planner import analyze as analyze_module, fleet_analysis
    reads = []
    for module in (analyze_module, fleet_analysis):
        monkeypatch.setattr(module, "read_bag", lambda path, topics=None, *rest, real=module.read_bag:
                            reads.append(set(topics or ())) or real(path, topics, *rest))
    capsys.readouterr()
    assert analyze_main([str(bag), "--out", str(tmp_path / "analysis")]) == 0
    messages = [topics for topics in reads if topics != {FLEET_INFO_TOPIC}]
    assert len(messages) == 1 and {"/cf1/pose", "/cf2/pose"} <= messages[0], reads
    out = capsys.readouterr().out
    assert "cf1: swap_east: satisfied" in out and "cf2: swap_west: satisfied" in out
    assert f"separation: min {d:.3f} m between cf1 and cf2" in out
    assert (tmp_path / "analysis" / "cf2" / "path.png").exists()
    import json
    analysed = json.loads((tmp_path / "analysis" / "metrics.json").read_text())
    assert analysed == {k: v for k, v in result.items() if k not in ("bag", "interrupted")}
    assert analysed["separation_source"] == "run_info"
    # without the run_info (ros2 bag record of fleet.launch.py): the separation the planners flew with
    from stl_planner.fleet_analysis import analyze_fleet
    launched = analyze_fleet(bag, tmp_path / "launched", {"namespaces": fleet.namespaces, "separation_m": None})
    assert (launched["separation_m"], launched["separation_source"]) == (0.3, "planner diagnostics")


def _vehicle_processes(monkeypatch) -> list:
    """Every VehicleProcess a flight makes, as it makes them."""
    from stl_planner import fleet as fleet_module

    made, init = [], fleet_module.VehicleProcess.__init__

    def kept(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(fleet_module.VehicleProcess, "__init__", kept)
    return made


@pytest.mark.timeout(240)
def test_a_vehicle_process_that_dies_ends_the_flight_naming_it_with_the_bag_closed(tmp_path, monkeypatch):
    """A vehicle's process killed as its simulator starts: the flight ends at once with the
    vehicle's name and how its process ended, the other vehicle's process is stopped, and what
    was recorded is a bag that reads."""
    from rosutil import domain_id
    from stl_planner import fleet as fleet_module
    from stl_planner.analysis import read_bag
    from stl_planner.fleet import run_fleet

    made = _vehicle_processes(monkeypatch)
    start = fleet_module.VehicleProcess.start

    def start_then_die(self):
        start(self)
        if self.namespace == "cf2":
            self.proc.kill()

    monkeypatch.setattr(fleet_module.VehicleProcess, "start", start_then_die)
    bag = tmp_path / "bag"
    with pytest.raises(RuntimeError, match=r"vehicle cf2 \(process \d+\) exited with status -9"):
        run_fleet(load_fleet(write_swap(tmp_path)), bag=bag, domain_id=domain_id(), wall_timeout=150,
                  quiet=True, planner_executor="vehicle")
    assert [v.namespace for v in made] == ["cf1", "cf2"] and all(v.proc.poll() is not None for v in made)
    data = read_bag(bag, {"/cf1/stl_plan/mission_active", "/cf2/stl_plan/mission_active"})
    assert data.get("/cf1/stl_plan/mission_active") and data.get("/cf2/stl_plan/mission_active")


@pytest.mark.timeout(120)
def test_a_vehicle_process_refusing_its_parameters_ends_the_run_with_the_reason(tmp_path, capfd):
    """A parameter a vehicle's node refuses (here run_fleet's planner_params, which no command
    line checked): its process says why in one line and exits 2, and the run ends naming it."""
    from rosutil import domain_id
    from stl_planner.fleet import run_fleet

    with pytest.raises(RuntimeError, match=r"vehicle cf[12] \(process \d+\) exited with status 2"):
        run_fleet(load_fleet(write_swap(tmp_path)), domain_id=domain_id(), wall_timeout=60, quiet=True,
                  planner_executor="vehicle", planner_params={"N": -5})
    err = capfd.readouterr().err
    assert re.search(r"fleet_vehicle cf[12]: parameter N", err) and "Traceback" not in err, err


@pytest.mark.timeout(240)
def test_an_interrupt_ends_a_fleet_of_vehicle_processes_with_bag_report_and_no_process_left(tmp_path, monkeypatch):
    """SIGINT to stl-mission alone (kill -INT), once both vehicles fly: it stops its vehicles'
    processes, and the run ends as any interrupted one does: the report undecided and
    interrupted, the bag with both vehicles' flights."""
    import signal

    from rosutil import domain_id
    from stl_planner import mission_runner
    from stl_planner.analysis import read_bag
    from stl_planner.fleet import run_fleet

    made = _vehicle_processes(monkeypatch)
    fly, sent = mission_runner.fly_until_covered, []

    def fly_then_interrupt(executor, recorder, planners, stop, wall_timeout, keep_going=None):
        def keep() -> bool:
            if not sent and all(p.mission_start is not None for p in planners.values()):
                sent.append(True)
                signal.raise_signal(signal.SIGINT)
            return keep_going()
        return fly(executor, recorder, planners, stop, wall_timeout, keep)

    monkeypatch.setattr(mission_runner, "fly_until_covered", fly_then_interrupt)
    bag = tmp_path / "bag"
    result = run_fleet(load_fleet(write_swap(tmp_path)), bag=bag, domain_id=domain_id(), wall_timeout=150,
                       quiet=True, planner_executor="vehicle")
    assert sent and result["interrupted"] and result["verdict"] == "undecided" and not result["satisfied"]
    assert all(v.proc.poll() == 0 for v in made), [v.proc.returncode for v in made]
    data = read_bag(bag, {"/cf1/pose", "/cf2/pose"})
    assert data.get("/cf1/pose") and data.get("/cf2/pose")


@pytest.mark.timeout(60)
def test_a_planner_watch_takes_the_start_of_the_mission_announced_last():
    """PlannerWatch (a planner in another process) reads the latched mission_active and
    mission_start: a mission's time 0 is its own record's, never an earlier mission's, even of
    the same text sent again; a record written twice (mpc_node latches it too) counts once."""
    from std_msgs.msg import String

    from rosutil import ros_context
    from stl_planner.boundary import mission_digest, start_record
    from stl_planner.mission_runner import PlannerWatch

    first = Path(resolve_mission("many_target_2d")).read_text()
    second = (Path(__file__).parent / "data" / "short_mission.yaml").read_text()
    with ros_context() as ctx:
        watch = PlannerWatch(load_mission(resolve_mission("many_target_2d")), robot="cf2", context=ctx)
        try:
            def record(text, seq, start):
                watch._on_start(String(data=start_record("m", mission_digest(text), seq, start)))

            assert watch.mission_start is None
            watch._on_mission(String(data=first))
            assert watch.mission_start is None and watch.mission.name == "many_target_2d"
            record(first, 1, 1.5)
            record(first, 1, 1.5)
            assert watch.mission_start == 1.5
            watch._on_mission(String(data=second))       # a new mission: not started yet
            assert watch.mission_start is None and watch.mission.horizon != 50.0
            record(second, 2, 9.0)
            assert watch.mission_start == 9.0
            watch._on_mission(String(data=second))       # the same text again
            assert watch.mission_start is None
            record(second, 3, 20.0)
            assert watch.mission_start == 20.0
            watch._on_start(String(data="not json"))     # refused, logged; nothing changes
            assert watch.mission_start == 20.0
        finally:
            watch.destroy_node()


@pytest.mark.timeout(60)
def test_a_lockstep_fleet_simulator_hears_its_own_mpc_before_the_barrier(tmp_path):
    """sim_node's lockstep_barrier in a fleet (either executor): its commands from FleetClock, and
    its MPC's own, before the barrier, so that it does not run ahead on its timeout while another
    vehicle computes (test_sim_node's barrier test)."""
    from rosutil import ros_context
    from stl_planner.fleet import vehicle_nodes, vehicle_parameters

    fleet = load_fleet(write_swap(tmp_path))
    for lockstep in (True, False):
        values = vehicle_parameters(fleet, 0, lockstep, 1.0, "catmull_rom", 0, 0.5)
        with ros_context() as ctx:
            sim, mpc = vehicle_nodes(ctx, "cf1", values, with_planner=False)
            try:
                heard = {s.topic_name for s in sim.subscriptions}
                assert "/cf1/fleet/cmd_vel_legacy" in heard
                assert ("/cf1/cmd_vel_legacy" in heard) == lockstep
                assert mpc.cmd_pub.topic_name == "/cf1/cmd_vel_legacy"
            finally:
                sim.destroy_node()
                mpc.destroy_node()


@pytest.mark.timeout(60)
def test_fleet_vehicles_make_their_first_plans_in_turn_by_name():
    """A vehicle's first plan waits for a plan of every peer whose name sorts before its own
    (peer_wait_s), so that it knows theirs; the first in that order does not wait. Made at the
    same moment, none knowing another's, the shipped fleet's least robust vehicle flew 0.115 m
    instead of 0.209 m (lockstep)."""
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from rosutil import ros_context
    from stl_planner.planner_node import PlannerNode

    short = Path(__file__).parent / "data" / "short_mission.yaml"
    with ros_context() as ctx:
        def planner(ns, peers):
            node = PlannerNode(context=ctx, cli_args=["--ros-args", "-r", f"__ns:=/{ns}"], parameter_overrides=[
                Parameter("mission", value=str(short)), Parameter("resume_wait_s", value=0.0),
                Parameter("peers", value=peers), Parameter("peer_wait_s", value=1000.0)])
            node.position = np.array([-1.0, -1.0, 0.5])
            return node

        second, first = planner("cf2", "cf1"), planner("cf1", "cf2")
        try:
            published = []
            first.ref_pub.publish = published.append
            for _ in range(3):
                second.replan()
            assert second._active.first is None and second.mission_start is None    # not planned yet
            first.replan()                                  # its first plan, solved ...
            first.replan()                                  # ... and published
            assert first.replans == 1 and len(published) == 1
            second.on_peer_plan("cf1", serialize_message(published[0]))
            assert second.peer_rejections.count == 0
            second.replan()                                 # its first plan, knowing cf1's
            assert second._active.first is not None and len(second.online.peers) == 1
            second.replan()
            assert second.mission_start is not None
        finally:
            first.destroy_node()
            second.destroy_node()


# ---------------------------------------------------------------------------- the one clock
@pytest.mark.timeout(60)
@pytest.mark.parametrize("lockstep", [True, False])
def test_fleet_clock_publishes_the_earliest_time_and_holds_commands_for_the_round(lockstep):
    from geometry_msgs.msg import Twist
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from rosutil import ros_context
    from stl_planner.fleet import FleetClock

    class Sink:
        def __init__(self):
            self.sent = []

        def publish(self, msg):
            self.sent.append(msg)

    def clock(t):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(t), int(round((t - int(t)) * 1e9))
        return serialize_message(msg)

    def twist():
        return serialize_message(Twist())

    with ros_context() as ctx:
        node = FleetClock(context=ctx, parameter_overrides=[Parameter("namespaces", value="cf1,cf2,cf3"),
                                                            Parameter("lockstep", value=lockstep)])
        node.clock_pub = Sink()
        node.gated = {ns: Sink() for ns in node.gated}
        node.on_clock("cf1", clock(0.0))
        node.on_clock("cf2", clock(0.0))
        assert node.clock_pub.sent == []                     # cf3 not heard yet: no time at all
        node.on_clock("cf3", clock(0.0))
        node.on_clock("cf1", clock(0.02))
        node.on_clock("cf2", clock(0.02))
        node.on_clock("cf3", clock(0.02))
        node.on_clock("cf1", clock(0.04))                    # ahead of the others: not yet
        times = [m.clock.sec + m.clock.nanosec * 1e-9 for m in node.clock_pub.sent]
        assert times == pytest.approx([0.0, 0.02])

        node.on_command("cf1", twist())
        node.on_command("cf1", twist())                      # a second one: the newer counts
        node.on_command("cf2", twist())
        assert all(not s.sent for s in node.gated.values())  # held until cf3 has sent its own
        node.on_command("cf3", twist())
        assert [len(s.sent) for s in node.gated.values()] == [1, 1, 1] and node.steps == 1
        node.on_command("cf2", twist())
        # lockstep: every round is held; real time: only the first one
        assert [len(s.sent) for s in node.gated.values()] == ([1, 1, 1] if lockstep else [1, 2, 1])
        node.destroy_node()


@pytest.mark.timeout(60)
def test_fleet_clock_refuses_bad_namespaces():
    from rclpy.parameter import Parameter
    from ros_common.params import ParameterError
    from rosutil import ros_context
    from stl_planner.fleet import FleetClock

    with ros_context() as ctx:
        for bad in ("cf1,cf1", "", "cf1,2x"):
            with pytest.raises(ParameterError, match="parameter namespaces"):
                FleetClock(context=ctx, parameter_overrides=[Parameter("namespaces", value=bad)])


def test_a_fleet_bag_cut_short_before_its_run_info_is_still_a_fleet_s(tmp_path):
    """A fleet's bag whose end is lost (its run_info, written last, and the MCAP summary gone;
    with metadata.yaml naming the topics, and without it, as a killed recorder leaves it): the
    vehicles are the namespaces of the recorded missions, not "cannot read the bag" because the
    run_info is not there, nor one vehicle's bag because no file names the topics."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from stl_planner.analysis import jazzy_typestore
    from stl_planner.fleet_analysis import FLEET_INFO_TOPIC, recorded_fleet

    ts, bag = jazzy_typestore(), tmp_path / "fleet"

    def string(text: str) -> bytes:          # a serialised std_msgs/String
        return ts.serialize_cdr(ts.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")

    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        missions = [w.add_connection(f"/{ns}/stl_plan/mission_active", "std_msgs/msg/String", typestore=ts)
                    for ns in ("cf1", "cf2")]
        info = w.add_connection(FLEET_INFO_TOPIC, "std_msgs/msg/String", typestore=ts)
        for k in range(400):                 # ~4 MB: several chunks of rosbags' 1 MiB
            w.write(missions[k % 2], k, string("x" * 10_000))
        w.write(info, 400, string('{"name": "f", "namespaces": ["cf1", "cf2"], "separation_m": 0.5}'))
    assert recorded_fleet(bag)["separation_m"] == 0.5
    mcap = next(bag.glob("*.mcap"))
    with open(mcap, "r+b") as handle:
        handle.truncate(int(mcap.stat().st_size * 0.6))
    # (the separation then comes from the planners' diagnostics: recorded_separation)
    assert recorded_fleet(bag) == {"name": "fleet", "namespaces": ["cf1", "cf2"], "separation_m": None}
    (bag / "metadata.yaml").unlink()     # killed before its close wrote metadata.yaml: the readable messages' topics
    assert recorded_fleet(bag)["namespaces"] == ["cf1", "cf2"]
    assert recorded_fleet(mcap)["namespaces"] == ["cf1", "cf2"]


def test_a_fleet_bag_without_run_info_is_judged_against_the_separation_its_planners_flew_with(tmp_path):
    """ros2 bag record of fleet.launch.py with separation_m 0.5 (or a cut bag) has no fleet
    run_info: its required separation is the largest one the planners report, not planner_node's
    default 0.3 m, under which a 0.4 m pass would have been "ok"; a bag that records none says so."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from stl_planner.analysis import BagError, jazzy_typestore, read_bag
    from stl_planner.fleet_analysis import recorded_separation
    from stl_planner.separation import DEFAULT_SEPARATION_M

    ts = jazzy_typestore()
    Array, Status, KeyValue = (ts.types[f"diagnostic_msgs/msg/{n}"] for n in ("DiagnosticArray", "DiagnosticStatus",
                                                                             "KeyValue"))
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]

    def array(sec: int, ns: str, values: dict) -> bytes:
        status = Status(level=0, name=f"{ns}/planner_node", message="", hardware_id=ns,
                        values=[KeyValue(key=k, value=v) for k, v in values.items()])
        return ts.serialize_cdr(Array(header=Header(stamp=Time(sec=sec, nanosec=0), frame_id=""), status=[status]),
                                "diagnostic_msgs/msg/DiagnosticArray")

    def bag_of(statuses, name):
        bag = tmp_path / name
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            diag = w.add_connection("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", typestore=ts)
            for k, (ns, values) in enumerate(statuses):
                w.write(diag, k, array(k, ns, values))
        return read_bag(bag, {"/diagnostics"})

    flown = bag_of([("cf1", {"replans": "1", "separation_m": "0.5"}), ("cf2", {"separation_m": "0.4"}),
                    ("cf1", {"replans": "2", "separation_m": "0.5"})], "launched")
    assert recorded_separation(flown, ["cf1", "cf2"]) == (0.5, "planner diagnostics")
    older = bag_of([("cf1", {"replans": "1"}), ("cf2", {"replans": "1"})], "older")
    assert recorded_separation(older, ["cf1", "cf2"]) == (DEFAULT_SEPARATION_M, "planner_node default (not recorded)")
    # a value no planner_node flew with is a bad bag, named (not a ValueError, not a nan that
    # every distance fails, not a 0 m that every distance passes)
    for k, value in enumerate(("abc", "nan", "0", "-0.5")):
        damaged = bag_of([("cf1", {"separation_m": "0.5"}), ("cf2", {"separation_m": value})], f"damaged{k}")
        with pytest.raises(BagError, match=rf"damaged{k}: /diagnostics: cf2/planner_node at 1.000 s: "
                                           rf"separation_m = '{value}' is not a (number|distance > 0)$"):
            recorded_separation(damaged, ["cf1", "cf2"])


def test_a_summary_without_the_run_s_record_says_dash_not_none(capsys):
    """A report from a bag without its run_info (cut short): the summary's line of wall time,
    factor and time mode prints '-' for each, as for the factor, not 'None'."""
    from stl_planner.mission_runner import print_summary

    report = {"mission": "m", "verdict": "undecided", "satisfied": False, "robustness": None,
              "robustness_worst": None, "robustness_best": None, "time_bound_s": 32.0, "flight_time_s": 11.0,
              "min_obstacle_clearance": None, "planned": True, "replans": 3, "dropped_replans": 0,
              "planner_solve_time_median_s": None, "planner_solve_time_p95_s": None,
              "planner_solve_time_max_s": None, "mpc_solve_time_median_s": None, "mpc_solve_time_p95_s": None,
              "mpc_solve_time_max_s": None, "rms_tracking_error_m": None, "wall_time_s": None,
              "real_time_factor": None, "time_mode": None, "missions": []}
    print_summary(report)
    line = [x for x in capsys.readouterr().out.splitlines() if "flown in" in x]
    assert line == ["  11.0 s flown in - s wall (-x, -, planner executor -)"], line
