"""Starting, spinning and ending a node (`run_node`: init, spin, a clean shutdown on Ctrl-C at any
moment), the last line of defence of a callback (`LastLine`), where a node's topics live
(`robot_scope`, `reference_qos`), and the package's node base class (`NodeWithoutPublisherEvents`)."""
from __future__ import annotations

import faulthandler
import functools
import io
import signal
import sys
import traceback

import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from .interrupts import sigint_held, take_held_sigint
from .naming import DEFAULT_ROBOT_NAME, DEFAULT_WORLD_FRAME
from .params import Spec, usage

RCLError = _rclpy.RCLError

_NAMING = "the node's topics and frames are created at start-up"


def naming_parameters(topics: str, frame: str) -> dict:
    """The `robot_name` and `world_frame` parameters every node has (read at start-up):
    `topics` and `frame` say what they name in this node."""
    return {"robot_name": Spec(DEFAULT_ROBOT_NAME, f"{topics} (relative; in a namespace with the default: "
                                                   "the namespace's own)", read_only=_NAMING),
            "world_frame": Spec(DEFAULT_WORLD_FRAME, frame, read_only=_NAMING)}


def reference_qos(depth: int = 1):
    """<name>/reference_trajectory: reliable and TRANSIENT_LOCAL (latched), so an MPC started
    after the planner published (or settled) still gets the last plan. A publisher of references
    must offer TRANSIENT_LOCAL too: the MPC's subscription requests it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NodeWithoutPublisherEvents(Node):
    """A Node whose publishers get no QoS event handlers unless given some (its own
    /parameter_events publisher included). rclpy gives every publisher two by default, a warning
    for a subscription of incompatible QoS and one for an incompatible type. Each is a waitable
    that every executor puts into every wait set it builds, and a wait set is built several
    times per lockstep tick: in stl-mission they were half of the ~108 entities waited on. The
    subscription on the other side of a mismatch still warns (subscriptions keep rclpy's
    defaults), so the mismatch is not silent."""

    def create_publisher(self, msg_type, topic, qos_profile, *, event_callbacks=None, **kwargs):
        if event_callbacks is None:
            event_callbacks = PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(msg_type, topic, qos_profile, event_callbacks=event_callbacks, **kwargs)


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


def run_node(node_class, args=None) -> None:
    """Spin one node until Ctrl-C or shutdown; a bad configuration is one line on stderr, exit 2.
    `--help`/`-h` (before any --ros-args) prints the usage and the parameters and exits 0
    without starting ROS.

    SIGINT is this function's alone: rclpy is initialised with its SIGTERM handler only, and
    Python's SIGINT handler just notes the interrupt, which ends the spin loop at its next turn
    (`spin_once` waits at most SPIN_TIMEOUT_S). A KeyboardInterrupt raised wherever the signal
    landed left rclpy objects half made (an Executor, a Task, a guard condition), whose __del__
    printed AttributeError tracebacks at exit (seen after Ctrl-C in `ros2 run` and `ros2
    launch`), or came out of spin() as rclpy's RuntimeError while a message was converted; and
    rclpy's own SIGINT handler shut the context down under a constructor that was still making
    entities. Now a node is made, spun and ended whole; a second SIGINT is noted and ignored.

    Run from the package's executables, SIGINT is held (ros_common.interrupts): no handler runs,
    and the spin loop takes the pending signal at its next turn, so no solver can swallow it."""
    argv = sys.argv if args is None else args
    if wants_help(argv):
        specs = getattr(sys.modules[node_class.__module__], "PARAMETERS", {})
        print(usage(node_class, specs))
        raise SystemExit(0)
    interrupted = []

    def on_sigint(signum, frame):
        interrupted.append(signum)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        _run_node(node_class, args, interrupted)
    finally:
        # a node run from its console script (args None) that was interrupted is ending: a
        # further SIGINT (Ctrl-C again, or ros2 launch's own SIGINT after the group's) must not
        # kill the interpreter on its way out with the default disposition (exit -2)
        ending = args is None and interrupted
        signal.signal(signal.SIGINT, signal.SIG_IGN if ending else previous)


SPIN_TIMEOUT_S = 0.1    # the longest a noted Ctrl-C waits for the spin loop to see it
# a node still ending after this long prints every thread's stack on stderr (and goes on ending):
# below the 5 s after which ros2 launch escalates to SIGTERM, so a teardown hung in the middleware
# says where before it is killed
TEARDOWN_REPORT_S = 3.0


def stderr_is_a_file() -> bool:
    """Whether sys.stderr has a file descriptor, as faulthandler needs (not a notebook's stream,
    nor pytest's capsys)."""
    try:
        sys.stderr.fileno()
    except (AttributeError, ValueError, io.UnsupportedOperation):
        return False
    return True


def _stderr_fd() -> int:
    """stderr's file descriptor for faulthandler, which writes below Python (2 where sys.stderr
    is not a file)."""
    return sys.stderr.fileno() if stderr_is_a_file() else 2


def _run_node(node_class, args, interrupted: list) -> None:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGTERM)
    try:
        node = node_class()
    except ValueError as err:           # MissionError, ParameterError and other configuration errors
        print(f"{node_class.__name__}: {err}", file=sys.stderr)
        shutdown()
        raise SystemExit(2) from None
    except KeyboardInterrupt:           # not from this SIGINT handler (it raises nothing)
        shutdown()
        return
    held = sigint_held()

    def interrupt_noted() -> bool:
        if held and take_held_sigint():
            interrupted.append(signal.SIGINT)
        return bool(interrupted)

    executor = SingleThreadedExecutor()
    try:
        executor.add_node(node)
        while not interrupt_noted() and executor.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ExternalShutdownException:   # SIGTERM (rclpy's handler), or shut down from elsewhere
        pass
    except RCLError:
        # rclpy's SIGTERM handler shuts the context down from its own thread: between the loop's
        # check and the wait, spin_once then fails to make its timeout timer ("the given
        # context is not valid"), which exited 1 with a traceback
        if executor.context.ok():
            raise
    finally:
        faulthandler.dump_traceback_later(TEARDOWN_REPORT_S, file=_stderr_fd())
        try:
            executor.shutdown(timeout_sec=0.0)
            node.destroy_node()
            shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
