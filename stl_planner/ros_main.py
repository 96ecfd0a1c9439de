"""What every node of the package shares: `main()` (init, spin, shut down cleanly), typed
parameters declared with descriptors, and the last line of defence of a callback."""
from __future__ import annotations

import functools
import math
import signal
import sys
import traceback
from dataclasses import dataclass

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

RCLError = _rclpy.RCLError
from rclpy.parameter import Parameter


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


def _type_name(value) -> str:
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
    for x in numbers:
        if spec.positive and not x > 0:
            raise ParameterError(f"parameter {name}: must be > 0, got {value!r}")
        if spec.low is not None and x < spec.low:
            unset = "" if spec.unset is None else f" (or {spec.unset!r}: not set)"
            raise ParameterError(f"parameter {name}: must be >= {spec.low:g}{unset}, got {value!r}")
    return out


def _is_double(default) -> bool:
    return (isinstance(default, float)
            or (isinstance(default, (list, tuple)) and all(isinstance(v, float) for v in default)))


def declare(node, specs: dict) -> dict:
    """Declare `specs` (name -> Spec) with descriptors and return their values, coerced and
    checked. Doubles and double lists are declared with dynamic typing so that `-p k:=50` is
    taken as 50.0 (and then stored as a double); every other wrong type is a ParameterError
    naming the parameter, never an rclpy traceback."""
    values = {}
    for name, spec in specs.items():
        dynamic = _is_double(spec.default)
        descriptor = ParameterDescriptor(description=spec.description, dynamic_typing=dynamic)
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        try:
            param = node.declare_parameter(name, default, descriptor)
        except ParameterException as err:
            raise ParameterError(f"parameter {name}: expected {_type_name(spec.default)} "
                                 f"({str(err).split(':')[0]})") from None
        value = coerce(name, param.value, spec)
        if dynamic and (type(param.value) is not float if isinstance(spec.default, float)
                        else any(type(v) is not float for v in param.value)):
            node.set_parameters([Parameter(name, value=value)])    # stored as the double it is
        values[name] = value
    return values


def check_set(specs: dict, params, runtime: frozenset = frozenset()) -> SetParametersResult:
    """The answer to a parameter update: the types and ranges of `specs`, and only the names in
    `runtime` may change after start-up."""
    for param in params:
        if param.name not in specs:
            continue
        try:
            coerce(param.name, param.value, specs[param.name])
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        if param.name not in runtime:
            return SetParametersResult(successful=False, reason=f"{param.name} is read at start-up only")
    return SetParametersResult(successful=True)


DEFAULT_ROBOT_NAME = "cf1"


def reference_qos(depth: int = 1):
    """<name>/reference_trajectory: reliable and TRANSIENT_LOCAL (latched), so an MPC started
    after the planner published (or settled) still gets the last plan. A publisher of references
    must offer TRANSIENT_LOCAL too: the MPC's subscription requests it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def robot_scope(node, robot_name: str) -> tuple[str, str]:
    """(the vehicle's name, the prefix of its topics), relative to the node's namespace.

    In the root namespace the topics are `<robot_name>/...` (the default cf1: /cf1/pose, as
    always). In another namespace with robot_name at its default the topics are the namespace's
    own (`__ns:=/cf2`: /cf2/pose) and the vehicle is named after the namespace's last part (cf2:
    odometry child_frame_id, diagnostics names); a robot_name set to anything else is a
    sub-namespace there (`__ns:=/swarm -p robot_name:=cf3`: /swarm/cf3/pose). The names stay
    relative, so `-r pose:=...` style remapping applies; /clock and /diagnostics are absolute."""
    namespace = node.get_namespace()
    if namespace != "/" and robot_name == DEFAULT_ROBOT_NAME:
        return namespace.rstrip("/").rsplit("/", 1)[-1], ""
    return robot_name, f"{robot_name}/"


class LastLine:
    """A node's last line of defence around its callbacks: an unexpected exception is logged
    with its traceback once (later ones as one throttled line) and counted, instead of taking
    the node down. Input errors are rejected where they arrive; this is for bugs. A callback
    that fails once the node's context is shut down (Ctrl-C while it ran) ends quietly."""

    def __init__(self, node, report=None):
        self.node = node
        self.report = report          # report(reason): e.g. a diagnostics ERROR, for every error
        self.count = 0
        self.last = ""
        self._logged: set = set()

    def wrap(self, name: str, on_error=None):
        def decorate(fn):
            @functools.wraps(fn)
            def guarded(*args, **kwargs):
                try:
                    return fn(*args, **kwargs)
                except Exception as err:        # last line of defence: see the class docstring
                    if not self.node.context.ok():
                        # shutting down (Ctrl-C inside a solve): the callback's publish failed on
                        # the closed context; that ends the node, it is no bug to log or publish
                        return on_error("shutting down") if on_error is not None else None
                    self.count += 1
                    self.last = f"{name}: {type(err).__name__}: {err}".splitlines()[0]
                    log = self.node.get_logger()
                    if name not in self._logged:
                        self._logged.add(name)
                        log.error(f"internal error in {name} (the node goes on; traceback logged "
                                  f"once):\n{traceback.format_exc()}")
                    else:
                        log.error(f"internal error in {name} ({self.count} so far): {self.last}",
                                  throttle_duration_sec=5.0)
                    if self.report is not None:
                        self.report(self.last)
                    return on_error(self.last) if on_error is not None else None
            return guarded
        return decorate


def shutdown(context=None) -> None:
    """rclpy.try_shutdown(), tolerating rclpy's own SIGINT handler shutting the context down
    between try_shutdown's check and its call (seen: Ctrl-C right after a node started made the
    process exit 1 with 'rcl_shutdown already called')."""
    try:
        rclpy.try_shutdown(context=context)
    except RCLError as err:
        if "already called" not in str(err):
            raise


def wants_help(argv) -> bool:
    """--help or -h among the program's own arguments (those before --ros-args)."""
    own = list(argv[1:])
    if "--ros-args" in own:
        own = own[:own.index("--ros-args")]
    return "--help" in own or "-h" in own


def usage(node_class, specs: dict) -> str:
    """The node's parameters, their defaults and what they mean (its PARAMETERS)."""
    doc = (sys.modules[node_class.__module__].__doc__ or "").strip().splitlines()
    prog = doc[0].split(":")[0] if doc and ":" in doc[0] else node_class.__name__
    lines = [f"usage: ros2 run stl_planner {prog} [-h] [--ros-args [-p NAME:=VALUE] "
             f"[--params-file FILE] [-r __ns:=/NS] ...]", ""]
    if doc:
        lines += [doc[0], ""]
    lines.append("parameters (name, type, default: description):")
    width = max(map(len, specs), default=0)
    for name, spec in specs.items():
        lines.append(f"  {name:<{width}}  {_type_name(spec.default).split()[-1]}, "
                     f"{spec.default!r}: {spec.description}")
    return "\n".join(lines)


def run_node(node_class, args=None) -> None:
    """Spin one node until Ctrl-C or shutdown; a bad configuration is one line on stderr, exit 2.
    `--help`/`-h` (before any --ros-args) prints the usage and the parameters and exits 0
    without starting ROS.

    A Ctrl-C that lands while rclpy converts a received message into a Python object comes out
    of spin() as rclpy's RuntimeError ("Unable to convert call argument ...") instead of
    KeyboardInterrupt; it is an interrupt all the same (the SIGINT was seen), and ends the node
    like one. A RuntimeError without a SIGINT is raised."""
    argv = sys.argv if args is None else args
    if wants_help(argv):
        specs = getattr(sys.modules[node_class.__module__], "PARAMETERS", {})
        print(usage(node_class, specs))
        raise SystemExit(0)
    interrupted = []

    def on_sigint(signum, frame):      # Python's handler, which rclpy's own handler chains to
        interrupted.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)   # before rclpy.init: it chains to this
    try:
        _run_node(node_class, args, interrupted)
    finally:
        signal.signal(signal.SIGINT, previous)


def _run_node(node_class, args, interrupted: list) -> None:
    rclpy.init(args=args)
    try:
        node = node_class()
    except ValueError as err:           # MissionError, ParameterError and other configuration errors
        print(f"{node_class.__name__}: {err}", file=sys.stderr)
        shutdown()
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        shutdown()
        return
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if not interrupted:
            raise
    finally:
        try:
            node.destroy_node()
            shutdown()
        except KeyboardInterrupt:       # a second Ctrl-C while shutting down: it is ending already
            pass
