"""Mission files: named box regions, an STL formula over them, the workspace and dynamic limits.

Schema (see README "Mission files"); every error names the file and the field, and formula
errors also the character position.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import spec as stl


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
    planner: dict = field(default_factory=dict)   # optional hints: N, gamma, k
    source: str = "<string>"

    @property
    def dim(self) -> int:
        return len(self.start)

    def region(self, name: str) -> Box:
        return self.regions[name]

    def to_dict(self) -> dict:
        return {
            "name": self.name, "horizon": self.horizon, "start": self.start.tolist(),
            "workspace": self.workspace.to_dict(),
            "limits": {"velocity": self.limits.velocity, "acceleration": self.limits.acceleration},
            "regions": {k: v.to_dict() for k, v in self.regions.items()},
            "spec": self.spec_text, **({"planner": dict(self.planner)} if self.planner else {}),
        }


def _vector(source, name, value, dim=None) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or not value:
        raise MissionError(source, name, f"expected a list of numbers, got {value!r}")
    try:
        vec = np.array([float(v) for v in value], dtype=float)
    except (TypeError, ValueError):
        raise MissionError(source, name, f"expected a list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(vec)):
        raise MissionError(source, name, f"numbers must be finite, got {value!r}")
    if dim is None and len(vec) not in (2, 3):
        raise MissionError(source, name, f"expected 2 or 3 numbers, got {len(vec)}")
    if dim is not None and len(vec) != dim:
        raise MissionError(source, name, f"wrong dimension: expected {dim} numbers like 'start', "
                                         f"got {len(vec)}")
    return vec


def _box(source, name, value, dim) -> Box:
    if not isinstance(value, dict) or set(value) != {"min", "max"}:
        raise MissionError(source, name, f"expected {{min: [...], max: [...]}}, got {value!r}")
    lo = _vector(source, f"{name}.min", value["min"], dim)
    hi = _vector(source, f"{name}.max", value["max"], dim)
    if np.any(hi <= lo):
        raise MissionError(source, name, f"empty box: every max must exceed its min "
                                         f"(min {lo.tolist()}, max {hi.tolist()})")
    return Box(lo, hi)


def _positive(source, name, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise MissionError(source, name, f"expected a positive number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise MissionError(source, name, f"expected a positive number, got {value!r}")
    return x


_REQUIRED = ("name", "horizon", "start", "workspace", "limits", "regions", "spec")
_OPTIONAL = ("planner",)


def mission_from_dict(data, source: str = "<string>") -> Mission:
    if not isinstance(data, dict):
        raise MissionError(source, "(top level)", "expected a mapping with fields " + ", ".join(_REQUIRED))
    for key in _REQUIRED:
        if key not in data:
            raise MissionError(source, key, "missing required field")
    unknown = sorted(set(data) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise MissionError(source, unknown[0], "unknown field (allowed: "
                           + ", ".join(_REQUIRED + _OPTIONAL) + ")")
    name = str(data["name"])
    horizon = _positive(source, "horizon", data["horizon"])
    start = _vector(source, "start", data["start"])
    dim = len(start)
    workspace = _box(source, "workspace", data["workspace"], dim)
    if not np.all((start >= workspace.lo) & (start <= workspace.hi)):
        raise MissionError(source, "start", f"{start.tolist()} is outside the workspace")
    lim = data["limits"]
    if not isinstance(lim, dict) or set(lim) != {"velocity", "acceleration"}:
        raise MissionError(source, "limits", f"expected {{velocity: v, acceleration: a}}, got {lim!r}")
    limits = Limits(_positive(source, "limits.velocity", lim["velocity"]),
                    _positive(source, "limits.acceleration", lim["acceleration"]))
    raw_regions = data["regions"]
    if not isinstance(raw_regions, dict) or not raw_regions:
        raise MissionError(source, "regions", "expected a non-empty mapping of name: {min, max}")
    regions = {}
    for rname, rbox in raw_regions.items():
        rname = str(rname)
        if not rname.isidentifier():
            raise MissionError(source, f"regions.{rname}", "region names must be identifiers")
        box = _box(source, f"regions.{rname}", rbox, dim)
        if not workspace.contains(box):
            raise MissionError(source, f"regions.{rname}",
                               f"box {box.to_dict()} is outside the workspace {workspace.to_dict()}")
        regions[rname] = box
    text = data["spec"]
    if not isinstance(text, str):
        raise MissionError(source, "spec", f"expected the formula as a string, got {text!r}")
    try:
        formula = stl.parse(text)
        for at in stl.atoms(formula):
            if at.region not in regions:
                raise stl.SpecError(f"unknown region {at.region!r} (regions: {', '.join(regions)})",
                                    at.pos, text)
        fragment = stl.normalize(formula, text)
    except stl.SpecError as err:
        raise MissionError(source, "spec", str(err)) from None
    bound = stl.time_bound(formula)
    if bound > horizon + 1e-9:
        raise MissionError(source, "spec", f"the formula needs {bound:g} s (Definition 2.1.2) but "
                                           f"the horizon is {horizon:g} s")
    planner = data.get("planner") or {}
    if not isinstance(planner, dict) or set(planner) - {"N", "gamma", "k"}:
        raise MissionError(source, "planner", "optional hints are a mapping of N, gamma, k")
    return Mission(name, horizon, start, workspace, limits, regions, text, formula, fragment,
                   dict(planner), source)


def load_mission(path) -> Mission:
    """Read and validate a mission YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise MissionError(str(path), "(file)", f"cannot read: {err.strerror or err}") from None
    return mission_from_yaml(text, str(path))


def mission_from_yaml(text: str, source: str = "<string>") -> Mission:
    try:
        data = yaml.safe_load(text)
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
