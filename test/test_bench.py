import json

from stl_planner import bench

FIELDS = {"scenario", "T", "N", "spline", "mode", "status", "iterations", "smooth_robustness",
          "robustness", "relaxed_robustness", "solve_time_median_s", "solve_time_p95_s",
          "build_time_s", "control_points", "times", "gamma", "k"}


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
    assert rows[0]["gamma"] > 0 and rows[1]["gamma"] is None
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
