"""An interrupt at any moment of stl-mission ends it the same way: bag closed, report written,
exit status by verdict. Each case puts the SIGINT on purpose at one point of a real lockstep run
(in this process; run_mission installs its own handler): before the first plan, between two
control ticks, inside an OSQP solve (the signal is sent while OSQP's own SIGINT handler is
installed, which is what made the old Ctrl-C test flaky), inside a planner solve.

The helpers are also used by test_closed_loop.py's command-line Ctrl-C test (in a subprocess)."""
import ctypes
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from mpc_tracker.mpc import DoubleIntegratorMPC, Limits, MPCConfig
from rosutil import interrupt_after_mpc_ticks

SHORT = Path(__file__).parent / "data" / "short_mission.yaml"
# the MPC's QP with OSQP iterating for seconds (no termination checks): a window no interrupt misses
SLOW_OSQP = {"osqp": {"verbose": False, "eps_abs": 1e-14, "eps_rel": 1e-14, "max_iter": 1_000_000,
                      "check_termination": 0, "polish": False, "scaling": 0}}
_libc = ctypes.CDLL(None, use_errno=True)


def sigint_handler_address() -> int:
    """The C-level SIGINT handler now installed (sigaction), as an address."""
    buf = ctypes.create_string_buffer(512)          # >= sizeof(struct sigaction)
    if _libc.sigaction(signal.SIGINT, None, buf) != 0:
        raise OSError(ctypes.get_errno(), "sigaction")
    return int.from_bytes(buf.raw[:ctypes.sizeof(ctypes.c_void_p)], sys.byteorder)


def interrupt_inside_osqp(solve):
    """solve(), with a SIGINT sent to the process while OSQP's own handler is installed (that
    is, inside osqp_solve: OSQP swaps it in for the solve and restores it after). Returns
    (solve's result, whether the signal was sent inside)."""
    ours = sigint_handler_address()
    done, hit = threading.Event(), []

    def watch():
        while not done.is_set():
            if sigint_handler_address() != ours:
                os.kill(os.getpid(), signal.SIGINT)
                hit.append(True)
                return

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        result = solve()
    finally:
        done.set()
        watcher.join(5)
    return result, bool(hit)


def inject_inside_mpc_solve(at_call: int, log: list, patch=None):
    """Make the `at_call`-th MPC solve of the process a slow one and interrupt it inside OSQP;
    log gets (sent inside, solver status)."""
    slow = DoubleIntegratorMPC(MPCConfig(solver_options=SLOW_OSQP)).solver
    original = DoubleIntegratorMPC.solve
    calls = [0]

    def solve(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] != at_call:
            return original(self, *args, **kwargs)
        # the slow OSQP, and no optimum taken without it: the tick must reach OSQP's handler
        (fast, self.solver), (shortcut, self._inactive) = (self.solver, slow), (self._inactive, None)
        try:
            sol, inside = interrupt_inside_osqp(lambda: original(self, *args, **kwargs))
        finally:
            self.solver, self._inactive = fast, shortcut
        log.append((inside, sol.status))
        return sol

    (patch or setattr)(DoubleIntegratorMPC, "solve", solve)


# ---------------------------------------------------------------------------- the MPC alone
def test_an_interrupted_osqp_solve_hands_the_interrupt_on(capfd):
    """OSQP swallows a SIGINT landing inside its solve and CasADi raises with the whole QP on
    stderr; the MPC reports the tick as failed, says nothing more, and raises the signal again."""
    import numpy as np

    mpc = DoubleIntegratorMPC(MPCConfig(solver_options=SLOW_OSQP))
    N = mpc.N
    calls = []
    previous = signal.signal(signal.SIGINT, lambda *_: calls.append(1))
    try:
        x0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        sol, inside = interrupt_inside_osqp(lambda: mpc.solve(
            x0, np.tile([1.0, 0.0, 0.5], (N + 1, 1)), np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), Limits()))
    finally:
        signal.signal(signal.SIGINT, previous)
    assert inside and sol.status == "interrupted" and not sol.success
    assert calls == [1]                                  # the process's handler got it, once
    assert np.all(np.isfinite(sol.u))
    err = capfd.readouterr().err
    assert "Input 0" not in err and "Traceback" not in err


# ---------------------------------------------------------------------------- whole runs
@pytest.fixture
def stray_sigints():
    """Outside run_mission a SIGINT must never land: record one instead of aborting pytest."""
    stray = []
    previous = signal.signal(signal.SIGINT, lambda *_: stray.append(time.monotonic()))
    yield stray
    signal.signal(signal.SIGINT, previous)


def _fly(tmp_path):
    from rosutil import domain_id
    from stl_planner.mission_runner import run_mission

    bag, report = tmp_path / "bag", tmp_path / "report.json"
    r = run_mission(SHORT, bag=bag, lockstep=True, report=report, domain_id=domain_id(),
                    wall_timeout=60, quiet=True)
    return r, bag, report


def _ended_cleanly(r, bag, report, stray, capfd):
    from stl_planner.analysis import read_bag
    from stl_planner.mission_runner import EXIT_CODES

    assert not stray
    assert r["interrupted"] is True and r["verdict"] in EXIT_CODES
    assert json.loads(report.read_text()) == r
    assert (bag / "metadata.yaml").is_file()
    data = read_bag(bag)                                 # the MCAP summary is intact
    assert len(data.get("/cf1/stl_plan/run_info")) == 1 and len(data.get("/cf1/stl_plan/mission_active")) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Input 0" not in err
    return data


@pytest.mark.timeout(90)
def test_interrupt_before_the_first_plan(tmp_path, monkeypatch, stray_sigints, capfd):
    from crazyflie_sim.sim_node import SimNode

    start = SimNode.start

    def start_then_interrupt(self):
        start(self)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(SimNode, "start", start_then_interrupt)
    r, bag, report = _fly(tmp_path)
    data = _ended_cleanly(r, bag, report, stray_sigints, capfd)
    assert r["planned"] is False and r["verdict"] == "undecided" and r["satisfied"] is False
    assert "nothing was planned" in r["note"] and r["robustness"] is None
    assert not data.get("/cf1/reference_trajectory")


@pytest.mark.timeout(90)
def test_interrupt_between_two_control_ticks(tmp_path, monkeypatch, stray_sigints, capfd):
    interrupt_after_mpc_ticks(monkeypatch, 150)
    r, bag, report = _fly(tmp_path)
    _ended_cleanly(r, bag, report, stray_sigints, capfd)
    assert r["planned"] and 0 < r["flight_time_s"] < 4 and r["verdict"] == "undecided"


@pytest.mark.timeout(90)
def test_interrupt_inside_an_mpc_solve(tmp_path, monkeypatch, stray_sigints, capfd):
    log = []
    inject_inside_mpc_solve(150, log, monkeypatch.setattr)
    r, bag, report = _fly(tmp_path)
    data = _ended_cleanly(r, bag, report, stray_sigints, capfd)
    assert log == [(True, "interrupted")]               # sent while OSQP's handler was installed
    assert r["planned"] and 0 < r["flight_time_s"] < 4 and r["verdict"] == "undecided"
    statuses = [kv.value for _, msg in data.get("/diagnostics") for st in msg.status
                if st.name == "cf1/mpc_node" for kv in st.values if kv.key == "solver_status"]
    assert statuses.count("interrupted") == 1


@pytest.mark.timeout(90)
def test_interrupt_inside_a_planner_solve(tmp_path, monkeypatch, stray_sigints, capfd):
    from stl_planner.planner import SplinePlanner

    solve, calls, sent = SplinePlanner.solve, [0], []

    def solve_interrupted(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] != 4:
            return solve(self, *args, **kwargs)
        entered = threading.Event()

        def send():          # runs once this thread lets go of the GIL: inside the solve
            entered.wait()
            os.kill(os.getpid(), signal.SIGINT)
            sent.append(True)

        sender = threading.Thread(target=send, daemon=True)
        sender.start()
        entered.set()
        try:
            return solve(self, *args, **kwargs)
        finally:
            sender.join(5)

    monkeypatch.setattr(SplinePlanner, "solve", solve_interrupted)
    r, bag, report = _fly(tmp_path)
    _ended_cleanly(r, bag, report, stray_sigints, capfd)
    assert sent == [True] and calls[0] == 4              # no replan after the interrupted one
    assert r["planned"] and 0 < r["flight_time_s"] < 4 and r["verdict"] == "undecided"
