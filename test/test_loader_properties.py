"""Property tests of the loader (issue 10): random formulas and random mission documents, from
noise to near-valid documents with one field mutated. Every outcome is a formula / Mission or
one SpecError / MissionError with a one-line head, never another exception.

Deterministic (derandomize: the same examples on every run and in CI) and bounded
(max_examples), a few seconds in all."""
import copy
import math

import yaml

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stl_planner import spec as stl
from stl_planner.mission import Mission, MissionError, mission_from_dict, mission_from_yaml

FAST = settings(derandomize=True, max_examples=300, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

GOOD = {
    "name": "timed_delivery", "horizon": 40.0, "start": [0.1, 0.1],
    "workspace": {"min": [0, 0], "max": [3, 3]},
    "limits": {"velocity": 0.5, "acceleration": 0.25},
    "regions": {"O": {"min": [1.1, 1.1], "max": [1.9, 1.9]}, "D1": {"min": [2.2, 0.4], "max": [2.8, 1.0]},
                "D2": {"min": [0.4, 2.2], "max": [1.0, 2.8]}, "B": {"min": [0.2, 0.2], "max": [0.8, 0.8]}},
    "spec": "F[0,20] D1 & F[0,20] D2 & F[20,40] B & G[0,40] !O",
    "planner": {"N": 8, "k": 50, "gamma": 3.0, "timing": "free"},
}

# ---------------------------------------------------------------------------- strategies
TOKENS = ["F", "G", "U", "[", "]", ",", "(", ")", "!", "&", "|", "A", "B", "O", "D1", "0", "1", "2.5",
          "-1", "1e3", "1e400", "nan", "inf", "F[0,5]", "G[0,10]", "U[0,3]", "F[5,2]", " ", "\t", "ß", "$"]
spec_texts = st.one_of(
    st.lists(st.sampled_from(TOKENS), max_size=40).map(" ".join),
    st.lists(st.sampled_from(TOKENS), max_size=40).map("".join),
    st.text(max_size=60),
    st.integers(0, 300).map(lambda n: "(" * n + "A" + ")" * n),
    st.integers(0, 300).map(lambda n: "F[0,1] " * n + "A"),
)
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10 ** 6, 10 ** 6), st.integers().map(lambda n: n * 10 ** 400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["1e6", "nan", "-inf", "0.5", "abc", "free", "centripetal", "A", "Zielß", "F[0,1] A"]))
documents = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.one_of(st.sampled_from(list(GOOD) + ["min", "max", "N", "k",
                                                                                    "gamma", "timing"]),
                                                      st.text(max_size=6), st.integers(-3, 3)),
                                            inner, max_size=6)),
    max_leaves=25)


def _paths(doc, prefix=()):
    """Every path to a value in a nested dict/list document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


GOOD_PATHS = [p for p in _paths(GOOD) if p]


@st.composite
def near_valid(draw):
    """GOOD with one field replaced, deleted, or one key added."""
    doc = copy.deepcopy(GOOD)
    path = draw(st.sampled_from(GOOD_PATHS))
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
    if action == "replace":
        parent[path[-1]] = draw(documents)
    elif action == "delete":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[draw(st.one_of(st.text(max_size=6), st.integers()))] = draw(documents)
    else:
        parent.append(draw(documents))
    return doc


def _clear(err: Exception):
    head = str(err).splitlines()[0]
    assert head and len(head) < 400, head


# ---------------------------------------------------------------------------- properties
@FAST
@given(spec_texts)
def test_random_formulas_parse_or_give_one_spec_error(text):
    try:
        phi = stl.parse(text)
    except stl.SpecError as err:
        _clear(err)
        return
    stl.time_bound(phi)
    try:
        stl.normalize(phi, text)
    except stl.SpecError as err:
        _clear(err)


@FAST
@given(documents)
def test_random_documents_load_or_give_one_mission_error(doc):
    try:
        m = mission_from_dict(doc, "random.yaml")
    except MissionError as err:
        _clear(err)
        return
    assert isinstance(m, Mission)


@FAST
@given(near_valid())
def test_near_valid_documents_load_or_give_one_mission_error(doc):
    try:
        m = mission_from_dict(doc, "mutated.yaml")
    except MissionError as err:
        _clear(err)
        assert str(err).startswith("mutated.yaml: ")
        return
    assert isinstance(m, Mission) and math.isfinite(m.horizon)
    again = mission_from_dict(m.to_dict(), "again.yaml")        # what loaded writes back and loads again
    assert again.spec_text == m.spec_text and again.planner == m.planner


@FAST
@given(st.one_of(near_valid(), documents))
def test_random_yaml_text_loads_or_gives_one_mission_error(doc):
    try:
        text = yaml.safe_dump(doc, allow_unicode=True)
    except yaml.YAMLError:
        return
    try:
        m = mission_from_yaml(text, "doc.yaml")
    except MissionError as err:
        _clear(err)
        return
    assert isinstance(m, Mission)


@FAST
@given(st.text(max_size=200))
def test_any_text_loads_or_gives_one_mission_error(text):
    try:
        mission_from_yaml(text, "text.yaml")
    except MissionError as err:
        _clear(err)
