"""Ctrl-C that no solver can swallow.

OSQP (the MPC's QP) and IPOPT (the planner's NLP) swap in their own SIGINT handler while they
iterate and put the process's back when they return. A SIGINT landing in there after the
solver's last look at its flag is taken by the solver's handler and lost: the node never hears
it and runs on (about 1 Ctrl-C in 400 in a tight loop here; 3 of 10 suite runs failed a `ros2
run` Ctrl-C test). Blocking SIGINT only in the main thread around a solve is not enough: the
kernel then hands the signal to any other thread that has it unblocked (numpy's OpenBLAS pool,
started at import; the DDS threads, started by rclpy.init), which runs the solver's handler all
the same.

So the package's executables (the three nodes and stl-mission: stl_planner/executables.py) hold
SIGINT (`hold_sigint`) before they import anything that starts a thread: every thread inherits
the blocked mask, no handler ever runs, and the signal waits in the process's pending set until
a loop takes it between callbacks (`take_held_sigint`: run_node's spin loop; `InterruptFlag`:
stl-mission's flight).
This module imports nothing but `signal` and `time`, so that holding it comes first."""
import signal
import time

EXIT_INTERRUPTED = 130    # 128 + SIGINT: a program a Ctrl-C ended exits with it, as a shell reports it


def hold_sigint() -> None:
    """Block SIGINT in the calling thread and so in every thread it starts from now on."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def sigint_held() -> bool:
    """Whether SIGINT is blocked in the calling thread (hold_sigint ran before it)."""
    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, ())


def sigint_pending() -> bool:
    """Whether a held SIGINT waits to be taken (it stays pending)."""
    return signal.SIGINT in signal.sigpending()


def take_held_sigint() -> bool:
    """Whether a held SIGINT is pending (for the process or this thread); takes it if so.

    sigpending() first: sigtimedwait() releases the GIL even with a zero timeout, so polling
    with it alone, once per executor wait, handed the GIL to any other Python thread and waited
    to get it back (131 us a call against 0.7 us beside one busy thread; `stl-mission
    many_target_2d --planner-executor thread` in lockstep went from 5.3x to 5.6-5.8x real time,
    two runs each, measured once)."""
    if not sigint_pending():
        return False
    return signal.sigtimedwait({signal.SIGINT}, 0) is not None


class InterruptFlag:
    """A Ctrl-C as a flag that the loops of a program poll (stl-mission's flight): set by the
    process's SIGINT handler (`set`, to install with signal.signal), or, in a program that holds
    SIGINT, taken from the pending set when polled (`is_set`)."""

    def __init__(self):
        self._set = False
        self._held = sigint_held()
        self._next_look = -float("inf")

    def set(self, *_signal_handler_arguments) -> None:
        self._set = True

    def is_set(self, at_most_every: float = 0.0) -> bool:
        """at_most_every: look at the pending set only if this long [s] has passed since the last
        such look (0: look now), for a loop that asks at every event. The lockstep flight's did,
        twice per event: 94,000 events of a 3-vehicle fleet's flight at 1.3 us a look, 0.24 s of
        its 19 s (25 December; a throttled ask costs 0.2 us)."""
        if self._set or not self._held:
            return self._set
        if at_most_every > 0.0:
            now = time.monotonic()
            if now < self._next_look:
                return False
            self._next_look = now + at_most_every
        self._set = take_held_sigint()
        return self._set
