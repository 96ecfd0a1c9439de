"""stl-mission --batch (stl_planner/batch.py): runs in parallel processes give the table running
them one by one gives; a batch that would not fly is refused with the reason, exit status 2."""
import json
from pathlib import Path

import pytest

from stl_planner.batch import BatchError, exit_code, load_batch, print_table, table_rows
from stl_planner.mission_runner import main

DATA = Path(__file__).parent / "data"
MISSIONS = Path(__file__).resolve().parent.parent / "config" / "missions"


def _batch(tmp_path, text: str) -> Path:
    path = tmp_path / "batch.yaml"
    path.write_text(text)
    return path


# the two fastest missions to fly (10 s and 24 s of simulated time); a deadline no solve misses
# on a loaded machine, so what is flown does not depend on the wall clock
FAST = f"""
- mission: {DATA / "short_mission.yaml"}
  planner_param: {{solve_deadline_s: 5.0}}
- mission: stlpy_reach_avoid
  planner_param: {{solve_deadline_s: 5.0}}
"""


@pytest.mark.timeout(400)
def test_two_jobs_give_the_table_of_one_by_one(tmp_path, capsys):
    batch = _batch(tmp_path, FAST)
    parallel, serial = tmp_path / "parallel.json", tmp_path / "serial.json"
    code = main(["--batch", str(batch), "--jobs", "2", "--report", str(parallel)])
    out_parallel = capsys.readouterr().out
    assert main(["--batch", str(batch), "--jobs", "1", "--report", str(serial)]) == code
    out_serial = capsys.readouterr().out
    a, b = json.loads(parallel.read_text()), json.loads(serial.read_text())
    assert [r["run"] for r in a] == [r["run"] for r in b] == [1, 2]
    assert [r["mission"] for r in a] == ["short_mission", "stlpy_reach_avoid"]
    for key in ("mission", "seed", "satisfied", "verdict", "robustness", "replans", "min_obstacle_clearance"):
        assert [r[key] for r in a] == [r[key] for r in b], key
    assert all(r["error"] is None and r["exit_code"] in (0, 1, 3) for r in a)
    assert code == exit_code(a)
    # the printed tables agree but for the timing columns
    strip = [line.split()[:8] for line in out_parallel.splitlines()]
    assert strip == [line.split()[:8] for line in out_serial.splitlines()]
    assert "satisfied" in out_parallel.splitlines()[-1] and "of 2 runs" in out_parallel


@pytest.mark.parametrize("text, reason", [
    ("just text", "non-empty YAML list"),
    ("[]", "non-empty YAML list"),
    ("- many_target_2d", "a run is a mapping"),
    ("- {sim_param: {seed: 1}}", "no mission"),
    ("- {mission: no_such_mission}", "no_such_mission"),
    ("- {mission: many_target_2d, wind: 1}", "unknown key 'wind'"),
    ("- {mission: many_target_2d, sim_param: {wind_speed: 0.5}}", "'wind_speed' is not a parameter"),
    ("- {mission: many_target_2d, sim_param: {wind: 0.5}}", "wind"),
    ("- {mission: many_target_2d, planner_param: {safety_margin: -1}}", "safety_margin"),
    ("- {mission: many_target_2d, seeds: [1, -2]}", "seeds"),
    ("- {mission: many_target_2d, seeds: [1], sim_param: {seed: 2}}", "not both"),
    ("- {mission: [unclosed", "not YAML"),
])
def test_a_bad_batch_is_refused_with_the_reason(tmp_path, capsys, text, reason):
    batch = _batch(tmp_path, text)
    with pytest.raises(BatchError, match=reason.replace("[", r"\[")):
        load_batch(batch)
    assert main(["--batch", str(batch)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stl-mission: ") and str(batch) in err[0]


def test_no_such_batch_and_an_empty_folder(tmp_path, capsys):
    assert main(["--batch", str(tmp_path / "missing.yaml")]) == 2
    assert main(["--batch", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no such batch file" in err and "no mission files" in err


def test_jobs_without_a_batch_is_a_usage_error(monkeypatch, capsys):
    """`stl-mission many_target_2d --jobs 0` flew the mission and ignored --jobs."""
    from stl_planner import mission_runner

    monkeypatch.setattr(mission_runner, "run_mission", lambda *a, **k: pytest.fail("flown"))
    for jobs in ("0", "2"):
        with pytest.raises(SystemExit) as exit_:
            main(["many_target_2d", "--jobs", jobs])
        assert exit_.value.code == 2
        assert f"--jobs {jobs}: parallel jobs are for --batch" in capsys.readouterr().err


def test_a_folder_is_every_mission_in_it_and_seeds_expand(tmp_path):
    runs = load_batch(MISSIONS)
    assert [Path(r.mission).name for r in runs] == sorted(p.name for p in MISSIONS.glob("*.yaml"))
    batch = _batch(tmp_path, "- {mission: many_target_3d, sim_param: {wind: [0.3, 0, 0]}, seeds: [4, 5]}\n")
    runs = load_batch(batch, sim_params={"gust_rms": 0.1})
    assert [(r.index, r.seed) for r in runs] == [(1, 4), (2, 5)]
    assert runs[0].sim_params == {"gust_rms": 0.1, "wind": [0.3, 0.0, 0.0], "seed": 4}
    shipped = load_batch(Path(__file__).resolve().parent.parent / "config" / "batches" / "many_target_3d_wind.yaml")
    assert len(shipped) >= 3 and {r.seed for r in shipped} >= {0, 1, 2}


def test_exit_status_and_table_of_rows():
    def row(k, verdict, **kw):
        return {"run": k, "mission": "m", "seed": 0, "verdict": verdict, "satisfied": verdict == "satisfied",
                "robustness": 0.1, "min_obstacle_clearance": None, "replans": 3,
                "planner_solve_time_p95_s": 0.004, "wall_time_s": 1.5, **kw}

    assert exit_code([row(1, "satisfied"), row(2, "satisfied")]) == 0
    assert exit_code([row(1, "undecided"), row(2, "violated")]) == 1
    assert exit_code([row(1, "satisfied"), row(2, "undecided")]) == 3
    assert exit_code([row(1, "violated"), row(2, "error", error="exit status 2")]) == 2
    assert table_rows([row(1, "satisfied")]) == [["1", "m", "0", "yes", "satisfied", "0.100", "-", "3", "4.0", "1.5"]]
    import io

    out = io.StringIO()
    print_table([row(1, "satisfied"), row(2, "error", error="exit status 2: stl-mission: boom")], out)
    text = out.getvalue()
    assert "satisfied 1 of 2 runs (50%)" in text and "run 2 (m): exit status 2: stl-mission: boom" in text


def test_a_run_that_reaches_its_start_after_a_ctrl_c_is_not_started(tmp_path, monkeypatch):
    """A Ctrl-C that lands after a worker's look at `stopping` but before its run is among the
    children stop() signals was lost: that run was started unsignalled and flew to its end (the
    200 s many_target_200 of test_interrupts' batch, past the test's 90 s). Its start now sees
    the stop under the same lock."""
    from stl_planner import batch

    def never(*args, **kwargs):
        raise AssertionError("a run was started after the batch was stopped")

    monkeypatch.setattr(batch.subprocess, "Popen", never)
    flight = batch._Flight([batch.Run(1, str(DATA / "short_mission.yaml"))], 1, tmp_path, None, (), False)
    flight.stop()                               # the Ctrl-C, after fly()'s look at `stopping`
    row = flight._fly(flight.runs[0], 0)
    assert row["error"] == "not run: the batch was interrupted" and row["verdict"] == "error"


WORKER_MASKS = """
import signal, sys, threading
from stl_planner import batch
masks = []
def fly(self, run):
    masks.append((threading.current_thread() is threading.main_thread(),
                  signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, ())))
    return batch._row(run, None, 0, None)
batch._Flight.fly = fly
if sys.argv[1] == "held":
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
batch.fly_batch([batch.Run(k, "m.yaml") for k in range(1, 5)], jobs=2, progress=False)
after = signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, ())
print(sorted(set(masks)), after)
"""


@pytest.mark.timeout(60)
@pytest.mark.parametrize("held", ["held", "not held"])
def test_the_batch_workers_leave_a_ctrl_c_to_the_main_thread(held):
    """The workers' threads had SIGINT unblocked, so the kernel could hand a Ctrl-C to one of
    them, and the main thread (blocked on the run it waited for) handled it only when that run
    ended: test_interrupts' 200 s run flew to its end and the next one started, to be killed by
    the late stop(). Now every worker starts with SIGINT blocked and the main thread alone takes
    it; the mask is as it was after the batch."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", WORKER_MASKS, held], capture_output=True, text=True, timeout=50)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"[(False, True)] {held == 'held'}", done.stdout


CALLERS_THREAD = """
import signal, sys, threading
from pathlib import Path
from stl_planner import batch

started = Path(sys.argv[1])
# each run: a process that says it started, then waits for its SIGINT (held: it inherits the
# worker's mask, as stl-mission holds it); without one it ends by itself, exit status 5, only
# long after the test has timed out
child = ("import pathlib, signal, sys; pathlib.Path(%r).touch(); "
         "sys.exit(0 if signal.sigtimedwait({signal.SIGINT}, 120) else 5)" % str(started))
batch.run_command = lambda run, report, bag=None, extra=(): [sys.executable, "-c", child]

def callers_thread():                 # a thread of the caller's own, with SIGINT not blocked
    threading.Event().wait()
caller = threading.Thread(target=callers_thread, daemon=True)
caller.start()

def ctrl_c_into_the_callers_thread():
    while not started.exists():
        threading.Event().wait(0.05)
    signal.pthread_kill(caller.ident, signal.SIGINT)
threading.Thread(target=ctrl_c_into_the_callers_thread, daemon=True).start()

rows = batch.fly_batch([batch.Run(k, "m.yaml") for k in (1, 2, 3)], jobs=1, progress=False)
print([row["error"] for row in rows])
"""


@pytest.mark.timeout(60)
def test_a_ctrl_c_that_lands_in_another_thread_of_the_caller_still_stops_the_batch(tmp_path):
    """Python runs signal handlers in the main thread only; a SIGINT the kernel gives to another
    thread with it unblocked (here a caller's thread, pthread_kill'ed) set the flag but did not
    wake the main thread, blocked on the run it waited for: the batch's stop came only when
    that run ended (here never). The main thread now waits in slices of WAIT_SLICE_S."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", CALLERS_THREAD, str(tmp_path / "started")],
                          capture_output=True, text=True, timeout=40)
    assert done.returncode == 0, done.stderr
    first, *rest = eval(done.stdout.strip())
    assert first.startswith("exit status 0") and rest == ["not run: the batch was interrupted"] * 2, done.stdout
