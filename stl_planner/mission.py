"""Mission files: named box regions, an STL formula over them, the workspace and dynamic limits.

Schema (see README "Mission files"); every error names the file and the field, and formula
errors also the character position.

Stated limits (each refused with a MissionError saying so): a horizon of at most
`MAX_HORIZON_S` (the exact monitor samples the formula's time bound every 0.01 s), at most
`MAX_MISSION_ATOMS` atoms in the formula (the planner's NLP grows with it: ~0.7 s to build at
10 atoms, ~22 s at 40, ~60 s at 100), the spec parser's nesting and size limits, region names
the formula can use (`spec.NAME_PATTERN`), no duplicate keys anywhere in the YAML document (YAML
itself would keep the last one silently), UTF-8 files.
"""
from __future__ import annotations

import math
import numbers
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import spec as stl


MAX_HORIZON_S = 3600.0
MAX_MISSION_ATOMS = 100
# planner hints (`planner:`): the ranges PlannerOptions accepts (planner.N_MIN_USER, N_MAX;
# timing.TIMINGS; test_mission checks they agree), kept here so loading a mission needs no CasADi
HINT_N_MIN, HINT_N_MAX = 2, 40
HINT_TIMINGS = ("free", "centripetal", "hermite")
HINTS = ("N", "gamma", "k", "timing")
_NAME = re.compile(stl.NAME_PATTERN)


class MissionError(ValueError):
    """A mission that cannot be used: `source` (file or '<string>'), `field`, reason."""

    def __init__(self, source: str, field_name: str, message: str):
        self.source, self.field, self.message = source, field_name, message
        super().__init__(f"{source}: {field_name}: {message}")


@dataclass(frozen=True)
class Box:
    lo: np.ndarray
    hi: np.ndarray

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    @property
    def dim(self) -> int:
        return len(self.lo)

    def contains(self, other: "Box", tol: float = 1e-9) -> bool:
        return bool(np.all(other.lo >= self.lo - tol) and np.all(other.hi <= self.hi + tol))

    def to_dict(self) -> dict:
        return {"min": self.lo.tolist(), "max": self.hi.tolist()}


@dataclass(frozen=True)
class Limits:
    velocity: float
    acceleration: float


@dataclass(frozen=True)
class Mission:
    name: str
    horizon: float
    start: np.ndarray
    workspace: Box
    limits: Limits
    regions: dict
    spec_text: str
    formula: stl.Formula
    fragment: stl.Fragment
    planner: dict = field(default_factory=dict)   # optional hints: N, gamma, k, timing
    source: str = "<string>"

    @property
    def dim(self) -> int:
        return len(self.start)

    def region(self, name: str) -> Box:
        return self.regions[name]

    def region_roles(self) -> dict:
        """region -> ('obstacle', None) | ('target', group index: one per part of the formula's
        conjunction) | ('other', None), for colouring the regions (RViz markers, stl-analyze)."""
        roles = {name: ("other", None) for name in self.regions}
        rest, avoid = stl.split_avoidance(self.fragment)
        for task in avoid:
            for at in stl.atoms(task.state):
                roles[at.region] = ("obstacle", None)
        if rest is not None:
            parts = rest.operands("&")
            for g, part in enumerate(parts):
                for at in stl.atoms(part.to_formula()):
                    if not at.negated and roles[at.region][0] == "other":
                        roles[at.region] = ("target", g)
        return roles

    def to_dict(self) -> dict:
        return {
            "name": self.name, "horizon": self.horizon, "start": self.start.tolist(),
            "workspace": self.workspace.to_dict(),
            "limits": {"velocity": self.limits.velocity, "acceleration": self.limits.acceleration},
            "regions": {k: v.to_dict() for k, v in self.regions.items()},
            "spec": self.spec_text, **({"planner": dict(self.planner)} if self.planner else {}),
        }


def _float(value) -> float:
    """A number of a mission file as a float: YAML numbers, and strings YAML 1.1 leaves as text
    (`1e6`); never a bool (YAML's `true` is not 1). TypeError/ValueError/OverflowError if not."""
    if isinstance(value, bool):
        raise TypeError("a bool is not a number")
    return float(value)


def _vector(source, name, value, dim=None) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or not value:
        raise MissionError(source, name, f"expected a list of numbers, got {_short(value)}")
    try:
        vec = np.array([_float(v) for v in value], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise MissionError(source, name, f"expected a list of numbers, got {_short(value)}") from None
    if not np.all(np.isfinite(vec)):
        raise MissionError(source, name, f"numbers must be finite, got {_short(value)}")
    if dim is None and len(vec) not in (2, 3):
        raise MissionError(source, name, f"expected 2 or 3 numbers, got {len(vec)}")
    if dim is not None and len(vec) != dim:
        raise MissionError(source, name, f"wrong dimension: expected {dim} numbers like 'start', "
                                         f"got {len(vec)}")
    return vec


def _box(source, name, value, dim) -> Box:
    if not isinstance(value, dict) or set(value) != {"min", "max"}:
        raise MissionError(source, name, f"expected {{min: [...], max: [...]}}, got {_short(value)}")
    lo = _vector(source, f"{name}.min", value["min"], dim)
    hi = _vector(source, f"{name}.max", value["max"], dim)
    if np.any(hi <= lo):
        raise MissionError(source, name, f"empty box: every max must exceed its min "
                                         f"(min {lo.tolist()}, max {hi.tolist()})")
    return Box(lo, hi)


def _short(value, limit: int = 80) -> str:
    """repr(value), cut to one short line (an error message never prints a whole document)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _positive(source, name, value) -> float:
    try:
        x = _float(value)
    except (TypeError, ValueError, OverflowError):
        raise MissionError(source, name, f"expected a positive number, got {_short(value)}") from None
    if not math.isfinite(x) or x <= 0:
        raise MissionError(source, name, f"expected a positive number, got {_short(value)}")
    return x


def _hints(source, value) -> dict:
    """The optional planner hints, each checked for type and range (see HINTS)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise MissionError(source, "planner", f"optional hints are a mapping of {', '.join(HINTS)}, "
                                              f"got {_short(value)}")
    out = {}
    for key, v in value.items():
        if key not in HINTS:
            raise MissionError(source, "planner", f"unknown hint {_short(key)} (allowed: {', '.join(HINTS)})")
        field_name = f"planner.{key}"
        if key == "N":
            if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Integral)
                                  or not HINT_N_MIN <= v <= HINT_N_MAX):
                raise MissionError(source, field_name, f"expected an integer in [{HINT_N_MIN}, {HINT_N_MAX}] "
                                                       f"(or null: automatic), got {_short(v)}")
            out[key] = None if v is None else int(v)
        elif key == "timing":
            if v not in HINT_TIMINGS:
                raise MissionError(source, field_name, f"expected one of {', '.join(HINT_TIMINGS)}, "
                                                       f"got {_short(v)}")
            out[key] = v
        else:
            if key == "gamma" and v is None:            # the default, from the limits
                out[key] = None
                continue
            try:
                x = _float(v)
            except (TypeError, ValueError, OverflowError):
                x = math.nan
            ok = math.isfinite(x) and (x >= 1 if key == "k" else x > 0)
            if not ok:
                want = "a finite number >= 1" if key == "k" else "a finite number > 0 (or null: the default)"
                raise MissionError(source, field_name, f"expected {want}, got {_short(v)}")
            out[key] = x
    return out


_REQUIRED = ("name", "horizon", "start", "workspace", "limits", "regions", "spec")
_OPTIONAL = ("planner",)


def mission_from_dict(data, source: str = "<string>") -> Mission:
    if not isinstance(data, dict):
        raise MissionError(source, "(top level)", "expected a mapping with fields " + ", ".join(_REQUIRED))
    for key in _REQUIRED:
        if key not in data:
            raise MissionError(source, key, "missing required field")
    unknown = sorted((str(k) for k in set(data) - set(_REQUIRED) - set(_OPTIONAL)))
    if unknown:
        raise MissionError(source, unknown[0][:40], "unknown field (allowed: "
                           + ", ".join(_REQUIRED + _OPTIONAL) + ")")
    if isinstance(data["name"], (dict, list, tuple)) or data["name"] is None:
        raise MissionError(source, "name", f"expected a name, got {_short(data['name'])}")
    name = str(data["name"])
    horizon = _positive(source, "horizon", data["horizon"])
    if horizon > MAX_HORIZON_S:
        raise MissionError(source, "horizon", f"{horizon:g} s is longer than the {MAX_HORIZON_S:g} s limit "
                                              "(the exact monitor samples the formula every 0.01 s)")
    start = _vector(source, "start", data["start"])
    dim = len(start)
    workspace = _box(source, "workspace", data["workspace"], dim)
    if not np.all((start >= workspace.lo) & (start <= workspace.hi)):
        raise MissionError(source, "start", f"{start.tolist()} is outside the workspace")
    lim = data["limits"]
    if not isinstance(lim, dict) or set(lim) != {"velocity", "acceleration"}:
        raise MissionError(source, "limits", f"expected {{velocity: v, acceleration: a}}, got {_short(lim)}")
    limits = Limits(_positive(source, "limits.velocity", lim["velocity"]),
                    _positive(source, "limits.acceleration", lim["acceleration"]))
    raw_regions = data["regions"]
    if not isinstance(raw_regions, dict) or not raw_regions:
        raise MissionError(source, "regions", "expected a non-empty mapping of name: {min, max}")
    regions = {}
    for rname, rbox in raw_regions.items():
        rname = str(rname)
        if not _NAME.fullmatch(rname):
            raise MissionError(source, f"regions.{rname[:40]}",
                               f"region names must match {stl.NAME_PATTERN} (ASCII letters, digits "
                               "and '_', not starting with a digit) to be usable in the formula")
        box = _box(source, f"regions.{rname}", rbox, dim)
        if not workspace.contains(box):
            raise MissionError(source, f"regions.{rname}",
                               f"box {box.to_dict()} is outside the workspace {workspace.to_dict()}")
        regions[rname] = box
    text = data["spec"]
    if not isinstance(text, str):
        raise MissionError(source, "spec", f"expected the formula as a string, got {_short(text)}")
    try:
        formula = stl.parse(text)
        occurrences = list(stl.atoms(formula))
        if len(occurrences) > MAX_MISSION_ATOMS:
            raise stl.SpecError(f"formula too large for the planner: {len(occurrences)} atoms; a mission's "
                                f"formula may have at most {MAX_MISSION_ATOMS}",
                                occurrences[MAX_MISSION_ATOMS].pos, text)
        for at in stl.atoms(formula):
            if at.region not in regions:
                names = ", ".join(list(regions)[:12]) + (f", ... ({len(regions)} in all)" if len(regions) > 12 else "")
                raise stl.SpecError(f"unknown region {_short(at.region, 40)} (regions: {names})",
                                    at.pos, text)
        fragment = stl.normalize(formula, text)
    except stl.SpecError as err:
        raise MissionError(source, "spec", str(err)) from None
    bound = stl.time_bound(formula)
    if bound > horizon + 1e-9:
        raise MissionError(source, "spec", f"the formula needs {bound:g} s (Definition 2.1.2) but "
                                           f"the horizon is {horizon:g} s")
    planner = _hints(source, data.get("planner"))
    return Mission(name, horizon, start, workspace, limits, regions, text, formula, fragment,
                   planner, source)


def read_text(path, name: str | None = None) -> str:
    """The text of a file: UTF-8 (a byte-order mark is dropped); MissionError naming the file
    (`name`, default the path) if it is missing, unreadable or not UTF-8."""
    source = str(path) if name is None else name
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise MissionError(source, "(file)", f"cannot read: {err.strerror or err}") from None
    except ValueError as err:            # e.g. an embedded NUL byte in the name
        raise MissionError(repr(source), "(file)", f"not a usable file name: {err}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise MissionError(source, "(file)", f"not UTF-8 text (byte 0x{data[err.start]:02x} at "
                                             f"offset {err.start})") from None
    return text[1:] if text.startswith("\ufeff") else text


def load_mission(path) -> Mission:
    """Read and validate a mission YAML file."""
    return mission_from_yaml(read_text(path), str(path))


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A key given twice in one mapping of a YAML document."""


class UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a key given twice in one mapping (SafeLoader keeps the last
    one silently); `<<` merge keys are not duplicates, explicit keys override merged ones."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.setdefault(key, key_node)
                except TypeError:                 # unhashable: SafeLoader says so below
                    continue
                if first is not key_node:
                    mark = key_node.start_mark
                    raise DuplicateKeyError(
                        None, None, f"duplicate key {_short(key, 40)} at line {mark.line + 1} (first at line "
                        f"{first.start_mark.line + 1}): YAML would keep only the last one", mark)
        return super().construct_mapping(node, deep)


def mission_from_yaml(text: str, source: str = "<string>") -> Mission:
    try:
        data = yaml.load(text, Loader=UniqueKeyLoader)
    except DuplicateKeyError as err:
        raise MissionError(source, "(yaml)", err.problem) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise MissionError(source, "(yaml)", f"not valid YAML{where}") from None
    return mission_from_dict(data, source)


def config_dir() -> Path:
    """This package's config/: beside the source tree (editable install, checkout), else the
    share/stl_planner/config that setup.py's data_files install under the prefix (pip, colcon).
    Never looked up through the ament index, which `pip install -e` does not create."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "config"]
    if len(here.parents) > 3:   # <prefix>/lib/pythonX.Y/site-packages/stl_planner
        candidates.append(here.parents[3] / "share" / "stl_planner" / "config")
    candidates.append(Path(sys.prefix) / "share" / "stl_planner" / "config")
    for candidate in candidates:
        if (candidate / "missions").is_dir():
            return candidate
    return candidates[0]


def missions_dir() -> Path:
    return config_dir() / "missions"


def resolve_mission(name_or_path) -> Path:
    """A mission file path, or the name of a shipped mission ('timed_delivery')."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    return missions_dir() / f"{name_or_path}.yaml"
