"""The package the way a ROS user drives it: the real `ros2` command line on a colcon build.

`ros2 run`, `ros2 launch`, `ros2 topic/node/param/pkg` are not on PyPI; ../shared/ros2-cli holds
their unmodified jazzy sources and an install.sh (CI puts shared/ beside the clone). Once per
session the CLI is installed into a venv of its own (it sees this venv's rclpy wheels through a
.pth, so the developer's venv is not modified) and the package is colcon-built from a copy of the
checkout. Every ROS process runs on localhost discovery in a ROS domain of its own test, in a
process group of its own; SIGINT goes to the whole group, as a terminal's Ctrl-C does (ros2run
hands it on to the node only then). Each wait is for an observable event (a log line, a message,
a process end), never a sleep.
"""
from __future__ import annotations

import ast
import os
import pty
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CLI = Path(__file__).resolve().parents[2] / "shared" / "ros2-cli"

if not (CLI / "install.sh").is_file():
    pytest.skip(f"{CLI} is absent: the ROS 2 command line (ros2 run/launch/topic/param) is not on "
                "PyPI; this repository's CI puts shared/ros2-cli beside the clone, elsewhere use "
                "the CLI of your ROS 2 distribution", allow_module_level=True)

NODES = ("sim_node", "mpc_node", "planner_node")
# the README's topic table, as `ros2 topic list -t` names the types
README_TOPICS = {
    "/cf1/cmd_vel_legacy": "geometry_msgs/msg/Twist",
    "/cf1/pose": "geometry_msgs/msg/PoseStamped",
    "/cf1/odom": "nav_msgs/msg/Odometry",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/cf1/reference_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/cf1/stl_plan/path": "nav_msgs/msg/Path",
    "/cf1/stl_plan/markers": "visualization_msgs/msg/MarkerArray",
    "/cf1/stl_plan/mission": "std_msgs/msg/String",
    "/cf1/stl_plan/mission_active": "std_msgs/msg/String",
    "/cf1/mpc/predicted_path": "nav_msgs/msg/Path",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
SETUP_S = 300          # the session fixture (CLI install ~50 s, colcon build) counts in the first test's timeout
EXIT_S = 30            # a node (or ros2 launch) must be gone this long after its SIGINT
# a process of a group still running this long after the group's SIGINT has its native stacks
# taken (gdb, where installed) for the failure report: after run_node's own teardown report
# (3 s, Python frames only), before ros2 launch escalates to SIGTERM (5 s). The teardown hang
# seen in CI stopped below Python, where faulthandler cannot see (README, "Ctrl-C")
STACKS_AFTER_S = 3.5


def domain(offset: int) -> int:
    """A ROS domain of this pytest process and test (valid: 0..232), so that processes a test
    leaves behind or another developer's run cannot talk to the next test."""
    return (os.getpid() + 7 * (offset + 1)) % 200 + 20


def console_scripts() -> list:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "CONSOLE_SCRIPTS":
            return [e.split("=", 1)[0].strip() for e in ast.literal_eval(node.value)]
    raise AssertionError("setup.py has no CONSOLE_SCRIPTS")


def ros_library_path() -> str:
    """What ros_wheels_bootstrapper puts on LD_LIBRARY_PATH for this venv's wheels (the CLI venv's
    interpreter does not run this venv's .pth hooks)."""
    site = Path(sysconfig.get_paths()["platlib"])
    parts = [str(Path(sys.prefix) / "lib")] + sorted(str(p) for p in site.glob("ros_*.libs"))
    old = os.environ.get("LD_LIBRARY_PATH", "")
    return os.pathsep.join(parts + [p for p in old.split(os.pathsep) if p and p not in parts])


@dataclass
class Workspace:
    ros2: Path
    prefix: Path           # install/stl_planner
    outside: Path          # a cwd outside the source tree
    logs: Path
    env: dict

    @property
    def share(self) -> Path:
        return self.prefix / "share" / "stl_planner"

    def environ(self, domain_id: int) -> dict:
        return {**self.env, "ROS_DOMAIN_ID": str(domain_id)}

    def ros2_cmd(self, *args, domain_id: int, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run([str(self.ros2), *args], env=self.environ(domain_id), cwd=self.outside,
                              capture_output=True, text=True, timeout=timeout)

    def poll(self, args, accept, domain_id: int, deadline_s: float, what: str) -> str:
        """Repeat a `ros2 ...` query until accept(stdout) (discovery takes its time)."""
        deadline = time.monotonic() + deadline_s
        while True:
            done = self.ros2_cmd(*args, domain_id=domain_id, timeout=60)
            if done.returncode == 0 and accept(done.stdout):
                return done.stdout
            if time.monotonic() > deadline:
                raise AssertionError(f"ros2 {' '.join(map(str, args))}: no {what} within {deadline_s} s:\n"
                                     f"{done.stdout}{done.stderr}")


def _tail(path: Path, n: int = 4000) -> str:
    return path.read_text(errors="replace")[-n:] if path.exists() else ""


@pytest.fixture(scope="session")
def ws(tmp_path_factory) -> Workspace:
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon is not installed (pip install '.[test]')")
    import importlib.util
    top = tmp_path_factory.mktemp("ros2_cli")
    # 1. the CLI into a venv of its own, which sees this venv's packages (rclpy, message wheels,
    # pip) through a .pth: nothing is installed into the venv running the tests
    venv = top / "clivenv"
    has_pip = importlib.util.find_spec("pip") is not None
    subprocess.run([sys.executable, "-m", "venv", *(["--without-pip"] if has_pip else []), str(venv)],
                   check=True, timeout=120)
    site = next(venv.glob("lib/python3*/site-packages"))
    paths = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (site / "_test_venv.pth").write_text("".join(f"{p}\n" for p in paths))
    install_log = top / "install.log"
    with open(install_log, "w") as out:
        installer = subprocess.Popen(["bash", str(CLI / "install.sh"), str(venv)], stdout=out,
                                     stderr=subprocess.STDOUT, env=dict(os.environ))
    try:
        # 2. meanwhile, colcon build of a copy of the checkout (as test_layout.py does)
        root = top / "ws"
        shutil.copytree(ROOT, root / "src" / "stl_planner",
                        ignore=shutil.ignore_patterns(".git", "build", "install", "log", "runs", "__pycache__",
                                                      "*.egg-info", ".venv", ".hypothesis", ".pytest_cache"))
        built = subprocess.run([colcon, "build", "--base-paths", "src"], cwd=root, env=dict(os.environ),
                               capture_output=True, text=True, timeout=180)
        assert built.returncode == 0, built.stdout + built.stderr
        rc = installer.wait(timeout=240)
    finally:
        if installer.poll() is None:
            installer.kill()
            installer.wait()
    ros2 = venv / "bin" / "ros2"
    assert rc == 0 and ros2.is_file(), f"{CLI}/install.sh failed:\n{_tail(install_log)}"
    prefix = root / "install" / "stl_planner"
    pkg_site = next(prefix.glob("lib/python3*/site-packages"))
    outside = top / "elsewhere"
    outside.mkdir()
    logs = top / "logs"
    logs.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "COLCON_"))}
    env.update({
        # what `. install/setup.bash` and the CLI's README add
        "AMENT_PREFIX_PATH": os.pathsep.join([str(prefix), sys.prefix]),
        "PYTHONPATH": os.pathsep.join([str(pkg_site), str(CLI / "stubs")]),
        "PATH": os.pathsep.join([str(venv / "bin"), env.get("PATH", "")]),
        "LD_LIBRARY_PATH": ros_library_path(),
        "_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_LOG_DIR": str(top / "ros_log"),
        "PYTHONUNBUFFERED": "1",
    })
    return Workspace(ros2=ros2, prefix=prefix, outside=outside, logs=logs, env=env)


class Observer:
    """A hidden rclpy node in the test process counting plans and MPC commands (raw: no
    deserialisation of 2,500-point trajectories)."""

    def __init__(self, domain_id: int):
        import rclpy
        from geometry_msgs.msg import Twist
        from rclpy.executors import SingleThreadedExecutor
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from ros_common.node import reference_qos

        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.plans = 0
        self.commands = 0
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("_ros2_cli_test_observer", context=self.context)
        # latched like the MPC's: the last plan reaches it however late it joins
        self.node.create_subscription(MultiDOFJointTrajectory, "/cf1/reference_trajectory",
                                      self._plan, reference_qos(), raw=True)
        self.node.create_subscription(Twist, "/cf1/cmd_vel_legacy", self._command, 10, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def has_node(self, name: str) -> bool:
        return name in self.node.get_node_names()

    def _plan(self, _):
        self.plans += 1

    def _command(self, _):
        self.commands += 1

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        import rclpy
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def observer(request):
    made = []

    def make(domain_id):
        made.append(Observer(domain_id))
        return made[-1]

    yield make
    for o in made:
        o.close()


class Group:
    """One command in a process group of its own, its output in a file."""

    def __init__(self, ws: Workspace, name: str, argv: list, domain_id: int, tty: bool = False):
        self.name = name
        self.log = ws.logs / f"{name.replace(' ', '_')}-{domain_id}-{time.monotonic_ns()}.log"
        self._pty = pty.openpty() if tty else None     # stdin a terminal, as in a shell
        with open(self.log, "w") as out:
            self.proc = subprocess.Popen([str(ws.ros2), *argv], stdout=out, stderr=subprocess.STDOUT,
                                         stdin=self._pty[1] if tty else subprocess.DEVNULL,
                                         env=ws.environ(domain_id), cwd=ws.outside, start_new_session=True)
        self.interrupted_at = None
        self.stacks = ""            # native stacks of the processes still running after the SIGINT

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def logged(self, node: str) -> bool:
        """The node logged its first line: it is constructed (and spins next)."""
        return any(f"[{node}]" in line for line in self.output().splitlines())

    def interrupt(self):
        self.interrupted_at = time.monotonic()
        os.killpg(self.proc.pid, signal.SIGINT)

    def wait(self, timeout: float = EXIT_S, stacks_after: float | None = None) -> int:
        """The exit status; stacks_after: if still running this long after the call, first take
        the native stacks of every process of the group (self.stacks)."""
        left = timeout
        if stacks_after is not None:
            try:
                return self.proc.wait(timeout=stacks_after)
            except subprocess.TimeoutExpired:
                self.stacks = native_stacks([pid for pid in group_members(self.proc.pid) if pid != self.proc.pid])
            left -= stacks_after
        try:
            return self.proc.wait(timeout=left)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.name} still running {timeout} s after SIGINT:\n"
                                 f"{(self.output() + self.stacks)[-8000:]}")

    def child(self) -> int:
        """The pid of the command's child (`ros2 run`: the node)."""
        pid = self.proc.pid
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        assert len(children) == 1, children
        return int(children[0])

    def kill(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        if self._pty is not None:
            for fd in self._pty:
                os.close(fd)
            self._pty = None


def group_members(pgid: int) -> list:
    """The pids of process group `pgid` (the command and whatever it started in its group)."""
    members = []
    for entry in Path("/proc").iterdir():
        try:
            # (the command name, in parentheses, may hold spaces: the fields after it)
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):       # not a process, or one that just ended
            continue
        if fields[2] == str(pgid):
            members.append(int(entry.name))
    return sorted(members)


def native_stacks(pids: list) -> str:
    """Every thread's native stack of each process (gdb), or why there are none."""
    gdb = shutil.which("gdb")
    if gdb is None:
        return "\n[native stacks: gdb is not installed]\n"
    out = []
    for pid in pids:
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            taken = subprocess.run([gdb, "-p", str(pid), "-batch", "-ex", "thread apply all bt"],
                                   capture_output=True, text=True, timeout=60)
            out.append(f"\n--- native stacks of {pid} ({cmdline[:160]}), {STACKS_AFTER_S} s after the SIGINT:\n"
                       f"{taken.stdout[-6000:]}")
        except (OSError, subprocess.TimeoutExpired) as err:      # it ended meanwhile, or gdb hung
            out.append(f"\n--- no native stacks of {pid}: {err}\n")
    return "".join(out)


def wait_for(predicate, timeout: float, what: str, groups=()):
    deadline = time.monotonic() + timeout
    while not predicate():
        for g in groups:     # a process that ended early is the failure, not the timeout
            if g.proc.poll() is not None and g.interrupted_at is None:
                raise AssertionError(f"{g.name} exited with {g.proc.returncode} while waiting for {what}:\n"
                                     f"{g.output()[-4000:]}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}:\n" +
                                 "\n".join(f"--- {g.name}\n{g.output()[-2000:]}" for g in groups))
        time.sleep(0.01)


def judge(results: list):
    """results: (name, exit code, output, failed): fail with the output of the first that failed.
    (Until the executables held SIGINT, races of where the signal landed were reported as xfail
    here: rclpy's SIGINT handler shutting the context down under the main thread, and OSQP's
    handler taking the signal. Neither can happen now: ros_common.interrupts.)"""
    for n, rc, out, bad in results:
        if bad:
            raise AssertionError(f"{n} exited with {rc} after SIGINT:\n{out[-12000:]}")


def ros2_run_failed(rc: int, out: str) -> bool:
    return rc != 0 or "Traceback" in out or "[ros2run]" in out


def assert_clean_exit(group: Group, rc: int):
    out = group.output()
    assert rc == 0 and "Traceback" not in out and "[ros2run]" not in out, \
        f"{group.name} exited with {rc} after SIGINT:\n{out[-6000:]}"


# ---------------------------------------------------------------------------------------------

@pytest.mark.timeout(SETUP_S + 60)
def test_ros2_pkg_executables_lists_the_nodes(ws):
    done = ws.ros2_cmd("pkg", "executables", "stl_planner", domain_id=domain(0))
    assert done.returncode == 0, done.stderr
    listed = {tuple(line.split()) for line in done.stdout.splitlines() if line.strip()}
    for name in console_scripts():
        assert ("stl_planner", name) in listed, done.stdout
    assert {("stl_planner", n) for n in NODES} <= listed
    launch_files = ws.ros2_cmd("launch", "stl_planner", "mission.launch.py", "--show-args", domain_id=domain(0))
    assert launch_files.returncode == 0, launch_files.stdout + launch_files.stderr
    for arg in ("mission", "namespace", "lockstep", "use_sim_time"):
        assert f"'{arg}'" in launch_files.stdout, launch_files.stdout


def _topics(stdout: str) -> dict:
    out = {}
    for line in stdout.splitlines():
        m = re.match(r"(\S+) \[(.+)\]$", line.strip())
        if m:
            out[m.group(1)] = m.group(2)
    return out


def _param(ws, node, name, domain_id) -> str:
    done = ws.ros2_cmd("param", "get", "--no-daemon", "--spin-time", "2", "--timeout", "20", node, name,
                       domain_id=domain_id)
    assert done.returncode == 0, f"ros2 param get {node} {name}: {done.stdout}{done.stderr}"
    return done.stdout.strip()


def _wait_for_nodes(ws, d):
    ws.poll(["node", "list", "--no-daemon", "--spin-time", "2"],
            lambda out: {f"/{n}" for n in NODES} <= set(out.split()), d, 90, "/sim_node /mpc_node /planner_node")


def _fly_then_interrupt(launch, watch) -> str:
    """Mid-flight (a plan is out and the MPC tracks it), SIGINT to the launch's group: every
    process must end cleanly. Returns the launch's output."""
    wait_for(lambda: watch.plans >= 1 and watch.commands >= 10, 90, "a plan and MPC commands", [launch])
    launch.interrupt()
    rc = launch.wait(stacks_after=STACKS_AFTER_S)
    out = launch.output()
    failed = rc != 0 or "Traceback" in out or "process has died" in out
    judge([("ros2 launch", rc, out[-6000:] + launch.stacks, failed)])
    return out


@pytest.mark.timeout(SETUP_S + 150)
def test_ros2_launch_brings_up_the_mission_and_stops_cleanly_on_sigint(ws, observer):
    d = domain(1)
    watch = observer(d)
    # stdin a terminal: ros2 launch then leaves the SIGINT to the terminal's group signal, as in a
    # shell (without one, --noninteractive, it sends every node a second SIGINT of its own: see
    # test_a_second_sigint_while_a_node_shuts_down)
    launch = Group(ws, "ros2 launch", ["launch", "stl_planner", "mission.launch.py", "mission:=many_target_3d"], d,
                   tty=True)
    try:
        _wait_for_nodes(ws, d)
        listed = _topics(ws.poll(["topic", "list", "-t", "--no-daemon", "--spin-time", "2"],
                                 lambda out: set(README_TOPICS) <= set(_topics(out)), d, 60, "README topics"))
        assert {t: listed[t] for t in README_TOPICS} == README_TOPICS
        assert _param(ws, "/planner_node", "mission", d) == "String value is: many_target_3d"
        assert _param(ws, "/mpc_node", "mission", d) == "String value is: many_target_3d"
        assert _param(ws, "/sim_node", "lockstep", d) == "Boolean value is: True"
        # the installed parameter file is applied (a value that differs from the code's default)
        (sim,) = yaml.safe_load((ws.share / "config" / "sim.yaml").read_text()).values()
        start = [float(x) for x in sim["ros__parameters"]["initial_position"]]
        assert _param(ws, "/sim_node", "initial_position", d) == f"Double values are: {start}"
        assert _param(ws, "/mpc_node", "run_on_odometry", d) == "Boolean value is: True"
        for node in ("/mpc_node", "/planner_node"):
            assert _param(ws, node, "use_sim_time", d) == "Boolean value is: True"
        # mid-flight: a plan is out and the MPC tracks it
        out = _fly_then_interrupt(launch, watch)
        for node in NODES:
            assert re.search(rf"\[{node}-\d+\]: process has finished cleanly", out), out[-6000:]
    finally:
        launch.kill()


@pytest.mark.timeout(SETUP_S + 240)
def test_ros2_launch_of_a_fleet_flies_every_vehicle_through_the_barrier_and_stops_cleanly(ws, observer, tmp_path):
    """fleet.launch.py of two vehicles in lockstep: each vehicle's nodes in its namespace, the
    simulators behind fleet_clock's barrier (lockstep_barrier: they hear their MPC's own
    commands too), a plan and commands of cf1 through the barrier, and Ctrl-C ends all of it."""
    from test_fleet import write_swap

    d = domain(4)
    watch = observer(d)
    fleet = write_swap(tmp_path)
    launch = Group(ws, "ros2 launch fleet", ["launch", "stl_planner", "fleet.launch.py", f"fleet:={fleet}"], d,
                   tty=True)
    try:
        names = {f"/{ns}/{n}" for ns in ("cf1", "cf2") for n in NODES} | {"/fleet_clock"}
        ws.poll(["node", "list", "--no-daemon", "--spin-time", "2"], lambda out: names <= set(out.split()),
                d, 120, " ".join(sorted(names)))
        for ns in ("cf1", "cf2"):
            assert _param(ws, f"/{ns}/sim_node", "lockstep_barrier", d) == "Boolean value is: True"
            assert _param(ws, f"/{ns}/planner_node", "peers", d) == f"String value is: {'cf2' if ns == 'cf1' else 'cf1'}"
        out = _fly_then_interrupt(launch, watch)
        for process, count in [(node, 2) for node in NODES] + [("fleet_clock", 1)]:    # one per vehicle
            finished = re.findall(rf"\[{process}-\d+\]: process has finished cleanly", out)
            assert len(finished) == count, (process, out[-6000:])
    finally:
        launch.kill()


@pytest.mark.timeout(SETUP_S + 150)
def test_ros2_launch_in_real_time_keeps_the_nodes_on_the_simulators_clock(ws, observer):
    """lockstep:=false set use_sim_time to false (its default was the value of lockstep): the
    planner and the MPC ran on the wall clock while sim_node stamps pose and odometry with its
    own time, and a real-time flight was violated. Now both follow /clock in either mode."""
    d = domain(12)
    watch = observer(d)
    launch = Group(ws, "ros2 launch", ["launch", "stl_planner", "mission.launch.py", "lockstep:=false"], d,
                   tty=True)
    try:
        _wait_for_nodes(ws, d)
        assert _param(ws, "/sim_node", "lockstep", d) == "Boolean value is: False"
        assert _param(ws, "/mpc_node", "run_on_odometry", d) == "Boolean value is: False"
        for node in ("/mpc_node", "/planner_node"):
            assert _param(ws, node, "use_sim_time", d) == "Boolean value is: True"
        _fly_then_interrupt(launch, watch)
    finally:
        launch.kill()


# SIGINT to each `ros2 run` group at one moment of a lockstep flight (the README's three lines)
def _interrupt_each_when(ready, groups, what):
    pending = dict(groups)
    deadline = time.monotonic() + 90
    while pending:
        for node, g in list(pending.items()):
            if ready(node, g):
                g.interrupt()
                del pending[node]
            elif g.proc.poll() is not None:
                raise AssertionError(f"{node} exited with {g.proc.returncode} before {what}:\n{g.output()}")
        assert time.monotonic() < deadline, {n: g.output()[-2000:] for n, g in pending.items()}
        time.sleep(0.005)


def _in_construction(groups, watch):
    """Each node as soon as it is in the ROS graph: its constructor runs (the planner builds its NLP)."""
    _interrupt_each_when(lambda node, g: watch.has_node(node) or g.logged(node), groups, "it was in the graph")


def _after_first_log(groups, watch):
    """Each node as soon as it logged its first line (the planner: before its first plan)."""
    _interrupt_each_when(lambda node, g: g.logged(node), groups, "it logged")


def _after_first_plan(groups, watch):
    """All three right after the first reference trajectory, as three terminals' Ctrl-C."""
    wait_for(lambda: watch.plans >= 1, 90, "the first /cf1/reference_trajectory", groups.values())
    for g in groups.values():
        g.interrupt()


def _planner_then_mpc_then_sim(groups, watch):
    """Mid-flight: the planner first (the MPC keeps flying its last plan), then the MPC (the
    lockstep simulator then advances on its timeout), then the simulator. (A plan and 50
    commands: the plan is latched, so it is seen however late this observer joins, and the MPC
    commands on; a count of plans was luck, the lockstep flight being settled, its replans over,
    within ~3 s.)"""
    wait_for(lambda: watch.plans >= 1 and watch.commands >= 50, 120, "a plan and 50 commands", groups.values())
    groups["planner_node"].interrupt()
    groups["planner_node"].wait()
    flying = watch.commands
    wait_for(lambda: watch.commands >= flying + 10, 30, "MPC commands after the planner ended",
             [groups["mpc_node"], groups["sim_node"]])
    groups["mpc_node"].interrupt()
    groups["mpc_node"].wait()
    groups["sim_node"].interrupt()


def _sim_first(groups, watch):
    """Mid-flight the simulator first: /clock and odometry stop, and the MPC (ticking on odometry)
    and the planner (on sim time) get theirs while their clock stands still."""
    wait_for(lambda: watch.plans >= 1 and watch.commands >= 20, 120, "a plan and 20 commands", groups.values())
    groups["sim_node"].interrupt()
    groups["sim_node"].wait()
    groups["mpc_node"].interrupt()
    groups["planner_node"].interrupt()


CASES = {
    "in_construction": _in_construction,
    "after_first_log": _after_first_log,
    "after_first_plan": _after_first_plan,
    "planner_then_mpc_then_sim": _planner_then_mpc_then_sim,
    "sim_first": _sim_first,
}


def ros2_run_argv(ws: Workspace, node: str) -> list:
    config = ws.share / "config"
    extra = {"sim_node": ["-p", "lockstep:=true"],
             "mpc_node": ["-p", "use_sim_time:=true", "-p", "run_on_odometry:=true", "-p", "mission:=many_target_2d"],
             "planner_node": ["-p", "use_sim_time:=true"]}[node]
    return ["run", "stl_planner", node, "--ros-args", "--params-file",
            str(config / f"{node.removesuffix('_node')}.yaml"), *extra]


@pytest.mark.timeout(SETUP_S + 120)
@pytest.mark.parametrize("case", list(CASES))
def test_ros2_run_nodes_exit_0_on_sigint(ws, observer, case):
    d = domain(2 + list(CASES).index(case))
    watch = observer(d)
    groups = {}
    try:
        for node in NODES:
            groups[node] = Group(ws, node, ros2_run_argv(ws, node), d)
        CASES[case](groups, watch)
        results = []
        for node, g in groups.items():
            rc = g.wait()
            out = g.output()
            results.append((node, rc, out, ros2_run_failed(rc, out)))
        judge(results)
    finally:
        for g in groups.values():
            g.kill()


@pytest.mark.timeout(SETUP_S + 90)
@pytest.mark.parametrize("node", NODES)
def test_a_second_sigint_while_a_node_shuts_down(ws, node):
    """SIGINT to the `ros2 run` group once the node is up, then to the node again every 10 ms
    until it is gone: later SIGINTs land all through its shutdown."""
    g = Group(ws, node, ros2_run_argv(ws, node), domain(11 + NODES.index(node)))
    try:
        wait_for(lambda: g.logged(node), 90, f"{node}'s first log line", [g])
        pid = g.child()
        g.interrupt()
        deadline = time.monotonic() + EXIT_S
        while g.proc.poll() is None and time.monotonic() < deadline:
            try:
                os.kill(pid, signal.SIGINT)
            except ProcessLookupError:
                break
            time.sleep(0.01)
        assert_clean_exit(g, g.wait())
    finally:
        g.kill()


@pytest.mark.timeout(SETUP_S + 90)
def test_ros2_param_describe_shows_ranges_and_a_read_only_set_is_refused(ws):
    """`ros2 param describe` tells what a parameter means, its range and whether it is read-only;
    `ros2 param set` of a read-only one fails with the reason, of a live one succeeds."""
    d = domain(15)
    g = Group(ws, "mpc_node params", ["run", "stl_planner", "mpc_node", "--ros-args", "-p",
                                      "run_on_odometry:=true"], d)
    try:
        wait_for(lambda: g.logged("mpc_node"), 90, "mpc_node's first log line", [g])
        flags = ["--no-daemon", "--spin-time", "2", "--timeout", "20"]
        described = ws.poll(["param", "describe", *flags, "/mpc_node", "q_position", "horizon_steps"],
                            lambda out: "horizon_steps" in out, d, 60, "two descriptions")
        q, horizon = described.split("Parameter name: horizon_steps")
        assert "Type: double" in q and "position tracking weight" in q and "Min value: 0.0" in q, described
        assert "Read only: true" not in q and "Takes effect when set" in q, described
        assert "Read only: true" in horizon and "Min value: 1" in horizon, described
        assert "the QP's size" in horizon, described           # why it is read-only
        refused = ws.ros2_cmd("param", "set", *flags, "/mpc_node", "horizon_steps", "50", domain_id=d)
        assert "Setting parameter failed" in refused.stderr and "read-only" in refused.stderr, \
            refused.stdout + refused.stderr
        assert _param(ws, "/mpc_node", "horizon_steps", d) == "Integer value is: 100"
        done = ws.ros2_cmd("param", "set", *flags, "/mpc_node", "q_position", "20.0", domain_id=d)
        assert "Set parameter successful" in done.stdout, done.stdout + done.stderr
        assert _param(ws, "/mpc_node", "q_position", d) == "Double value is: 20.0"
        wait_for(lambda: "parameters set: q_position = 20.0" in g.output(), 30, "the node's log line", [g])
        g.interrupt()
        assert_clean_exit(g, g.wait())
    finally:
        g.kill()


@pytest.mark.timeout(120)
def test_the_stacks_of_a_hung_group_are_taken_before_it_is_killed():
    """The failure report's tool: a group still running after its SIGINT gets every member's
    native stacks (the teardown hang seen in CI sat below Python, where only gdb sees)."""
    proc = subprocess.Popen(["sh", "-c", "trap '' INT; sleep 60 & trap '' INT; wait"], start_new_session=True)
    try:
        wait_for(lambda: len(group_members(proc.pid)) == 2, 10, "the shell and its sleep")
        os.killpg(proc.pid, signal.SIGINT)
        stacks = native_stacks(group_members(proc.pid))
        if shutil.which("gdb") is None:
            assert stacks == "\n[native stacks: gdb is not installed]\n"
        else:
            assert stacks.count("--- native stacks of") == 2 and "sleep 60" in stacks
            assert "#0 " in stacks, stacks            # a frame of each: gdb attached and read them
        assert proc.poll() is None                    # still running: the stacks did not end it
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
