"""Random formulas of every supported shape (the missions nobody wrote for us): each one the
parser accepts builds an NLP of bounded size and is planned without an exception. This found
a zero-width inner operator's ZeroDivisionError, a dense recurrence's 8,000 windows and a
one-region recurrence that filled N up to 40."""
import numpy as np
from hypothesis import HealthCheck, example, given, settings, strategies as st

from stl_planner import spec as stl
from stl_planner.mission import MissionError
from stl_planner.planner import N_MAX, SplinePlanner, options_for
from test_feasibility import mission

TIMES = st.sampled_from([0, 0.5, 1, 2, 3.3, 5, 10])
WIDTHS = st.sampled_from([0, 0.001, 0.5, 1, 2, 5])
ATOMS = st.sampled_from(["A", "B", "O", "!A", "!B", "!O"])
STATES = st.recursive(ATOMS, lambda inner: st.tuples(inner, st.sampled_from(["&", "|"]), inner).map(
    lambda t: f"({t[0]} {t[1]} {t[2]})"), max_leaves=3)


@st.composite
def tasks(draw):
    a, w = draw(TIMES), draw(WIDTHS)
    window = f"[{a:g},{a + w:g}]"
    c, v = draw(TIMES), draw(WIDTHS)
    inner = f"[{c:g},{c + v:g}]"
    shape = draw(st.sampled_from(["F", "G", "FG", "GF", "U"]))
    s = draw(STATES)
    if shape in ("F", "G"):
        return f"{shape}{window} {s}"
    if shape == "U":
        return f"({draw(STATES)} U{window} {s})"
    return f"{shape[0]}{window} {shape[1]}{inner} {s}"


FORMULAS = st.lists(tasks(), min_size=1, max_size=3).flatmap(
    lambda parts: st.sampled_from([" & ", " | "]).map(lambda op: op.join(parts)))


REGIONS = """
  A: {min: [1, 1], max: [2, 2]}
  B: {min: [3, 0], max: [4, 1]}
  O: {min: [1.5, 3], max: [2.5, 4]}
"""


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(FORMULAS)
@example("G[0,10] F[0,0] !A & F[5,10] B")          # the ones it found, always tried
@example("G[3,8] F[0,2] A")
def test_every_accepted_formula_builds_a_bounded_nlp_and_is_planned(spec):
    try:
        m = mission(spec, horizon=25, regions=REGIONS)
    except (MissionError, stl.SpecError):
        return                      # refused with its reason: what the parser tests check
    planner = SplinePlanner(m, options_for(m, max_iter=30))
    assert planner.N <= N_MAX and planner.n_g < 1000, (spec, planner.N, planner.n_g)
    plan = planner.solve()
    assert isinstance(plan.status, str) and not np.isnan(plan.robustness), (spec, plan.status)
