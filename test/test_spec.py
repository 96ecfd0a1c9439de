import numpy as np
import pytest

from stl_planner import spec as stl
from stl_planner.mission import Box


def test_precedence_and_atoms():
    phi = stl.parse("F[0,20] D1 & F[0,20] D2 | G[0,40] !O")
    assert isinstance(phi, stl.Or)
    left, right = phi.children
    assert isinstance(left, stl.And) and len(left.children) == 2
    assert isinstance(right, stl.Always) and right.child == stl.Atom("O", True, right.child.pos)
    assert [a.region for a in stl.atoms(phi)] == ["D1", "D2", "O"]


def test_region_named_like_an_operator():
    phi = stl.parse("F[0,25] G & G[0,5] F")
    a, b = phi.children
    assert isinstance(a, stl.Eventually) and a.child.region == "G"
    assert isinstance(b, stl.Always) and b.child.region == "F"


def test_numbers_and_time_bound():
    phi = stl.parse("G[20,40] F[0,20] R1")
    assert stl.time_bound(phi) == 60
    assert stl.time_bound(stl.parse("F[0.5, 2.5e1] A")) == 25


@pytest.mark.parametrize("text, pos, words", [
    ("F[5,2] A", 1, "reversed interval"),
    ("(F[0,1] A & B", 0, "never closed"),
    ("F[0,1] A) & B", 8, "without a matching"),
    ("F[0,1] A & !(A U[0,1] B)", 11, "negation is a release"),
    ("F[0,1] A -> ", 12, "ends where"),
    ("F[0,1] A &", 10, "ends where"),
    ("F[0 1] A", 4, "expected ','"),
    ("A $ B", 2, "unexpected character"),
    ("", 0, "empty"),
    ("F[a,1] A", 2, "expected a number"),
])
def test_parse_errors_name_the_position(text, pos, words):
    with pytest.raises(stl.SpecError) as err:
        stl.parse(text)
    assert err.value.position == pos
    assert words in str(err.value)
    assert "^" in str(err.value)


@pytest.mark.parametrize("text, nnf", [
    ("!F[0,20] O & F[0,20] A", "G[0,20] !O & F[0,20] A"),
    ("F[0,1] !(A & B)", "F[0,1] (!A | !B)"),
    ("G[0,10] !(O1 | O2)", "G[0,10] (!O1 & !O2)"),
    ("!G[0,4] F[0,2] A", "F[0,4] G[0,2] !A"),
    ("!(F[0,2] A | G[1,3] !B)", "G[0,2] !A & F[1,3] B"),
    ("!!A", "A"),
    ("A -> B", "!A | B"),
    ("A & B -> F[0,3] C | D", "!A | !B | F[0,3] C | D"),
    ("A -> B -> C", "!A | !B | C"),
    ("G[0,5] (A -> !B)", "G[0,5] (!A | !B)"),
    ("!A U[0,5] B", "!A U[0,5] B"),
])
def test_a_negation_or_an_implication_is_rewritten_in_positive_normal_form(text, nnf):
    """'!' of a formula was refused ("'!' must be followed by a region name (positive normal
    form)"): users write !F[0,T] O and G !(O1 | O2). It is pushed down to the atoms with the
    dualities (exact for robustness), and a -> b is !a | b."""
    assert str(stl.parse(text)) == str(stl.parse(nnf))


def test_the_rewritten_negation_is_minus_the_robustness():
    from stl_planner.robustness import SampledTrajectory, robustness

    regions = {"A": Box([0.0, 0.0], [1.0, 1.0]), "B": Box([2.0, 0.0], [3.0, 1.0])}
    rng = np.random.default_rng(3)
    for _ in range(20):
        path = SampledTrajectory(np.linspace(0, 12, 13), rng.uniform(-0.5, 3.5, size=(13, 2)))
        for text in ["F[0,5] A & G[1,4] (A | B)", "G[0,3] F[0,2] B", "F[0,6] G[0,2] (A & !B)"]:
            rho = robustness(stl.parse(text), path, regions)
            assert robustness(stl.parse(f"!({text})"), path, regions) == -rho
        assert robustness(stl.parse("F[0,5] A -> G[0,5] B"), path, regions) == max(
            -robustness(stl.parse("F[0,5] A"), path, regions), robustness(stl.parse("G[0,5] B"), path, regions))


def test_a_long_chain_of_implications_parses():
    """999 arrows between 1000 atoms (the atom limit) recursed past Python's limit."""
    phi = stl.parse("A -> " * 999 + "B")
    assert isinstance(phi, stl.Or) and len(phi.children) == 1000
    assert str(phi.children[0]) == "!A" and str(phi.children[-1]) == "B"


def test_a_chain_of_negations_is_bounded_like_any_nesting():
    with pytest.raises(stl.SpecError) as err:
        stl.parse("!" * 5000 + "A")
    assert "nesting deeper than 100" in str(err.value) and err.value.position == 100


def test_normalize_fragment():
    frag = stl.normalize(stl.parse("F[0,20] (G[0,5] T1 | G[0,5] T2) & G[0,25] !O & F[0,25] G"))
    assert isinstance(frag, stl.Junction) and frag.op == "&"
    kinds = [t.kind for t in stl.fragment_tasks(frag)]
    assert kinds == ["FG", "FG", "G", "F"]
    fg = next(stl.fragment_tasks(frag))
    assert (fg.a, fg.b, fg.tau) == (0, 20, 5)


def test_normalize_shifts_inner_interval():
    task = stl.normalize(stl.parse("G[10,30] F[2,6] A"))
    assert (task.kind, task.a, task.b, task.tau) == ("GF", 12, 32, 4)
    same = stl.normalize(stl.parse("F[1,2] F[3,4] A"))
    assert (same.kind, same.a, same.b) == ("F", 4, 6)


def test_a_zero_width_inner_operator_is_a_shift():
    """G[0,10] F[0,0] !A was a recurrence with windows of zero width: stl-bench and the planner
    died of a ZeroDivisionError building it. F[c,c] s = G[c,c] s = s shifted by c."""
    recur = stl.normalize(stl.parse("G[0,10] F[2,2] !A"))
    assert (recur.kind, recur.a, recur.b) == ("G", 2, 12)
    reach_hold = stl.normalize(stl.parse("F[1,5] G[3,3] A"))
    assert (reach_hold.kind, reach_hold.a, reach_hold.b) == ("F", 4, 8)


def test_a_dense_recurrence_is_planned_as_the_hold_that_implies_it():
    """G[10,12] F[0,0.001] A asks for a visit every millisecond: 8,000 windows of the relaxation
    and as many revisits in the first stage took minutes to build. More revisits than
    DENSE_RECURRENCE_REVISITS and the planner asks for G[10.001,12] A, which implies it."""
    from stl_planner.robustness import SampledTrajectory, robustness

    dense = stl.normalize(stl.parse("G[10,12] F[0,0.001] A"))
    hold = dense.implied_hold()
    assert dense.dense and (hold.kind, hold.a, hold.b) == ("G", 10.001, 12)
    assert dense.visit() == hold.visit()
    assert not stl.normalize(stl.parse("G[20,40] F[0,20] A")).dense      # persistent surveillance's
    # the hold implies the recurrence: a trajectory in A over [a + tau, b] only (sampled at 1 ms)
    regions = {"A": Box(np.array([1.0, 0.0]), np.array([2.0, 1.0]))}
    times = np.array([0.0, 10.0, 10.001, 12.0, 12.001, 20.0])
    inside, out = [1.5, 0.5], [3.0, 0.5]
    traj = SampledTrajectory(times, np.array([out, out, inside, inside, out, out]))
    assert robustness(dense.to_formula(), traj, regions, dt=0.001) > 0


def test_normalize_state_formula_and_bare_atom():
    task = stl.normalize(stl.parse("F[0,5] (A & !O)"))
    assert task.kind == "F" and isinstance(task.state, stl.And)
    assert stl.normalize(stl.parse("A")).kind == "F"


@pytest.mark.parametrize("text", ["F[0,5] G[0,2] F[0,1] A", "F[0,5] (G[0,2] A & G[0,1] B)",
                                  "G[0,5] (F[0,1] A | F[0,1] B)"])
def test_too_deep_nesting_is_an_error(text):
    with pytest.raises(stl.SpecError) as err:
        stl.normalize(stl.parse(text), text)
    assert "unsupported nesting" in str(err.value) and err.value.position is not None


def test_split_avoidance():
    frag = stl.normalize(stl.parse("F[0,20] D1 & G[0,40] !O & G[0,40] !P"))
    rest, avoid = stl.split_avoidance(frag)
    assert isinstance(rest, stl.TemporalTask) and rest.kind == "F"
    assert [t.state.region for t in avoid] == ["O", "P"]
    # under a disjunction safety is not mandatory, so nothing is split off
    rest, avoid = stl.split_avoidance(stl.normalize(stl.parse("F[0,1] A | G[0,40] !O")))
    assert avoid == []


@pytest.mark.parametrize("text, pos", [
    ("(" * 5000 + "A" + ")" * 5000, 100),
    ("F[0,1] " * 5000 + "A", 700),
    ("(F[0,1] " * 60 + "A" + ")" * 60, 8 * 50),
])
def test_nesting_deeper_than_the_limit_is_an_error_not_a_recursion_error(text, pos):
    with pytest.raises(stl.SpecError) as err:
        stl.parse(text)
    assert err.value.position == pos
    assert "nesting deeper than 100" in str(err.value)


def test_nesting_up_to_the_limit_parses():
    assert stl.MAX_NESTING == 100
    assert stl.parse("(" * 100 + "A" + ")" * 100) == stl.Atom("A", False, 100)
    phi = stl.parse("F[0,1] " * 100 + "A")
    assert stl.time_bound(phi) == 100
    assert stl.temporal_depth(stl.parse("F[0,1] " * 99 + "(A)")) == 99


def test_a_formula_of_more_than_1000_atoms_is_an_error():
    assert stl.MAX_ATOMS == 1000
    ok = " & ".join(["F[0,1] A"] * 1000)
    assert len(list(stl.atoms(stl.parse(ok)))) == 1000
    with pytest.raises(stl.SpecError) as err:
        stl.parse(ok + " | !B")
    assert err.value.position == len(ok) + 4 and "more than 1000 atoms" in str(err.value)
