"""The ament_python layout: what `colcon build` installs is where `ros2 run` and the index look."""
import ast
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def console_scripts() -> dict:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "CONSOLE_SCRIPTS":
            entries = ast.literal_eval(node.value)
            return dict(e.replace(" ", "").split("=", 1) for e in entries)
    raise AssertionError("setup.py has no CONSOLE_SCRIPTS")


def test_package_xml_format_3_with_its_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "stl_planner"
    deps = {e.text for e in root if e.tag.endswith("depend")}
    # everything the code imports, under its rosdep key (issue 11: rosdep would not install
    # scipy, matplotlib, rosbags, rcl_interfaces, builtin_interfaces before)
    for dep in ("rclpy", "rcl_interfaces", "builtin_interfaces", "geometry_msgs", "nav_msgs",
                "trajectory_msgs", "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs",
                "std_msgs", "launch", "launch_ros", "ament_index_python", "python3-numpy",
                "python3-scipy", "python3-matplotlib", "python3-yaml", "casadi-pip",
                "python3-rosbags-pip", "python3-mcap-pip"):
        assert dep in deps, dep
    assert root.find("export/build_type").text == "ament_python"


def test_marker_and_script_dirs():
    assert (ROOT / "resource" / "stl_planner").is_file()
    cfg = (ROOT / "setup.cfg").read_text()
    assert "script_dir=$base/lib/stl_planner" in cfg
    assert "install_scripts=$base/lib/stl_planner" in cfg
    for name, target in console_scripts().items():
        module, func = target.split(":")
        assert (ROOT / (module.replace(".", "/") + ".py")).is_file(), target


def assert_node_starts(exe: Path, env: dict, cwd: Path):
    """The installed executable brings its node up (it logs once started) and stops on SIGINT."""
    proc = subprocess.Popen([str(exe)], env=env, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "[INFO]" in line:
                break
        assert any("[INFO]" in line for line in lines), "".join(lines)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) in (0, -signal.SIGINT), "".join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.timeout(300)
def test_colcon_build_installs_executables_where_ros2_run_looks(tmp_path):
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon is not installed (pip install '.[test]')")
    src = tmp_path / "src" / "stl_planner"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", "build", "install", "log",
                                                             "__pycache__", "*.egg-info", ".venv"))
    env = dict(os.environ)   # keep LD_LIBRARY_PATH and friends from the ROS wheels
    done = subprocess.run([colcon, "build", "--base-paths", "src"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=280)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = tmp_path / "install" / "stl_planner"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "stl_planner").is_file()
    assert (prefix / "share" / "stl_planner" / "package.xml").is_file()
    missions = sorted(p.name for p in (prefix / "share" / "stl_planner" / "config" / "missions").glob("*.yaml"))
    assert "timed_delivery.yaml" in missions
    site = next(prefix.glob("lib/python3*/site-packages"))
    for name in console_scripts():
        exe = prefix / "lib" / "stl_planner" / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        run_env = {**env, "PYTHONPATH": str(site), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "ROS_DOMAIN_ID": str(os.getpid() % 200 + 21)}
        if name.endswith("_node"):
            assert_node_starts(exe, run_env, tmp_path)
        else:
            run = subprocess.run([str(exe), "--help"], env=run_env, capture_output=True, text=True, timeout=120)
            assert run.returncode == 0, run.stderr
    # config is found in the installed share/, not through the ament index or the checkout
    probe = subprocess.run([sys.executable, "-c", "from stl_planner.mission import missions_dir; print(missions_dir())"],
                           env={**env, "PYTHONPATH": str(site)}, cwd=tmp_path, capture_output=True, text=True,
                           timeout=60)
    assert Path(probe.stdout.strip()) == prefix / "share" / "stl_planner" / "config" / "missions"


def test_visualisation_configs_show_recorded_topics():
    import json

    import yaml

    from stl_planner.recorder import RECORDED_TOPICS

    recorded = {t.format(name="cf1") for t in RECORDED_TOPICS}
    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    shown = set(layout["configById"]["3D!stl"]["topics"])
    assert shown and shown <= recorded
    rviz = yaml.safe_load((ROOT / "config" / "stl_planner.rviz").read_text())
    topics = {d["Topic"]["Value"] for d in rviz["Visualization Manager"]["Displays"] if "Topic" in d}
    assert topics and topics <= recorded
    for name in ("sim.yaml", "mpc.yaml", "planner.yaml"):
        params = yaml.safe_load((ROOT / "config" / name).read_text())
        (node,) = params
        assert "ros__parameters" in params[node]


# the packages' dependencies point one way (issue 11: stl_planner imported mpc_tracker and
# crazyflie_sim, which imported stl_planner's ROS helpers): what each may import of the others
ALLOWED_IMPORTS = {
    "ros_common": set(),
    "crazyflie_sim": {"ros_common"},
    "mpc_tracker": {"ros_common", "crazyflie_sim"},
    "stl_planner": {"ros_common", "crazyflie_sim", "mpc_tracker"},
}


def imported_packages(path: Path) -> set:
    """The top-level packages a module imports anywhere in it (functions included), absolute
    imports only (a relative one stays in its package)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_package_imports_point_one_way():
    tree = ast.parse((ROOT / "setup.py").read_text())
    (packages,) = [kw.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == "packages"]
    assert {getattr(e, "value", None) or getattr(e, "id", None) for e in packages.elts} == \
        {"PACKAGE", *ALLOWED_IMPORTS} - {"stl_planner"}      # PACKAGE = "stl_planner"
    assert not (ROOT / "stl_planner" / "ros_main.py").exists()   # moved to ros_common, no shim
    wrong = []
    for package, allowed in ALLOWED_IMPORTS.items():
        files = sorted((ROOT / package).glob("*.py"))
        assert files, package
        for path in files:
            for other in (imported_packages(path) & set(ALLOWED_IMPORTS)) - allowed - {package}:
                wrong.append(f"{path.relative_to(ROOT)} imports {other}")
    assert not wrong, "imports against the direction ros_common <- crazyflie_sim <- mpc_tracker <- " \
                      "stl_planner:\n" + "\n".join(wrong)
