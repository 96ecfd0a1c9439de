import json

import pytest

from stl_planner import bench

FIELDS = {"scenario", "T", "N", "spline", "mode", "status", "iterations", "smooth_robustness",
          "robustness", "relaxed_robustness", "solve_time_median_s", "solve_time_p95_s",
          "build_time_s", "control_points", "times", "gamma", "k", "timing", "refined", "solver_status"}


def test_bench_rows_have_exactly_the_contract_fields(tmp_path, capsys):
    out = tmp_path / "rows.json"
    code = bench.main(["--scenario", "many_target_50", "--spline", "catmull_rom", "rest_to_rest",
                       "--mode", "robust", "--repeats", "1", "--json", str(out), "--no-studies"])
    assert code == 0
    rows = json.loads(out.read_text())
    assert len(rows) == 2
    for row in rows:
        assert set(row) == FIELDS
        assert row["status"] == "ok" and row["robustness"] > 0
        assert len(row["control_points"]) == row["N"] == len(row["times"])
    # free timing (the default) has no single gamma; rest-to-rest neither
    assert rows[0]["timing"] == "free" and rows[1]["timing"] == "rest_to_rest"
    assert rows[0]["gamma"] is None and rows[1]["gamma"] is None
    assert all(row["solver_status"] for row in rows)
    text = capsys.readouterr().out
    assert "thesis" in text and "many_target_50" in text


def test_bench_any_mission_file(tmp_path, missions_path):
    out = tmp_path / "rows.json"
    code = bench.main(["--mission", str(missions_path / "timed_delivery.yaml"), "--N", "8",
                       "--spline", "catmull_rom", "--mode", "boolean", "--repeats", "1",
                       "--json", str(out)])
    assert code == 0
    (row,) = json.loads(out.read_text())
    assert row["scenario"] == "timed_delivery" and row["N"] == 8 and row["mode"] == "boolean"


def test_bench_bad_mission_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    assert bench.main(["--mission", str(bad), "--repeats", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml" in err


def test_bench_centripetal_timing_reports_its_gamma(tmp_path):
    out = tmp_path / "rows.json"
    assert bench.main(["--scenario", "many_target_50", "--spline", "catmull_rom", "--mode", "robust",
                       "--timing", "centripetal", "--repeats", "1", "--json", str(out), "--no-studies"]) == 0
    (row,) = json.loads(out.read_text())
    assert row["timing"] == "centripetal" and row["gamma"] > 0 and row["robustness"] > 0


def test_bench_random_batch_is_deterministic_and_judged_by_the_monitor(tmp_path, capsys):
    rows = []
    for k in range(2):
        out = tmp_path / f"random{k}.json"
        assert bench.main(["--random", "3", "--seed", "5", "--spline", "catmull_rom", "--mode", "robust",
                           "--json", str(out)]) == 0
        rows.append(json.loads(out.read_text()))
    assert len(rows[0]) == 3 and {r["family"] for r in rows[0]} == {"multitarget", "sequenced", "obstacle_field"}
    for a, b in zip(*rows):
        assert (a["seed"], a["family"], a["status"]) == (b["seed"], b["family"], b["status"])
        assert a["robustness"] == b["robustness"] and a["control_points"] == b["control_points"]
        assert (a["status"] == "ok") == (a["robustness"] > 0)
    assert "satisfied" in capsys.readouterr().out


def test_bench_N_auto_lets_the_planner_choose(tmp_path, missions_path):
    from stl_planner.mission import load_mission
    from stl_planner.planner import PlannerOptions, SplinePlanner

    out = tmp_path / "rows.json"
    assert bench.main(["--scenario", "timed_delivery", "--spline", "catmull_rom", "--mode", "robust",
                       "--N", "auto", "--repeats", "1", "--json", str(out), "--no-studies"]) == 0
    (row,) = json.loads(out.read_text())
    automatic = SplinePlanner(load_mission(missions_path / "timed_delivery.yaml"), PlannerOptions()).N
    assert row["N"] == automatic


def test_bench_no_refine_returns_the_free_timing_plan(tmp_path, missions_path):
    """stlpy reach-avoid's free-timing plan is below its ceiling: refined by default (then a
    hermite plan), returned as it is with --no-refine."""
    rows = {}
    for flag in ([], ["--no-refine"]):
        out = tmp_path / f"rows{len(flag)}.json"
        assert bench.main(["--mission", str(missions_path / "stlpy_reach_avoid.yaml"), "--spline", "catmull_rom",
                           "--mode", "robust", "--repeats", "1", "--json", str(out), *flag]) == 0
        (rows[bool(flag)],) = json.loads(out.read_text())
    assert rows[False]["refined"] and rows[False]["timing"] == "hermite"
    assert not rows[True]["refined"] and rows[True]["timing"] == "free"
    assert rows[False]["robustness"] > rows[True]["robustness"] > 0


def test_a_rows_N_is_its_plans_when_a_fallback_with_more_points_gave_it(monkeypatch, missions_path):
    """A plan from the more-points fallback (here: every polish of the planner's own NLP is made
    to miss the formula; sequenced:3082055100 was such a mission until 23 December): the row's N
    was the first planner's, not the returned plan's."""
    from stl_planner.mission import load_mission

    m = load_mission(missions_path / "many_target_25.yaml")
    real = bench.SplinePlanner._polish

    def polish(self, *args, **kwargs):
        best, spent = real(self, *args, **kwargs)
        if self.fall_back:            # the planner itself, not its fallbacks
            best.status = "not_satisfying"
        return best, spent

    monkeypatch.setattr(bench.SplinePlanner, "_polish", polish)
    monkeypatch.setattr(bench.SplinePlanner, "_rest_legs_retry", lambda self, best, p, args: best)
    row = bench.bench_row(m, "many_target_25", "catmull_rom", "robust", None, 1)
    assert row["status"] == "ok"
    assert row["N"] == len(row["control_points"]) == len(row["times"])
    assert row["N"] == bench.SplinePlanner(m, bench.options_for(m)).N + 3


def test_the_side_by_side_summary_is_per_family_and_over_all():
    """stl-bench --random --peer prints, per family and over all, the totals' ratio, the median
    and fewest per mission, the robustness count and where ours was slower (a row the peer
    could not run counts in neither time figure)."""
    import io
    import math

    from stl_planner.bench import _peer_summary

    def row(name, ours_ok, ours_rho, ours_s, peer_ok, peer_rho, peer_s):
        return {"scenario": name, "ours_satisfied": ours_ok, "ours_robustness": ours_rho,
                "ours_solve_time_s": ours_s, "peer_satisfied": peer_ok, "peer_robustness": peer_rho,
                "peer_solve_time_s": peer_s, "time_ratio": peer_s / ours_s}

    rows = [row("a:1", True, 0.3, 0.01, True, 0.2, 1.0),     # 100x
            row("a:2", True, 0.1, 0.03, True, 0.2, 0.3),     # 10x, peer more robust
            row("a:3", True, 0.3, 0.02, False, -0.1, 0.01),  # ours slower, peer fails
            row("b:1", True, 0.3, 0.01, False, math.nan, math.nan)]
    out = io.StringIO()
    _peer_summary(rows[:3], "stlpy", "a:", out)
    assert out.getvalue() == ("  a: ours satisfied 3/3, stlpy 2/3; over the 2 missions both satisfy: stlpy takes "
                              "32.5x our total solve time (per mission median 55.0x, fewest 10.0x); our "
                              "robustness >= stlpy's on 1/2; ours slower on 1 of the 3 stlpy ran\n")
    out = io.StringIO()
    _peer_summary(rows[3:], "stlpy", "b:", out)
    assert out.getvalue() == "  b: ours satisfied 1/1, stlpy 0/1; ours slower on 0 of the 0 stlpy ran\n"


def test_a_peer_that_is_not_installed_is_an_error_before_any_solve(monkeypatch, capsys):
    """`stl-bench --peer stlpy` without the extra solved our side of every mission and exited 0
    with an empty table; now it exits 2 at once and says what to install."""
    from stl_planner import bench, peers

    monkeypatch.setattr(peers, "peer_available", lambda name="stlpy": f"stlpy is not installed: {peers.INSTALL_HINT}")
    monkeypatch.setattr(bench, "bench_row", lambda *a, **k: pytest.fail("solved without its peer"))
    assert bench.main(["--random", "2", "--peer", "stlpy"]) == 2
    assert "peer stlpy unavailable: stlpy is not installed: pip install '.[peers]'" in capsys.readouterr().err


def test_a_negative_seed_is_a_usage_error_before_any_mission_is_made(monkeypatch, capsys):
    """`stl-bench --random 2 --seed -1` ended in a ValueError traceback from the generator."""
    from stl_planner import bench

    monkeypatch.setattr(bench, "bench_row", lambda *a, **k: pytest.fail("solved with a bad seed"))
    with pytest.raises(SystemExit) as exit_:
        bench.main(["--random", "2", "--seed", "-1"])
    assert exit_.value.code == 2
    assert "--seed: seed must be >= 0, got -1" in capsys.readouterr().err


def test_repeated_list_options_add_up_and_random_takes_one_spline_and_mode(tmp_path, capsys):
    """`stl-bench --random N --family stopover --family sequenced` benchmarked the sequenced
    missions alone (argparse kept the last --family), and `--random` solved with the first
    --spline and --mode given and said nothing of the others."""
    out = tmp_path / "rows.json"
    assert bench.main(["--random", "2", "--seed", "3", "--family", "doors", "--family", "multitarget",
                       "--json", str(out)]) == 0
    assert sorted(r["family"] for r in json.loads(out.read_text())) == ["doors", "multitarget"]
    for option, values in (("--spline", ["catmull_rom", "rest_to_rest"]), ("--mode", ["robust", "boolean"])):
        with pytest.raises(SystemExit) as exit_:
            bench.main(["--random", "2", option, *values])
        assert exit_.value.code == 2
        assert f"--random takes one {option}, got {' '.join(values)}" in capsys.readouterr().err


def test_a_rows_solve_time_is_the_whole_call(monkeypatch, missions_path):
    """The row's time is the wall time of planner.solve(), the exact monitor's checks included;
    it was the plan's guess_time + solve_time, which leave them out. Here the plan's check
    (`_kept_inside`, after the solve) is made to take 0.2 s more."""
    import time

    from stl_planner.mission import load_mission

    m = load_mission(missions_path / "many_target_25.yaml")
    real_check, real_solve = bench.SplinePlanner._kept_inside, bench.SplinePlanner.solve
    reported = []

    def slow_check(self, plan, request):
        time.sleep(0.2)
        return real_check(self, plan, request)

    def solve(self, *args, **kwargs):
        plan = real_solve(self, *args, **kwargs)
        if self.fall_back:
            reported.append(plan.guess_time + plan.solve_time)
        return plan

    monkeypatch.setattr(bench.SplinePlanner, "_kept_inside", slow_check)
    monkeypatch.setattr(bench.SplinePlanner, "solve", solve)
    row = bench.bench_row(m, "many_target_25", "catmull_rom", "robust", None, 1)
    assert row["status"] == "ok" and len(reported) == 1
    assert row["solve_time_median_s"] >= reported[0] + 0.2


def test_side_by_side_rows_time_both_planners_by_the_median_of_the_repeats(monkeypatch, missions_path, tmp_path):
    """`stl-bench --peer stlpy --repeats 3` timed one solve of each planner and said nothing:
    --repeats was ignored side by side (and in --random batches). Now each side's solve time is
    the median of the repeats."""
    from stl_planner import peers

    calls = {"ours": 0, "peer": 0}
    real = bench.timed_solve

    def counted(planner, **request):
        calls["ours"] += 1
        return real(planner, **request)

    peer_times = iter([0.3, 0.1, 0.2])

    def fake_peer(mission):
        calls["peer"] += 1
        return peers.PeerResult("stlpy", "ok", next(peer_times), 0.1, 0.1, None, None)

    monkeypatch.setattr(bench, "timed_solve", counted)
    monkeypatch.setattr(peers, "peer_available", lambda name="stlpy": None)
    monkeypatch.setattr(peers, "solve_with_stlpy", fake_peer)
    out = tmp_path / "rows.json"
    assert bench.main(["--mission", str(missions_path / "stlpy_reach_avoid.yaml"), "--spline", "catmull_rom",
                       "--peer", "stlpy", "--repeats", "3", "--json", str(out)]) == 0
    assert calls == {"ours": 3, "peer": 3}
    (row,) = json.loads(out.read_text())
    assert row["peer_solve_time_s"] == 0.2 and row["ours_satisfied"]


def test_a_random_batch_takes_its_repeats_and_one_solve_by_default(monkeypatch, capsys):
    calls = []
    real = bench.timed_solve
    monkeypatch.setattr(bench, "timed_solve", lambda planner, **request: calls.append(1) or real(planner, **request))
    assert bench.main(["--random", "1", "--seed", "3", "--family", "multitarget", "--spline", "catmull_rom",
                       "--mode", "robust"]) == 0
    assert len(calls) == 1 and "one solve each" in capsys.readouterr().out
    assert bench.main(["--random", "1", "--seed", "3", "--family", "multitarget", "--spline", "catmull_rom",
                       "--mode", "robust", "--repeats", "2"]) == 0
    assert len(calls) == 3 and "the median of 2 solves each" in capsys.readouterr().out


def test_a_batch_side_by_side_takes_shipped_scenarios_in_the_same_run_and_summary(monkeypatch, capsys, tmp_path):
    """`--suite`/`--scenario` beside `--random ... --peer` were ignored silently, so the shipped
    scenarios and a batch could only be compared with the peer in two runs and two summaries.
    Now the scenarios are solved first, in the same run, and the last summary is over both."""
    from stl_planner import peers

    monkeypatch.setattr(peers, "peer_available", lambda name="stlpy": None)
    monkeypatch.setattr(peers, "solve_with_stlpy",
                        lambda mission: peers.PeerResult("stlpy", "ok", 1.0, 0.01, 0.01, None, None))
    out = tmp_path / "rows.json"
    assert bench.main(["--random", "1", "--seed", "3", "--family", "multitarget", "--scenario",
                       "stlpy_reach_avoid", "--spline", "catmull_rom", "--peer", "stlpy",
                       "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [r["scenario"].split(":")[0] for r in rows] == ["stlpy_reach_avoid", "multitarget"]
    printed = capsys.readouterr().out
    assert "scenarios: ours satisfied 1/1" in printed and "multitarget: ours satisfied 1/1" in printed
    assert "all: ours satisfied 2/2, stlpy 2/2; over the 2 missions both satisfy" in printed


def test_shipped_scenarios_with_a_batch_need_a_peer(capsys):
    with pytest.raises(SystemExit) as exited:
        bench.main(["--random", "1", "--suite", "stlpy"])
    assert exited.value.code == 2
    assert "--random with --suite or --scenario needs --peer" in capsys.readouterr().err
