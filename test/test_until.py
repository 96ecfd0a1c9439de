"""Until: parser, exact monitor at interval edges, smooth encoding bounds, and a planned mission."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_planner import spec as stl
from stl_planner.mission import mission_from_dict
from stl_planner.planner import PlannerOptions, SplinePlanner
from stl_planner.robustness import SampledTrajectory, _until, robustness

BOXES = {"D": {"min": [4, 0], "max": [5, 10]}, "K": {"min": [1, 8], "max": [2, 9]},
         "G": {"min": [8, 4], "max": [9, 5]}}


def mission(spec, horizon=40.0):
    return mission_from_dict({"name": "door", "horizon": horizon, "start": [1, 1],
                              "workspace": {"min": [0, 0], "max": [10, 10]},
                              "limits": {"velocity": 1.0, "acceleration": 0.5},
                              "regions": BOXES, "spec": spec})


def test_parser_until_binds_tighter_than_and_and_keeps_regions_named_u():
    phi = stl.parse("!D U[0,30] K & F[0,40] G")
    assert isinstance(phi, stl.And) and isinstance(phi.children[0], stl.Until)
    until = phi.children[0]
    assert (until.a, until.b, str(until.left), str(until.right)) == (0, 30, "!D", "K")
    assert isinstance(stl.parse("U & F[0,1] U"), stl.And)     # U without '[' is a region


@pytest.mark.parametrize("text, construct", [
    ("a U[0,1] b U[0,1] c", "chained 'U'"),
    ("F[0,5] (a U[0,1] b)", "'U' under 'F'/'G'"),
    ("a U[0,1] F[0,2] b", "both sides of 'U'"),
    ("G[0,1] F[0,1] G[0,1] a", "three nested time operators"),
])
def test_unsupported_constructs_are_named_with_their_position(text, construct):
    with pytest.raises(stl.SpecError) as err:
        stl.normalize(stl.parse(text), text)
    assert construct in str(err.value) and err.value.position is not None


def test_until_monitor_matches_its_definition_on_random_signals():
    rng = np.random.default_rng(0)
    for _ in range(100):
        n = int(rng.integers(1, 25))
        left, right = rng.normal(size=n), rng.normal(size=n)
        lo = int(rng.integers(0, 4))
        hi = lo + int(rng.integers(0, 6))
        held_l = np.concatenate([left, np.full(hi + 1, left[-1])])
        held_r = np.concatenate([right, np.full(hi + 1, right[-1])])
        ref = [max(min(held_r[k], held_l[j:k + 1].min()) for k in range(j + lo, j + hi + 1)) for j in range(n)]
        assert np.allclose(_until(left, right, lo, hi), ref)


def test_until_monitor_matches_its_definition_with_long_windows_and_unknown_samples():
    """The O(n) monitor (one backward pass, not one vector operation per offset): windows longer
    than the signal, empty ones, and the +-inf that robustness_bounds fills unknown samples with."""
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(1, 30))
        left, right = rng.normal(size=n), rng.normal(size=n)
        for signal in (left, right):
            unknown = rng.random(n) < 0.15
            signal[unknown] = rng.choice([np.inf, -np.inf], size=int(unknown.sum()))
        lo = int(rng.integers(0, 12))
        hi = lo + int(rng.integers(-1, 40))
        if hi < lo:
            assert np.all(_until(left, right, lo, hi) == -np.inf)
            continue
        held_l = np.concatenate([left, np.full(hi + 1, left[-1])])
        held_r = np.concatenate([right, np.full(hi + 1, right[-1])])
        ref = [max(min(held_r[k], held_l[j:k + 1].min()) for k in range(j + lo, j + hi + 1)) for j in range(n)]
        assert np.array_equal(_until(left, right, lo, hi), ref)


def test_until_at_interval_edges():
    m = mission("!D U[2,3] K")
    # inside K from t = 3 exactly: satisfied; from t = 3.02 (after the window): violated
    for enter, sign in ((3.0, 1), (3.02, -1)):
        traj = SampledTrajectory([0, enter - 0.01, enter, 10], [[1.5, 7], [1.5, 7], [1.5, 8.5], [1.5, 8.5]])
        assert np.sign(robustness(m.formula, traj, m.regions)) == sign
    # crossing the door before reaching the key violates it, whatever comes next
    traj = SampledTrajectory([0, 1, 2, 3], [[1, 1], [4.5, 1], [1.5, 8.5], [1.5, 8.5]])
    assert robustness(m.formula, traj, m.regions) < 0


def test_empty_eventually_window_is_never_optimistic():
    m = mission("F[1.001,1.005] K")
    traj = SampledTrajectory([0, 10], [[1.5, 8.5], [1.5, 8.5]])   # always inside K
    assert robustness(m.formula, traj, m.regions, dt=0.01) == -np.inf


def test_door_puzzle_plans_key_before_door():
    m = mission("!D U[0,30] K & F[0,40] G")
    plan = SplinePlanner(m, PlannerOptions()).solve()
    assert plan.ok and plan.robustness > 0, plan.status
    spline = plan.make_spline()
    t = np.arange(0, plan.times[-1], 0.01)
    p = spline(t)
    in_key = np.all((p >= BOXES["K"]["min"]) & (p <= BOXES["K"]["max"]), axis=1)
    in_door = np.all((p > BOXES["D"]["min"]) & (p < BOXES["D"]["max"]), axis=1)
    assert in_key.any() and in_door.any()
    assert t[in_key][0] < t[in_door][0]


def test_until_smooth_robustness_bounds_hold_at_the_solution():
    m = mission("!D U[0,30] K & F[0,40] G")
    planner = SplinePlanner(m, PlannerOptions())
    plan = planner.solve()
    # smooth >= epsilon implies the exact encoding >= 0, which implies the spline satisfies it
    if plan.smooth_robustness >= planner.epsilon:
        assert plan.robustness > 0


def test_first_stage_never_routes_through_a_door_before_its_key():
    """stlpy's door puzzle: the goal is walled off by doors D1, D2 until keys K1, K2 are visited;
    a tour that heads for the goal first is pruned, not routed through the doors."""
    from stl_planner.mission import load_mission, missions_dir

    m = load_mission(missions_dir() / "stlpy_door_puzzle.yaml")
    planner = SplinePlanner(m, PlannerOptions(N=12))
    goal_group = next(g for g, alts in enumerate(planner.guess.groups)
                      if any(goal.box is m.regions["GOAL"] for alt in alts for goal in alt))
    for order in planner.guess.tours(m.start, 0.0):
        assert [g for g, _ in order][-1] == goal_group, order


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_doors_missions_are_planned_key_before_door(seed):
    """The random doors family (1-2 doors across the way, each to be entered only after its
    key): a cold plan satisfies the whole formula by the exact monitor, every until included."""
    from stl_planner.planner import options_for
    from stl_planner.random_missions import generate

    m = generate("doors", seed).mission
    plan = SplinePlanner(m, options_for(m)).solve()
    assert plan.ok and plan.robustness > 0, plan.status
    spline = plan.make_spline()
    untils = [t for t in stl.fragment_tasks(m.fragment) if t.kind == "U"]
    assert untils and all(robustness(t.to_formula(), spline, m.regions) > 0 for t in untils)


def test_the_door_puzzle_with_30_s_is_planned_keys_first():
    """stlpy_door_puzzle_30 (the door puzzle, which has no solution at 25 s, with 30 s): a cold
    plan satisfies it by the exact monitor, both untils included, within the limits."""
    from stl_planner.mission import load_mission, missions_dir
    from stl_planner.planner import options_for

    m = load_mission(missions_dir() / "stlpy_door_puzzle_30.yaml")
    plan = SplinePlanner(m, options_for(m)).solve()
    assert plan.ok and plan.robustness > 0, plan.status
    spline = plan.make_spline()
    untils = [t for t in stl.fragment_tasks(m.fragment) if t.kind == "U"]
    assert len(untils) == 2 and all(robustness(t.to_formula(), spline, m.regions) > 0 for t in untils)
    vmax, amax = spline.max_abs_derivatives(dt=0.005)
    assert np.all(vmax <= m.limits.velocity * 1.001) and np.all(amax <= m.limits.acceleration * 1.001)


def _unbounded_until_by_loop(left, right, after):
    out, u = np.empty(len(left)), after
    for s in range(len(left) - 1, -1, -1):
        u = min(left[s], max(right[s], u))
        out[s] = u
    return out


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3000), st.integers(0, 2**32 - 1))
def test_the_unbounded_until_without_a_loop_is_the_loop_exactly(n, seed):
    """The backward pass U[s] = min(left[s], max(right[s], U[s+1])) as composed clamps (log2 n
    vector steps, robustness._unbounded_until): the loop's numbers exactly, long signals (the
    door puzzle's 3,000 samples) and the +-inf of unknown samples included."""
    from stl_planner.robustness import _unbounded_until

    rng = np.random.default_rng(seed)
    left, right = rng.normal(size=n), rng.normal(size=n)
    for signal in (left, right):
        signal[rng.random(n) < 0.1] = np.inf
        signal[rng.random(n) < 0.1] = -np.inf
    after = min(left[-1], right[-1])
    assert np.array_equal(_unbounded_until(left, right, after), _unbounded_until_by_loop(left, right, after))
