"""Random missions (issue 9): valid documents, a witness that satisfies them within the limits,
and the same seed giving the same mission."""
import copy
import math

import numpy as np
import pytest

from stl_planner import random_missions as rmod
from stl_planner import spec as stl
from stl_planner.mission import mission_from_dict, mission_from_yaml
from stl_planner.random_missions import (ALL_FAMILIES, FAMILIES, WITNESS_MARGIN, batch_seed, box_gap, describe,
                                         generate, generate_batch, point_box_gap,
                                         segment_clear_of_box, segment_time)
from stl_planner.robustness import robustness
from stl_planner.splines import RestToRestSpline

SEEDS = range(20)


@pytest.fixture(scope="module")
def missions():
    return {fam: [generate(fam, s) for s in SEEDS] for fam in ALL_FAMILIES}


def _split(rm):
    obstacles = {n: b for n, b in rm.mission.regions.items() if n.startswith("O")}
    targets = {n: b for n, b in rm.mission.regions.items() if not n.startswith("O")}
    return obstacles, targets


@pytest.mark.parametrize("family", ALL_FAMILIES)
def test_documents_load_and_round_trip(missions, family):
    for rm in missions[family]:
        doc = copy.deepcopy(rm.document)
        m = mission_from_dict(doc, source=f"random:{family}:{rm.seed}")
        assert m.to_dict() == rm.document
        assert rm.mission.source == f"random:{family}:{rm.seed}"
        assert mission_from_yaml(rm.to_yaml()).to_dict() == rm.document
        assert m.dim == 2 and m.limits.velocity == rmod.VELOCITY
        assert m.limits.acceleration == rmod.ACCELERATION
        assert 15 <= m.horizon <= 60
        assert stl.time_bound(m.formula) <= m.horizon
        assert not m.planner and len(rm.witness.points) <= rmod.MAX_WITNESS_POINTS


@pytest.mark.parametrize("family", ALL_FAMILIES)
def test_witness_satisfies_within_the_limits(missions, family):
    for rm in missions[family]:
        m, w = rm.mission, rm.witness
        assert isinstance(w, RestToRestSpline)
        rho = robustness(m.formula, w, m.regions)
        assert rho == rm.witness_robustness and rho > WITNESS_MARGIN
        # a finer grid agrees (the monitor's dt is not what makes it pass)
        assert robustness(m.formula, w, m.regions, dt=0.002) > WITNESS_MARGIN
        assert np.allclose(w.points[0], m.start) and w.t_start == 0.0
        assert w.t_end <= m.horizon
        assert np.all(w.points >= m.workspace.lo) and np.all(w.points <= m.workspace.hi)
        vmax, amax = w.max_abs_derivatives(dt=0.005)
        assert np.all(vmax <= m.limits.velocity) and np.all(amax <= m.limits.acceleration)
        # the planner's rest-to-rest bounds (2.34)/(2.35), per segment and axis
        dp, T = np.abs(np.diff(w.points, axis=0)), np.diff(w.times)[:, None]
        assert np.all(dp <= 8 / 15 * m.limits.velocity * T)
        assert np.all(dp <= 3 * m.limits.acceleration * T ** 2 / (10 * math.sqrt(3)))
        # and each segment that moves is as fast as they allow, to the TIME_STEP grid (patrol's
        # legs added each leg's cumulative times to the witness's clock twice)
        for p, q, duration in zip(w.points, w.points[1:], np.diff(w.times)):
            if np.any(p != q):
                assert rmod.segment_time(p, q) - 1e-9 <= duration <= rmod.segment_time(p, q) + rmod.TIME_STEP + 1e-9
        # every segment on the safe side of one face of every obstacle (the planner's condition)
        obstacles, _ = _split(rm)
        for p, q in zip(w.points, w.points[1:]):
            for box in obstacles.values():
                assert segment_clear_of_box(p, q, box, rmod.CLEARANCE)


@pytest.mark.parametrize("family", ALL_FAMILIES)
def test_layout_rules(missions, family):
    for rm in missions[family]:
        obstacles, targets = _split(rm)
        assert 1 <= len(targets) <= 10 and rm.n_targets == len(targets)
        assert rm.n_obstacles == len(obstacles) >= 1
        for box in targets.values():
            assert np.all(box.hi - box.lo >= 0.6 - 1e-9) and np.all(box.hi - box.lo <= 1.5 + 1e-9)
            assert all(box_gap(box, o) >= rmod.TARGET_OBSTACLE_GAP for o in obstacles.values())
        for box in obstacles.values():
            assert np.all(box.hi - box.lo >= 1.0 - 1e-9) and np.all(box.hi - box.lo <= 2.5 + 1e-9)
            assert point_box_gap(rm.mission.start, box) >= rmod.START_GAP
        for name in rm.mission.regions:
            assert name.isidentifier()


def test_family_shapes(missions):
    for rm in missions["multitarget"]:
        obstacles, targets = _split(rm)
        groups = {n.split("_")[0] for n in targets}
        assert 2 <= len(groups) <= 4 and 1 <= len(obstacles) <= 3
        sizes = {sum(1 for n in targets if n.split("_")[0] == g) for g in groups}
        assert len(sizes) == 1 and 1 <= sizes.pop() <= 3
    windows = 0
    for rm in missions["sequenced"]:
        obstacles, targets = _split(rm)
        assert 2 <= len(targets) <= 5 and 1 <= len(obstacles) <= 3
        tasks = [t for t in stl.fragment_tasks(rm.mission.fragment) if t.kind == "F"]
        assert [str(t.state) for t in tasks] == [f"T{i}" for i in range(1, len(targets) + 1)]
        assert all(b.b <= c.b for b, c in zip(tasks, tasks[1:]))     # deadlines in order
        windows += any(t.a > 0 for t in tasks)
    assert 0 < windows < len(SEEDS)
    dwell = 0
    for rm in missions["obstacle_field"]:
        obstacles, targets = _split(rm)
        assert set(targets) == {"G"} and 3 <= len(obstacles) <= 8
        assert any(rmod.segment_hits_box(rm.mission.start, targets["G"].center, o, rmod.CLEARANCE)
                   for o in obstacles.values())     # the field is in the way
        dwell += "G[0,3] G" in rm.document["spec"]
    assert 0 < dwell < len(SEEDS)
    two_doors = 0
    for rm in missions["doors"]:
        obstacles, others = _split(rm)
        doors = sorted(n for n in others if n.startswith("D"))
        assert 1 <= len(doors) <= 2 and 1 <= len(obstacles) <= 2
        assert set(others) == {"G", *doors, *(f"K{n[1:]}" for n in doors)}
        tasks = [t for t in stl.fragment_tasks(rm.mission.fragment) if t.kind == "U"]
        assert sorted(str(t) for t in tasks) == sorted(f"(!{d} U[0,{rm.mission.horizon:g}] K{d[1:]})"
                                                       for d in doors)
        assert rmod.segment_hits_box(rm.mission.start, others["G"].center, others["D1"], rmod.CLEARANCE)
        two_doors += len(doors) == 2
    assert 0 < two_doors < len(SEEDS)
    shapes = set()
    for rm in missions["stopover"]:
        obstacles, others = _split(rm)
        stops = sorted(n for n in others if n.startswith("S"))
        groups = sorted({n.split("_")[0] for n in stops})
        assert 1 <= len(groups) <= 2 and 1 <= len(obstacles) <= 3 and set(others) == {"G", *stops}
        holds = [t for t in stl.fragment_tasks(rm.mission.fragment) if t.kind == "FG"]
        assert len(holds) == len(stops) and all(2 <= t.tau <= 5 for t in holds)
        # the witness stays at a stopover's centre for longer than the dwell (a segment of no length)
        stays = np.diff(rm.witness.times)[np.all(np.diff(rm.witness.points, axis=0) == 0, axis=1)]
        assert len(stays) == len(groups) and np.all(stays >= 2 + rmod.STOPOVER_MARGIN - 1e-9)
        shapes.add((len(groups), len(stops) // len(groups)))
    assert len(shapes) > 2
    kinds = set()
    for rm in missions["patrol"]:
        obstacles, others = _split(rm)
        assert set(others) in ({"P", "G"}, {"E", "P", "G"}) and 1 <= len(obstacles) <= 2
        tasks = stl.fragment_tasks(rm.mission.fragment)
        (watch,) = [t for t in tasks if str(t.state) == "P"]
        assert watch.kind in ("G", "GF") and 3 <= watch.b - watch.a <= 12
        # the witness stays at P's centre from PATROL_MARGIN before the watch to after it
        stays = np.flatnonzero(np.all(np.diff(rm.witness.points, axis=0) == 0, axis=1))
        (k,) = stays
        assert rm.witness.times[k] <= watch.a - rmod.PATROL_MARGIN + 1e-9
        assert rm.witness.times[k + 1] == pytest.approx(watch.b + rmod.PATROL_MARGIN)
        kinds.add((watch.kind, "E" in others))
    assert {kind for kind, _ in kinds} == {"G", "GF"} and {first for _, first in kinds} == {True, False}


def test_a_default_batch_has_no_extra_family():
    assert {"stopover", "patrol"} <= set(ALL_FAMILIES) and not {"stopover", "patrol"} & set(FAMILIES)
    assert {rm.family for rm in generate_batch(10, 0)} == set(FAMILIES)
    assert {rm.family for rm in generate_batch(3, 0, families=("stopover",))} == {"stopover"}


def test_same_seed_same_mission_and_seeds_differ(missions):
    state = np.random.get_state()[1].copy()
    for fam in ALL_FAMILIES:
        for s in (0, 7, 19):
            again = generate(fam, s)
            assert again.document == missions[fam][s].document
            assert np.array_equal(again.witness.points, missions[fam][s].witness.points)
            assert np.array_equal(again.witness.times, missions[fam][s].witness.times)
        docs = {repr(rm.document["regions"]) + rm.document["spec"] for rm in missions[fam]}
        assert len(docs) == len(SEEDS)
    assert np.array_equal(np.random.get_state()[1], state)    # no global random state used
    assert generate("multitarget", 3).document != generate("sequenced", 3).document


def test_batch_is_deterministic_and_cycles_families():
    batch = generate_batch(7, 42)
    assert [rm.family for rm in batch] == [FAMILIES[i % len(FAMILIES)] for i in range(7)]
    assert [rm.document for rm in batch] == [rm.document for rm in generate_batch(7, 42)]
    assert batch[4].document == generate(batch[4].family, batch_seed(42, 4)).document
    assert batch[0].seed != generate_batch(1, 43)[0].seed
    only = generate_batch(3, 0, families=("obstacle_field",))
    assert {rm.family for rm in only} == {"obstacle_field"}
    assert len({rm.seed for rm in only}) == 3


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown family"):
        generate("maze", 0)
    with pytest.raises(ValueError, match="seed"):
        generate("multitarget", -1)
    with pytest.raises(ValueError, match="unknown family"):
        generate_batch(2, 0, families=("maze",))


def test_segment_time_is_the_fastest_within_the_limits():
    for D in (0.05, 0.5, 1.0, 2.0, 5.0, 9.0):
        T = segment_time([0.0, 0.0], [D, 0.3 * D])
        w = RestToRestSpline([[0.0, 0.0], [D, 0.3 * D]], [0.0, T])
        vmax, amax = w.max_abs_derivatives(dt=T / 2000)
        assert vmax[0] <= rmod.VELOCITY and amax[0] <= rmod.ACCELERATION
        # tight: one of the two limits is within a 0.01 s rounding of being reached
        slower = (T - rmod.TIME_STEP) / T
        assert vmax[0] / slower > rmod.VELOCITY or amax[0] / slower ** 2 > rmod.ACCELERATION
    assert segment_time([1.0, 1.0], [1.0, 1.0]) == 0.0


def test_describe_is_one_line(missions):
    rm = missions["sequenced"][0]
    line = describe(rm)
    assert "\n" not in line and "sequenced" in line and str(rm.seed) in line
    assert f"T {rm.mission.horizon:g} s" in " ".join(line.split())


@pytest.mark.parametrize("argv, message", [
    (["--seed", "-1"], "seed must be >= 0, got -1"),
    (["--seed", "1.5"], "expected a non-negative whole number, got '1.5'"),
    (["--count", "0"], "count must be >= 1, got 0"),
    (["--count", "-4"], "count must be >= 1, got -4"),
])
def test_the_command_line_refuses_a_bad_seed_or_count_with_a_usage_error(argv, message, capsys):
    """`python -m stl_planner.random_missions --seed -1` ended in a ValueError traceback, and
    `--count 0` printed nothing and exited 0; both are usage errors now (exit 2, one line)."""
    from stl_planner import random_missions

    with pytest.raises(SystemExit) as exit_:
        random_missions.main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
