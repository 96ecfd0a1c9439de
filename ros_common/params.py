"""Typed node parameters: a node's `PARAMETERS = {name: Spec(...)}` is the one place of their
defaults, meaning, ranges and whether they may change while the node runs.

`declare` declares them with a ParameterDescriptor that `ros2 param describe` shows: the
description, a FloatingPointRange/IntegerRange where the Spec has bounds, the other constraints
in words (`additional_constraints`), and `read_only` for a parameter the node reads at start-up
only (a Spec with `read_only="why"`: rclpy then refuses `ros2 param set`, and the why is in
the description). `check_set` answers a live update: types and ranges as at start-up.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

INT64_MAX = 2 ** 63 - 1


class ParameterError(ValueError):
    """A parameter of the wrong type or out of range: one line naming it."""


@dataclass(frozen=True)
class Spec:
    """A node parameter: its default (which fixes its type), what it means, and its range."""
    default: object
    description: str = ""
    low: float | None = None          # inclusive lower bound (numbers, every list element)
    positive: bool = False            # > 0
    choices: tuple = ()
    unset: object = None              # a value meaning "not set" (e.g. 0: the mission's hint), exempt from the range
    high: float | None = None         # inclusive upper bound
    read_only: str = ""               # why it is read at start-up only; "": it takes effect when set


def type_name(value) -> str:
    if isinstance(value, bool):
        return "a bool"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a double"
    if isinstance(value, str):
        return "a string"
    return "a list"


def _number(name: str, value, integer: bool):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"parameter {name}: expected {'an integer' if integer else 'a number'}, "
                             f"got {value!r}")
    if integer:
        if not isinstance(value, int):
            raise ParameterError(f"parameter {name}: expected an integer, got {value!r}")
        return value
    x = float(value)
    if isinstance(value, int) and int(x) != value:
        raise ParameterError(f"parameter {name}: {value} is not exactly representable as a double")
    if not math.isfinite(x):
        raise ParameterError(f"parameter {name}: expected a finite number, got {value!r}")
    return x


def coerce(name: str, value, spec: Spec):
    """`value` as the type of `spec.default` (an integer where a double is wanted is taken when
    lossless, as are integer lists for double lists), checked against the range; ParameterError
    otherwise."""
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(value, bool):
            raise ParameterError(f"parameter {name}: expected true or false, got {value!r}")
        out = value
    elif isinstance(d, (int, float)):
        out = _number(name, value, isinstance(d, int))
    elif isinstance(d, str):
        if not isinstance(value, str):
            raise ParameterError(f"parameter {name}: expected a string, got {value!r}")
        out = value
    else:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise ParameterError(f"parameter {name}: expected a list of {len(d)} numbers, got {value!r}")
        out = [_number(f"{name}[{i}]", v, False) for i, v in enumerate(value)]
        if len(out) != len(d):
            raise ParameterError(f"parameter {name}: expected {len(d)} numbers, got {len(out)}")
    if spec.choices and out not in spec.choices:
        raise ParameterError(f"parameter {name}: expected one of {', '.join(map(str, spec.choices))}, "
                             f"got {out!r}")
    if isinstance(out, list):
        numbers = out
    elif isinstance(out, (int, float)) and not isinstance(out, bool):
        numbers = [out]
    else:
        numbers = []
    if spec.unset is not None and out == spec.unset:
        numbers = []
    unset = "" if spec.unset is None else f" (or {spec.unset!r}: not set)"
    for x in numbers:
        if spec.positive and not x > 0:
            raise ParameterError(f"parameter {name}: must be > 0, got {value!r}")
        if spec.low is not None and x < spec.low:
            raise ParameterError(f"parameter {name}: must be >= {spec.low:g}{unset}, got {value!r}")
        if spec.high is not None and x > spec.high:
            raise ParameterError(f"parameter {name}: must be <= {spec.high:g}{unset}, got {value!r}")
    return out


def _is_double(default) -> bool:
    return (isinstance(default, float)
            or (isinstance(default, (list, tuple)) and all(isinstance(v, float) for v in default)))


def _is_integer(default) -> bool:
    return isinstance(default, int) and not isinstance(default, bool)


def constraints(spec: Spec) -> str:
    """The Spec's constraints in words (`ros2 param describe`: "Constraints: ...")."""
    words = []
    each = " (each element)" if isinstance(spec.default, (list, tuple)) else ""
    if spec.choices:
        words.append("one of " + ", ".join(repr(c) if c == "" else str(c) for c in spec.choices))
    if spec.positive:
        words.append(f"> 0{each}")
    if spec.low is not None:
        words.append(f">= {spec.low:g}{each}")
    if spec.high is not None:
        words.append(f"<= {spec.high:g}{each}")
    if spec.unset is not None and words:
        words[-1] += f", or {spec.unset!r}: not set"
    return "; ".join(words)


def description(spec: Spec) -> str:
    """What `ros2 param describe` says the parameter means, and when it takes effect."""
    when = (f"Read-only: {spec.read_only}" if spec.read_only
            else "Takes effect when set (ros2 param set).")
    return f"{spec.description}. {when}" if spec.description else when


def descriptor(spec: Spec, dynamic_typing: bool = False) -> ParameterDescriptor:
    """The ParameterDescriptor of a Spec: description, range, constraints, read_only.

    rclpy enforces the range on a double (FloatingPointRange, inclusive; "> 0" is shown from 0
    and refused by check_set) and an integer (IntegerRange); on a double list it is shown only,
    and check_set checks every element."""
    d = ParameterDescriptor(description=description(spec), read_only=bool(spec.read_only),
                            additional_constraints=constraints(spec), dynamic_typing=dynamic_typing)
    lows = [x for x in (spec.low, 0.0 if spec.positive else None) if x is not None]
    if lows or spec.high is not None:
        low = max(lows) if lows else None
        if low is not None and isinstance(spec.unset, (int, float)) and not isinstance(spec.unset, bool):
            low = min(low, spec.unset)            # the "not set" value passes the range
        high = spec.high
        if high is not None and isinstance(spec.unset, (int, float)) and not isinstance(spec.unset, bool):
            high = max(high, spec.unset)
        if _is_integer(spec.default):
            d.integer_range = [IntegerRange(from_value=int(low) if low is not None else -INT64_MAX - 1,
                                            to_value=int(high) if high is not None else INT64_MAX, step=1)]
        elif _is_double(spec.default):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(low) if low is not None else -math.inf,
                to_value=float(high) if high is not None else math.inf, step=0.0)]
    return d


def declare(node, specs: dict) -> dict:
    """Declare `specs` (name -> Spec) with their descriptors and return their values, coerced
    and checked. Doubles and double lists are declared with dynamic typing so that `-p k:=50`
    is taken as 50.0 (and then stored as a double); every other wrong type is a ParameterError
    naming the parameter, never an rclpy traceback.

    Each parameter is declared twice: first without range or read_only, to read the value the
    node was given (`-p`, a parameter file, parameter_overrides) and check it here with the
    message of `coerce`; then, undeclared, with its full descriptor and the checked value."""
    values = {}
    for name, spec in specs.items():
        dynamic = _is_double(spec.default)
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        probe = ParameterDescriptor(description=spec.description, dynamic_typing=dynamic)
        try:
            param = node.declare_parameter(name, default, probe)
        except ParameterException as err:
            raise ParameterError(f"parameter {name}: expected {type_name(spec.default)} "
                                 f"({str(err).split(':')[0]})") from None
        value = coerce(name, param.value, spec)
        node.undeclare_parameter(name)
        node.declare_parameter(name, value, descriptor(spec, dynamic), ignore_override=True)
        values[name] = value
    node.add_pre_set_parameters_callback(lambda params: as_declared(specs, params))
    return values


def as_declared(specs: dict, params) -> list:
    """A live update with its doubles as doubles (`ros2 param set /mpc_node q_position 20` sends
    an integer: it is stored, and `ros2 param get` shows it, as 20.0). A value that does not
    coerce is passed on unchanged, for check_set to refuse with the reason."""
    out = []
    for param in params:
        spec = specs.get(param.name)
        if spec is not None and _is_double(spec.default) and param.type_ in (
                Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
            try:
                param = Parameter(param.name, value=coerce(param.name, param.value, spec))
            except ParameterError:
                pass
        out.append(param)
    return out


def check_set(specs: dict, params) -> SetParametersResult:
    """The answer to a parameter update: the types and ranges of `specs`; a read-only one is
    refused with its reason (rclpy refuses it first, from the descriptor; this is the same
    answer for a caller that bypasses it)."""
    for param in params:
        spec = specs.get(param.name)
        if spec is None:
            continue
        if spec.read_only:
            return SetParametersResult(successful=False,
                                       reason=f"{param.name} is read-only: {spec.read_only}")
        try:
            coerce(param.name, param.value, spec)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
    return SetParametersResult(successful=True)


def changed(specs: dict, params, values: dict) -> dict:
    """The live parameters among `params` (already accepted by check_set), coerced, that differ
    from `values`; `values` is updated with them."""
    out = {}
    for param in params:
        spec = specs.get(param.name)
        if spec is None or spec.read_only:
            continue
        value = coerce(param.name, param.value, spec)
        if values.get(param.name) != value:
            out[param.name] = values[param.name] = value
    return out


def usage(node_class, specs: dict) -> str:
    """The node's parameters, their defaults and what they mean (its PARAMETERS)."""
    doc = (sys.modules[node_class.__module__].__doc__ or "").strip().splitlines()
    prog = doc[0].split(":")[0] if doc and ":" in doc[0] else node_class.__name__
    lines = [f"usage: ros2 run stl_planner {prog} [-h] [--ros-args [-p NAME:=VALUE] "
             f"[--params-file FILE] [-r __ns:=/NS] ...]", ""]
    if doc:
        lines += [doc[0], ""]
    lines.append("parameters (name, type, default: description; * read at start-up only; "
                 "ros2 param describe tells more):")
    width = max(map(len, specs), default=0)
    for name, spec in specs.items():
        star = "*" if spec.read_only else " "
        limits = constraints(spec)
        lines.append(f"  {name:<{width}} {star} {type_name(spec.default).split()[-1]}, "
                     f"{spec.default!r}: {spec.description}" + (f" [{limits}]" if limits else ""))
    return "\n".join(lines)
