"""A Ctrl-C no solver can swallow (ros_common.interrupts): the node executables hold SIGINT in
every thread, so a solver's own SIGINT handler, swapped in during a solve, never runs, and the
spin loop takes the pending signal between callbacks.

The defect (about 3 in 10 suite runs): OSQP's handler took a SIGINT that landed after its last
look at its flag, and `ros2 run stl_planner mpc_node` ran on after Ctrl-C. Each test runs its
node in a process of its own, so this pytest process keeps its own SIGINT."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rosutil import domain_id

ROOT = Path(__file__).resolve().parent.parent
SIGINT_BIT = 1 << (signal.SIGINT - 1)


def _env(offset: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str((domain_id() + offset) % 200 + 20),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def _read_until(proc, marker: str, timeout: float) -> str:
    """The process's output up to the first line holding `marker` (AssertionError if it ends or
    the deadline passes first)."""
    out, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        if marker in line:
            return "".join(out)
    raise AssertionError(f"no {marker!r} in the output:\n{''.join(out)}")


def _threads_without_sigint_blocked(pid: int) -> list:
    """The threads of `pid` whose signal mask lets SIGINT in (from /proc/PID/task/*/status)."""
    open_threads = []
    for status in Path(f"/proc/{pid}/task").glob("*/status"):
        try:
            fields = dict(line.split(":", 1) for line in status.read_text().splitlines() if ":" in line)
        except FileNotFoundError:           # the thread ended meanwhile
            continue
        if not int(fields["SigBlk"].strip(), 16) & SIGINT_BIT:
            open_threads.append(f"{fields['Name'].strip()} ({status.parent.name})")
    return open_threads


def _interrupted(program_args, marker: str, env_offset: int, start_s: float, exit_s: float,
                 while_running=lambda pid, out: None) -> tuple[int, str]:
    """`python -m stl_planner.executables PROGRAM_ARGS`: read its output up to the first line
    holding `marker`, call while_running(pid, output so far), send it SIGINT and wait for its
    end. Returns (exit status, the whole output); the process is killed if it outlives this."""
    proc = subprocess.Popen([sys.executable, "-m", "stl_planner.executables", *program_args], cwd=ROOT,
                            env=_env(env_offset), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out = _read_until(proc, marker, start_s)
        while_running(proc.pid, out)
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=exit_s)
        return proc.returncode, out + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _all_threads_hold_sigint(pid: int, out: str) -> None:
    assert len(list(Path(f"/proc/{pid}/task").iterdir())) > 1, "a single thread: nothing here to check"
    assert _threads_without_sigint_blocked(pid) == [], out


@pytest.mark.timeout(120)
@pytest.mark.parametrize("node", ["sim_node", "mpc_node", "planner_node"])
def test_every_thread_of_a_node_executable_holds_sigint_and_ctrl_c_ends_it(node):
    code, out = _interrupted([node], "[INFO]", 3, 90, 60, _all_threads_hold_sigint)
    assert code == 0 and "Traceback" not in out, out


# A node whose callback does what OSQP does in the window of the defect: its own handler swapped
# in, a SIGINT arriving (after the solver's last look at its flag), the node's handler put back.
# The sleep gives a delivered signal every chance to reach the swapped-in handler.
SWALLOWING_NODE = textwrap.dedent("""
    import os, signal, sys, time
    from ros_common.interrupts import hold_sigint
    if sys.argv[1] == "held":
        hold_sigint()
    import numpy                                  # its thread pool starts here
    from rclpy.node import Node
    from ros_common.node import run_node

    class SwapsInItsOwnHandler(Node):
        def __init__(self):
            super().__init__("swaps_in_its_own_handler")
            self.ticks = 0
            self.create_timer(0.01, self.tick)

        def tick(self):
            self.ticks += 1
            if self.ticks != 3:
                return
            swallowed = []
            node_handler = signal.signal(signal.SIGINT, lambda *_: swallowed.append(1))
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            signal.signal(signal.SIGINT, node_handler)
            print("swallowed" if swallowed else "not swallowed", flush=True)

    run_node(SwapsInItsOwnHandler)
    print("ended", flush=True)
""")


@pytest.mark.timeout(120)
def test_a_sigint_landing_while_a_solver_handler_is_in_is_not_lost_when_held():
    proc = subprocess.Popen([sys.executable, "-c", SWALLOWING_NODE, "held"], cwd=ROOT, env=_env(4),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "not swallowed" in out and "ended" in out and proc.returncode == 0, out


@pytest.mark.timeout(120)
def test_without_the_hold_the_swapped_in_handler_takes_the_sigint():
    """The model of the defect above is faithful: not held, the signal is lost to the handler
    swapped in (the node then runs on; it is killed here)."""
    proc = subprocess.Popen([sys.executable, "-c", SWALLOWING_NODE, "not held"], cwd=ROOT, env=_env(5),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out = _read_until(proc, "swallowed", 90)
        assert "not swallowed" not in out, out
    finally:
        proc.kill()
        proc.wait()


OSQP_SOLVE = textwrap.dedent("""
    import sys
    from ros_common.interrupts import hold_sigint, take_held_sigint
    hold_sigint()
    sys.path.insert(0, "test")
    import numpy as np
    from mpc_tracker.mpc import DoubleIntegratorMPC, Limits, MPCConfig
    from test_faults_interrupt import interrupt_inside_osqp

    # OSQP iterating long enough that the signal is surely sent inside its solve
    options = {"osqp": {"verbose": False, "eps_abs": 1e-14, "eps_rel": 1e-14, "max_iter": 20000,
                        "check_termination": 0, "polish": False, "scaling": 0}}
    mpc = DoubleIntegratorMPC(MPCConfig(solver_options=options))
    N = mpc.N
    sol, inside = interrupt_inside_osqp(lambda: mpc.solve(
        np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]), np.tile([1.0, 0.0, 0.5], (N + 1, 1)),
        np.zeros((N + 1, 3)), np.zeros((N, 3)), np.zeros(3), Limits()))
    print(f"inside={inside} status={sol.status} pending={take_held_sigint()}")
""")


POLL_WITHOUT_GIL_HANDOFF = textwrap.dedent("""
    import os, signal
    from ros_common import interrupts
    interrupts.hold_sigint()
    waits = []
    real = signal.sigtimedwait
    signal.sigtimedwait = lambda *a: waits.append(a) or real(*a)
    polls = [interrupts.take_held_sigint() for _ in range(100)]
    os.kill(os.getpid(), signal.SIGINT)          # held: it stays pending until taken
    taken, again = interrupts.take_held_sigint(), interrupts.take_held_sigint()
    print(f"polls={any(polls)} waits={len(waits)} taken={taken} again={again}")
""")


@pytest.mark.timeout(60)
def test_polling_for_a_held_sigint_takes_no_gil_releasing_wait_while_none_is_pending():
    """Every executor wait polls for a held Ctrl-C; sigtimedwait releases the GIL even with a
    zero timeout, so it runs only when sigpending says a SIGINT is there to take."""
    done = subprocess.run([sys.executable, "-c", POLL_WITHOUT_GIL_HANDOFF], cwd=ROOT, env=_env(7),
                          capture_output=True, text=True, timeout=50)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "polls=False waits=1 taken=True again=False", done.stdout


THROTTLED_FLAG = textwrap.dedent("""
    import signal
    from ros_common.interrupts import InterruptFlag, hold_sigint, sigint_pending
    hold_sigint()
    flag = InterruptFlag()
    nothing_yet = flag.is_set(at_most_every=60.0)          # looks: nothing pending
    signal.raise_signal(signal.SIGINT)                      # held: pending, no handler runs
    throttled = flag.is_set(at_most_every=60.0)            # within 60 s of its last look
    still_pending = sigint_pending()
    seen = flag.is_set()                                    # unthrottled: always looks
    print(f"nothing_yet={nothing_yet} throttled={throttled} pending={still_pending} seen={seen} "
          f"taken={not sigint_pending()}")
""")


@pytest.mark.timeout(60)
def test_a_throttled_flag_looks_at_most_that_often_and_an_unthrottled_one_always():
    """The flight loop asked for a held Ctrl-C at every event (sigpending: 5 % of a fleet's
    flight); it now looks at most every INTERRUPT_POLL_S, and the run's last word on whether it
    was interrupted (unthrottled) still sees a SIGINT that came in between."""
    done = subprocess.run([sys.executable, "-c", THROTTLED_FLAG], cwd=ROOT, env=_env(8),
                          capture_output=True, text=True, timeout=50)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "nothing_yet=False throttled=False pending=True seen=True taken=True", done.stdout


@pytest.mark.timeout(120)
def test_osqp_cannot_take_a_held_sigint():
    """The real solver: a SIGINT sent while OSQP's handler is installed stays pending for the
    node (not held, OSQP stops with "interrupted": test_faults_interrupt.py)."""
    done = subprocess.run([sys.executable, "-c", OSQP_SOLVE], cwd=ROOT, env=_env(6),
                          capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "inside=True status=" in done.stdout and "status=interrupted" not in done.stdout, done.stdout
    assert "pending=True" in done.stdout, done.stdout


@pytest.mark.timeout(180)
def test_stl_mission_holds_sigint_in_every_thread_and_ctrl_c_ends_the_flight_as_interrupted(tmp_path):
    """stl-mission flies the MPC (OSQP) and the planner (IPOPT) in its own process: it holds
    SIGINT too, and its flight loops take the pending signal (InterruptFlag); the run ends as
    an interrupted one, with its report and the exit status of its verdict."""
    from stl_planner.mission_runner import EXIT_CODES

    report = tmp_path / "report.json"
    code, out = _interrupted(["stl-mission", str(ROOT / "test" / "data" / "short_mission.yaml"), "--lockstep",
                              "--report", str(report), "--bag", str(tmp_path / "bag")],
                             "[planner_node]: mission '", 7, 120, 120, _all_threads_hold_sigint)  # NLP built
    r = json.loads(report.read_text())
    assert r["interrupted"], out
    assert code == EXIT_CODES[r["verdict"]] and "Traceback" not in out, out


@pytest.mark.timeout(300)
def test_a_batch_from_the_held_stl_mission_still_ends_on_ctrl_c(tmp_path):
    """`stl-mission --batch` runs no solver and waits on its workers: it lets SIGINT in again for
    its handler. Ctrl-C after the first run: the second (200 s of flight, about half a minute of
    wall time here) is interrupted or not started, and the last one is not run."""
    short = ROOT / "test" / "data" / "short_mission.yaml"
    batch = tmp_path / "batch.yaml"
    batch.write_text(f"- mission: {short}\n- mission: many_target_200\n- mission: {short}\n")
    _, out = _interrupted(["stl-mission", "--batch", str(batch), "--jobs", "1"], "[1/3]", 8, 200, 90)
    assert "not run: the batch was interrupted" in out and "Traceback" not in out, out


@pytest.mark.timeout(180)
def test_stl_bench_holds_sigint_and_ctrl_c_ends_a_long_run():
    """stl-bench solves with IPOPT in its own process. Not held, IPOPT's handler took a Ctrl-C
    during a solve, the next barrier oracle solved the mission anyway, and a 60-mission run went
    on to its table and exit 0. Held, the signal waits for the next point between two solves,
    which ends the run: exit 130 and the reason, no table."""
    from stl_planner.bench import EXIT_INTERRUPTED

    code, out = _interrupted(["stl-bench", "--random", "300", "--seed", "3", "--spline", "catmull_rom",
                              "--mode", "robust"], "Random missions (seed 3, 300 missions", 8, 90, 60,
                             _all_threads_hold_sigint)
    assert code == EXIT_INTERRUPTED and "interrupted (Ctrl-C)" in out, out
    assert "family" not in out and "Traceback" not in out, out
