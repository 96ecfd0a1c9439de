"""The planner's cheap refusals (stl_planner.feasibility): each proves a mission has no solution
and says why; missions that only look alike are not refused."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stl_planner.feasibility import _covered, refusal
from stl_planner.mission import Box, mission_from_yaml
from stl_planner.planner import SplinePlanner, options_for

REGIONS = """
  A: {min: [1, 1], max: [2, 2]}
  O: {min: [0.5, 0.5], max: [2.5, 2.5]}
  L: {min: [0.5, 0.5], max: [1.5, 2.5]}
  R: {min: [1.5, 0.5], max: [2.5, 2.5]}
  B: {min: [3, 3], max: [4, 4]}
  S: {min: [-0.5, -0.5], max: [1.2, 1.2]}
"""


def mission(spec, start=(0.0, 0.0), horizon=10, regions=REGIONS):
    """A 2D mission in [-1, 5]^2 with stlpy's limits (test_planner and test_formula_fuzz too)."""
    return mission_from_yaml(f"""
name: m
horizon: {horizon}
start: [{start[0]}, {start[1]}]
workspace: {{min: [-1, -1], max: [5, 5]}}
limits: {{velocity: 1.0, acceleration: 0.5}}
regions:{regions}
spec: "{spec}"
""")


@pytest.mark.parametrize("spec, start, words", [
    ("F[0,10] A & G[0,10] !A", (0, 0), "F[0,10] A cannot be met: its targets lie inside obstacles it must avoid then (A in A)"),
    ("F[0,10] A & G[0,10] !O", (0, 0), "(A in O)"),
    # covered by two obstacles together, neither alone
    ("F[2,8] A & G[0,10] (!L & !R)", (0, 0), "(A in L, R)"),
    ("(F[0,4] A | F[2,6] A) & G[0,10] !O", (0, 0), "(A in O; A in O)"),
    ("F[0,10] B & G[0,10] !O", (1, 1), "is inside O, which"),
    ("G[0,10] (S | A) & F[0,10] B", (0, 0), "none of them overlaps B"),
    ("G[0,10] A & F[0,10] B", (0, 0), "is in none of the regions"),
])
def test_a_mission_without_solution_is_refused_with_why(spec, start, words):
    reason = refusal(mission(spec, start), start)
    assert reason is not None and words in reason, reason
    m = mission(spec, start)
    plan = SplinePlanner(m, options_for(m)).solve()       # at once, with the reason as its status
    assert plan.status == f"infeasible: {reason}" and not plan.ok


@pytest.mark.parametrize("spec", [
    "F[0,10] A & G[0,10] !L",                 # half of A is free
    "F[0,10] A & G[0,5] !O",                  # the target may be reached after the avoidance ends
    "(F[0,10] A | F[0,10] B) & G[0,10] !O",   # B is free
    "F[0,10] (A | B) & G[0,10] !O",
    "F[0,10] !A & G[0,10] !A",                # a negated target is not a region to reach
])
def test_missions_that_only_look_alike_are_not_refused(spec):
    assert refusal(mission(spec), (0.0, 0.0)) is None


boxes = st.tuples(st.floats(0, 4), st.floats(0, 4), st.floats(0.1, 3), st.floats(0.1, 3)).map(
    lambda b: Box(np.array([b[0], b[1]]), np.array([b[0] + b[2], b[1] + b[3]])))


@settings(max_examples=200, deadline=None)
@given(boxes, st.lists(boxes, max_size=5), st.integers(0, 2**32 - 1))
def test_covered_means_every_interior_point_is_in_a_cover(box, covers, seed):
    points = np.random.default_rng(seed).uniform(box.lo, box.hi, (300, 2))
    in_some = np.array([any(np.all(p >= c.lo) and np.all(p <= c.hi) for c in covers) for p in points])
    if _covered(box, covers):
        assert in_some.all()
    covers_whole = [Box(box.lo - 0.1, box.hi + 0.1)]
    assert _covered(box, covers + covers_whole)


def test_no_random_mission_is_refused():
    """Every random mission has a witness trajectory that satisfies it: no refusal may prove it
    infeasible (a refusal that is not sound would show here)."""
    from stl_planner.random_missions import FAMILIES, generate_batch

    for rm in generate_batch(100, 3, tuple(FAMILIES) + ("stopover",)):
        assert refusal(rm.mission, rm.mission.start) is None, rm.mission.name
