"""stlpy's RandomMultitarget drawn as stlpy draws it (stl_planner.stlpy_missions), and stl-bench's
batch of them. The draws need nothing extra; comparing them with stlpy's own needs stlpy."""
import json

import numpy as np
import pytest

from stl_planner import bench, stlpy_missions
from stl_planner.mission import load_mission, missions_dir


def _boxes(mission):
    return {name: (box.lo.tolist(), box.hi.tolist()) for name, box in mission.regions.items()}


def test_seed_0_is_the_shipped_random_multitarget_mission():
    drawn = stlpy_missions.random_multitarget(0)
    shipped = load_mission(missions_dir() / "stlpy_random_multitarget.yaml")
    assert drawn.name == shipped.name
    assert _boxes(drawn) == _boxes(shipped)            # full precision: the same draws
    assert str(drawn.formula) == str(shipped.formula)
    assert drawn.start.tolist() == shipped.start.tolist() and drawn.horizon == shipped.horizon
    assert drawn.limits == shipped.limits


@pytest.mark.parametrize("seed", [1, 2, 4, 37])
def test_the_draws_are_stlpys_own_clipped_to_the_workspace(seed):
    """stlpy's RandomMultitarget(1, 5, 2, 25, seed): the same boxes, each clipped to 0..10 (seed
    4's obstacle reaches x = 10.7); drawing ours leaves numpy's global generator as it was."""
    benchmarks = pytest.importorskip("stlpy.benchmarks")
    state = np.random.get_state()
    theirs = benchmarks.RandomMultitarget(1, 5, 2, 25, seed=seed)
    np.random.set_state(state)
    before = np.random.get_state()[1].copy()
    ours = _boxes(stlpy_missions.random_multitarget(seed))
    assert np.array_equal(np.random.get_state()[1], before)
    boxes = theirs.obstacles + [t for group in theirs.targets for t in group]
    names = ["O1"] + [f"T{g}_{j}" for g in range(1, 6) for j in (1, 2)]
    for name, (x0, x1, y0, y1) in zip(names, boxes):
        assert ours[name] == ([x0, y0], [min(x1, 10.0), min(y1, 10.0)])
    if seed == 4:
        assert theirs.obstacles[0][1] > 10.0 and ours["O1"][1][0] == 10.0


def test_a_seed_outside_numpys_range_is_refused():
    for seed in (-1, 2 ** 32, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            stlpy_missions.random_multitarget(seed)


def test_the_batch_plans_each_seed_and_says_why_it_refuses_one(tmp_path, capsys):
    """Seeds 1..2: seed 1 planned (exact rho > 0), seed 2 refused (the start inside the
    obstacle), one record each with its family and seed; the same run twice, the same rows."""
    rows = []
    for k in range(2):
        out = tmp_path / f"stlpy{k}.json"
        assert bench.main(["--stlpy-multitarget", "2", "--seed", "1", "--spline", "catmull_rom",
                           "--mode", "robust", "--json", str(out)]) == 0
        rows.append(json.loads(out.read_text()))
    first, second = rows
    assert [(r["family"], r["seed"]) for r in first] == [("stlpy_multitarget", 1), ("stlpy_multitarget", 2)]
    assert first[0]["status"] == "ok" and first[0]["robustness"] > 0
    assert first[1]["status"].startswith("infeasible: the start") and "inside O1" in first[1]["status"]
    for a, b in zip(first, second):
        assert (a["status"], a["robustness"], a["control_points"]) == (b["status"], b["robustness"], b["control_points"])
    text = capsys.readouterr().out
    assert "no feasibility witness" in text and "failed stlpy_multitarget:2" in text


def test_the_batch_takes_one_spline_and_is_not_mixed_with_random(capsys):
    for argv in (["--stlpy-multitarget", "1", "--spline", "catmull_rom", "rest_to_rest"],
                 ["--stlpy-multitarget", "1", "--random", "1"],
                 ["--stlpy-multitarget", "0"],
                 ["--stlpy-multitarget", "2", "--seed", str(2 ** 32 - 1)]):
        with pytest.raises(SystemExit) as exit_:
            bench.main(argv)
        assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "takes one --spline" in err and "two batches" in err and "must be >= 1" in err and "2**32" in err
