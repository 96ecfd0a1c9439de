"""python -m stl_planner.bench_loop --fleet FILE: the fleet is flown as stl-mission --fleet FILE
(its real-time factor and separation printed); without it, one mission as before. The flights
are faked here (a report and a bag directory): the wiring is what is tested, not a speed."""
import json
import subprocess

from stl_planner import bench_loop


def fake_runs(monkeypatch, commands: list):
    def run(cmd, **kwargs):
        commands.append(cmd)
        if "--report" in cmd:
            report = cmd[cmd.index("--report") + 1]
            bag = cmd[cmd.index("--bag") + 1]
            import pathlib
            pathlib.Path(bag).mkdir(parents=True)
            fleet = "--fleet" in cmd
            vehicles = [{"robustness": 0.2}, {"robustness": 0.1}] if fleet else []
            pathlib.Path(report).write_text(json.dumps({
                "verdict": "satisfied", "flight_time_s": 50.0, "wall_time_s": 10.0, "real_time_factor": 5.0,
                "replans": 3, "mpc_solve_time_median_s": 0.001, "robustness": 0.1,
                **({"min_separation_m": 0.45, "vehicles": vehicles} if fleet else {})}))
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setattr(bench_loop.subprocess, "run", run)
    monkeypatch.setattr(bench_loop, "core_rtf", lambda seconds, rate: 100.0)


def test_a_fleet_is_flown_with_stl_mission_fleet(monkeypatch, capsys):
    commands = []
    fake_runs(monkeypatch, commands)
    assert bench_loop.main(["--fleet", "config/fleets/three_many_target.yaml", "--repeat", "2"]) == 0
    flights = [c for c in commands if "stl-mission" in c]
    assert len(flights) == 2 and all(c[c.index("--fleet") + 1] == "config/fleets/three_many_target.yaml"
                                     and "--lockstep" in c for c in flights)
    assert not any("many_target_2d" in c for c in flights)           # no mission unless given
    out = capsys.readouterr().out
    assert ("fleet config/fleets/three_many_target.yaml: 50.0 s flown (satisfied), min separation 0.450 m, "
            "least robust vehicle 0.100 0.100 m") in out
    assert "real-time factor median 5.0x" in out


def test_without_arguments_the_one_mission_as_before(monkeypatch, capsys):
    commands = []
    fake_runs(monkeypatch, commands)
    assert bench_loop.main(["--repeat", "1"]) == 0
    flights = [c for c in commands if "stl-mission" in c]
    assert len(flights) == 1 and "many_target_2d" in flights[0] and "--fleet" not in flights[0]
    out = capsys.readouterr().out
    assert "many_target_2d: 50.0 s flown (satisfied), robustness 0.100 m, replans 3\n  whole loop (simulator + MPC + planner + recorder)" in out


def test_copies_against_a_tree_alternate_the_two_trees_run_for_run(monkeypatch, tmp_path, capsys):
    """--copies N --against TREE: each mission flown as stl-mission MISSION --fleet N, by this
    tree and by the other (its stl_planner first on the path, started in it) in turn, each
    tree's runs summed up apart."""
    commands = []
    fake_runs(monkeypatch, commands)
    other = tmp_path / "old"
    (other / "stl_planner").mkdir(parents=True)
    (other / "stl_planner" / "analyze.py").write_text("")
    seen = []
    fake = bench_loop.subprocess.run

    def run(cmd, **kwargs):
        if "stl-mission" in cmd:
            seen.append((kwargs.get("cwd"), kwargs["env"].get("PYTHONPATH", "").split(":")[0]))
        return fake(cmd, **kwargs)

    monkeypatch.setattr(bench_loop.subprocess, "run", run)
    assert bench_loop.main(["timed_delivery", "--copies", "3", "--against", str(other), "--repeat", "2"]) == 0
    flights = [c for c in commands if "stl-mission" in c]
    assert len(flights) == 4 and all(c[c.index("timed_delivery") + 1:c.index("timed_delivery") + 3]
                                     == ["--fleet", "3"] for c in flights)
    assert [cwd for cwd, _ in seen] == [None, other, None, other]
    assert [path == str(other) for _, path in seen] == [False, True, False, True]
    out = capsys.readouterr().out
    assert "timed_delivery x3, this tree: 50.0 s flown (satisfied), min separation 0.450 m, least robust vehicle" in out
    assert f"timed_delivery x3, {other}: 50.0 s flown" in out


def test_a_repeated_list_option_adds_to_the_list(monkeypatch):
    """`--spacing 0.1 --spacing 0.2` (bench_loop) and `--topics A --topics B` (stl-replay) kept
    the last list only."""
    from stl_planner import bench_loop, replay

    asked = {}

    def reference_errors(mission, spacing, spline):
        asked["spacing"] = spacing
        return []

    def replayed(bag, rate, topics, **kwargs):
        asked["topics"] = topics
        return {}

    monkeypatch.setattr(bench_loop, "reference_errors", reference_errors)
    assert bench_loop.main(["--spacing", "0.1", "--spacing", "0.2", "0.3"]) == 0
    assert asked["spacing"] == [0.1, 0.2, 0.3]
    monkeypatch.setattr(replay.rclpy, "init", lambda *a, **k: None)
    monkeypatch.setattr(replay, "shutdown", lambda *a, **k: None)
    monkeypatch.setattr(replay, "replay", replayed)
    assert replay.main(["bag", "--topics", "/a", "--topics", "/b", "/c"]) == 0
    assert asked["topics"] == ["/a", "/b", "/c"]


def test_analyze_alternates_this_tree_and_the_other_run_for_run(monkeypatch, tmp_path, capsys):
    """--analyze BAG --against TREE: stl-analyze of the bag from each tree in turn (the other's
    with its stl_planner first on the path, started in it, the bag's path absolute)."""
    commands = []
    fake_runs(monkeypatch, commands)
    other = tmp_path / "old"
    (other / "stl_planner").mkdir(parents=True)
    (other / "stl_planner" / "analyze.py").write_text("")
    bag = tmp_path / "bag"
    bag.mkdir()
    monkeypatch.chdir(tmp_path)
    seen = []
    real = bench_loop.subprocess.run

    def run(cmd, **kwargs):
        seen.append((cmd, kwargs.get("cwd"), kwargs["env"].get("PYTHONPATH", "")))
        return real(cmd, **kwargs)

    monkeypatch.setattr(bench_loop.subprocess, "run", run)
    assert bench_loop.main(["--analyze", "bag", "--against", str(other), "--repeat", "2"]) == 0
    assert [cwd for _, cwd, _ in seen] == [None, other, None, other]
    assert all(cmd[cmd.index("stl_planner.analyze") + 1] == str(bag.resolve()) for cmd, _, _ in seen)
    assert [path.split(":")[0] == str(other) for _, _, path in seen] == [False, True, False, True]
    out = capsys.readouterr().out
    assert f"{bag.resolve()} (0.0 MB), this tree: stl-analyze median" in out and f"{other}: stl-analyze" in out


def test_against_needs_a_checkout_and_copies_a_fleet_of_flights(tmp_path, capsys):
    import pytest

    for argv in (["--spacing", "0.1", "--against", str(tmp_path)],
                 ["--analyze", str(tmp_path), "--against", str(tmp_path)],
                 ["--analyze", str(tmp_path / "missing")], ["--copies", "0"],
                 ["--analyze", str(tmp_path), "--copies", "2"]):
        with pytest.raises(SystemExit) as stop:
            bench_loop.main(argv)
        assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--against goes with flights or --analyze" in err and "no stl_planner/analyze.py" in err
    assert "no such bag" in err and err.count("--copies: at least 1, and only for flights") == 2


def test_several_planner_executors_alternate_run_for_run(monkeypatch, capsys):
    """--planner-executor shared vehicle: the fleet flown each way in turn, in the same run,
    each way's runs summed up apart; one mode is passed to every flight."""
    commands = []
    fake_runs(monkeypatch, commands)
    fleet = "config/fleets/three_many_target.yaml"
    assert bench_loop.main(["--fleet", fleet, "--planner-executor", "shared", "vehicle", "--repeat", "2"]) == 0
    modes = [c[c.index("--planner-executor") + 1] for c in commands if "stl-mission" in c]
    assert modes == ["shared", "vehicle", "shared", "vehicle"]
    out = capsys.readouterr().out
    assert f"fleet {fleet}, planner executor shared: 50.0 s flown" in out
    assert f"fleet {fleet}, planner executor vehicle: 50.0 s flown" in out
    commands.clear()
    assert bench_loop.main(["--fleet", fleet, "--planner-executor", "vehicle", "--repeat", "1"]) == 0
    flights = [c for c in commands if "stl-mission" in c]
    assert len(flights) == 1 and flights[0][flights[0].index("--planner-executor") + 1] == "vehicle"
    assert f"fleet {fleet}: 50.0 s flown" in capsys.readouterr().out


def test_a_flight_s_cpu_time_is_its_process_tree_s(monkeypatch, capsys):
    """The CPU time printed is what the flight's process (and the processes it waited for)
    spent, from getrusage(RUSAGE_CHILDREN) before and after it, and the cores it kept busy."""
    commands = []
    fake_runs(monkeypatch, commands)
    spent = iter([(1.0, 0.5), (12.0, 1.5)])          # before and after the flight

    class Usage:
        def __init__(self, user, system):
            self.ru_utime, self.ru_stime = user, system

    monkeypatch.setattr(bench_loop.resource, "getrusage", lambda who: Usage(*next(spent, (12.0, 1.5))))
    clock = iter([100.0, 106.0])                     # the flight's process 6 s
    monkeypatch.setattr(bench_loop.time, "perf_counter", lambda: next(clock, 300.0))
    assert bench_loop.main(["--repeat", "1", "--core-seconds", "1"]) == 0
    assert "whole process median 6.0 s, its CPU 12.0 s: 2.0 cores busy" in capsys.readouterr().out
