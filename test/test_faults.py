"""Faults and bad input at every boundary (issue 10): each is rejected with a reason or reported
for what it is, and no node, CLI or report claims more than it knows.

Pure checks first (no ROS), then recorded flights built by hand (analysis), then the real nodes
over DDS. Interrupts of a whole run are in test_faults_interrupt.py."""
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from ros_common.node import reference_qos
from rosutil import Spinner, domain_id, odometry_msg, ros_context, straight_reference, wait_for
from stl_planner.mission import MissionError

ROOT = Path(__file__).resolve().parent.parent
SHORT = Path(__file__).parent / "data" / "short_mission.yaml"


# ---------------------------------------------------------------------------- pure boundaries
def test_odometry_is_rejected_with_a_reason():
    from stl_planner.boundary import Rejected, odometry_position

    lo, hi = np.array([-1.5, -1.5]), np.array([1.5, 1.5])
    assert odometry_position((0.1, 0.2, 0.5), 10.0, 10.0, lo, hi).tolist() == [0.1, 0.2, 0.5]
    for bad, words in [((math.nan, 0, 0.5), "finite"), ((0, math.inf, 0.5), "finite"),
                       ((1e6, 1e6, 1e6), "outside the workspace")]:
        with pytest.raises(Rejected, match=words):
            odometry_position(bad, 10.0, 10.0, lo, hi)
    with pytest.raises(Rejected, match="in the future"):
        odometry_position((0, 0, 0.5), 10.0 + 2.2e9, 10.0, lo, hi)
    odometry_position((2.4, 0, 99.0), 10.0, 10.0, lo, hi)           # 0.9 m out; z is not bounded in 2D


def test_mission_files_that_are_not_text(tmp_path):
    from stl_planner.boundary import read_mission_text

    binary = tmp_path / "bin.yaml"
    binary.write_bytes(bytes(range(256)))
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(SHORT.read_text().replace("short_mission", "k\u00e4se").encode("latin-1"))
    for path in (binary, latin):
        with pytest.raises(MissionError, match="not UTF-8"):
            read_mission_text(path)
    with pytest.raises(MissionError, match="cannot read"):
        read_mission_text(tmp_path / "missing.yaml")
    with pytest.raises(MissionError, match="not a usable file name"):
        read_mission_text("bad\0name.yaml")
    text, path = read_mission_text(SHORT)
    assert "short_mission" in text and path == SHORT


def test_parameters_are_coerced_only_when_lossless():
    from ros_common.params import ParameterError, Spec, coerce

    assert coerce("k", 50, Spec(50.0)) == 50.0 and isinstance(coerce("k", 50, Spec(50.0)), float)
    assert coerce("p", [0, 0, 1], Spec([0.0, 0.0, 0.0])) == [0.0, 0.0, 1.0]
    for name, value, spec, words in [
            ("k", "abc", Spec(50.0), "expected a number"), ("N", 9.0, Spec(0), "expected an integer"),
            ("N", True, Spec(0), "expected an integer"), ("flag", 1, Spec(False), "true or false"),
            ("p", [0.0, 1.0], Spec([0.0, 0.0, 0.0]), "expected 3 numbers"),
            ("p", [0.0, "x", 1.0], Spec([0.0, 0.0, 0.0]), r"p\[1\]"),
            ("k", 2 ** 60 + 1, Spec(1.0), "not exactly representable"),
            ("k", math.nan, Spec(1.0), "finite"), ("r", 0.0, Spec(1.0, positive=True), "> 0"),
            ("s", "x", Spec("a", choices=("a", "b")), "one of a, b")]:
        with pytest.raises(ParameterError, match=words):
            coerce(name, value, spec)


def test_watchdog_reports_a_stall_only_after_the_value_moved():
    from ros_common.boundary import Watchdog

    w = Watchdog(1.0)
    w.feed(0, 0.0)
    assert w.stalled_for(5.0) is None                    # a clock held at 0 until the first setpoint
    late = Watchdog(1.0)
    late.feed(123, 0.0)                                  # first seen already running, then stopped
    assert late.stalled_for(1.5) == pytest.approx(1.5)
    w.feed(20, 5.0)
    w.feed(20, 5.9)
    assert w.stalled_for(5.9) is None
    assert w.stalled_for(6.5) == pytest.approx(1.5)
    w.reported = True
    assert w.feed(40, 6.6) is True and w.stalled_for(7.0) is None
    with pytest.raises(ValueError):
        Watchdog(0.0)


def test_a_watchdog_held_up_itself_does_not_report_a_stall():
    """A lockstep fleet on one executor: a vehicle's long first plan held up the MPC's watchdog
    timer and the odometry callbacks alike, and the watchdog then reported "no odometry for
    2.3 s of wall time" on a simulator that was fine. A look more than the timeout after the one
    before restarts the wait; one that keeps looking still sees a real stall."""
    from ros_common.boundary import Watchdog

    w = Watchdog(1.0)
    w.feed(5, 0.0)
    w.feed(5, 0.5)
    w.feed(5, 9.5)                                       # the watcher was held up for 9 s
    assert w.stalled_for(9.5) is None
    w.feed(5, 10.0)
    assert w.stalled_for(10.0) is None
    for wall in (10.4, 10.8):
        w.feed(5, wall)
    assert w.stalled_for(10.8) == pytest.approx(1.3)      # looked at all along: a real stall


def test_mission_start_records_and_which_one_resumes():
    from stl_planner.boundary import Rejected, mission_digest, parse_start_record, resumed_start, start_record

    text = SHORT.read_text()
    digest = mission_digest(text)
    assert digest == mission_digest(text) != mission_digest(text + " ")
    rec = parse_start_record(start_record("short_mission", digest, 1, 100.25))
    assert rec == {"mission": "short_mission", "mission_sha256": digest, "seq": 1, "start_s": 100.25}
    other = parse_start_record(start_record("other", mission_digest(text + "#"), 1, 50.0))
    later = parse_start_record(start_record("short_mission", digest, 3, 140.0))
    assert resumed_start([rec, other, later], digest, now=150.0) == 140.0     # the latest start of this text
    assert resumed_start([rec, other, later], digest, now=120.0) == 100.25    # a start after now is not ours
    assert resumed_start([other], digest, now=150.0) is None
    assert resumed_start([rec, later], digest, now=150.0, horizon=24.0) == 140.0
    assert resumed_start([rec, later], digest, now=170.0, horizon=24.0) is None      # both runs are over
    assert resumed_start([rec], digest, now=1.8e9, horizon=24.0) is None             # another clock's
    assert resumed_start([], digest, now=150.0) is None
    for bad in ["", "not json", "[]", '{"mission_sha256": "x", "start_s": 1, "seq": 1, "mission": "m"}',
                start_record("m", digest, 1, 1.0).replace("1.0", "NaN"), '{"start_s": 1.0}']:
        with pytest.raises(Rejected):
            parse_start_record(bad)


def test_verdict_from_the_bounds_over_continuations():
    from stl_planner.boundary import verdict

    assert verdict(0.2, 0.3) == "satisfied"
    assert verdict(-math.inf, -0.1) == "violated" and verdict(-0.2, 0.0) == "violated"
    assert verdict(-math.inf, math.inf) == "undecided" and verdict(0.0, 0.3) == "undecided"


def _ref(stamp=100.0, n=101, start=(0, 0, 0.5), end=(1, 0, 0.5), duration=2.0):
    from mpc_tracker.reference import Reference

    s = np.linspace(0, 1, n)[:, None]
    p = np.asarray(start, float) + s * (np.asarray(end, float) - np.asarray(start, float))
    v = np.tile((np.asarray(end, float) - np.asarray(start, float)) / duration, (n, 1))
    return Reference(stamp, np.linspace(0, duration, n), p, v, np.zeros((n, 3)))


def test_references_the_mpc_must_refuse():
    from mpc_tracker.reference import Reference, ReferenceRejected, check_reference

    ws = dict(workspace_min=(-1.5, -1.5, 0.0), workspace_max=(1.5, 1.5, 2.0),
              velocity=(0.5,) * 3, acceleration=(0.25,) * 3)
    good = _ref()
    assert check_reference(good, 100.5, **ws) is good
    cases = [(_ref(end=(1e6, 1e6, 1e6)), 100.0, "outside the workspace"),
             (_ref(stamp=100.0 + 68 * 365.25 * 86400), 100.0, "in the future"),
             (_ref(stamp=100.0), 110.0, "ended"),
             (_ref(end=(1.0, 0, 0.5), duration=0.1), 100.0, "velocity")]
    for ref, now, words in cases:
        with pytest.raises(ReferenceRejected, match=words):
            check_reference(ref, now, **ws)
    far = _ref(stamp=1e9)
    assert check_reference(far, None, **ws) is far       # no clock yet: stamps are not judged
    with pytest.raises(ReferenceRejected, match="outside"):
        check_reference(_ref(end=(1e6, 0, 0.5)), None, **ws)
    with pytest.raises(ValueError, match="position of point 3"):
        p = np.zeros((5, 3))
        p[3, 0] = math.nan
        Reference(0.0, np.arange(5.0), p, np.zeros((5, 3)), np.zeros((5, 3)))


def test_reference_points_without_transforms_are_not_made_up():
    from mpc_tracker.mpc_node import reference_from_msg

    msg = MultiDOFJointTrajectory()
    for k in range(3):
        pt = MultiDOFJointTrajectoryPoint(time_from_start=Duration(sec=k))
        if k != 1:
            pt.transforms = [Transform()]
        msg.points.append(pt)
    with pytest.raises(ValueError, match="point 1 has no transform"):
        reference_from_msg(msg)


def test_planner_params_on_the_command_line_are_typed_as_declared():
    from stl_planner.mission_runner import parse_planner_params

    assert parse_planner_params(["N=9", "safety_margin=0.1", "spline=rest_to_rest", "k=50"]) == {
        "N": 9, "safety_margin": 0.1, "spline": "rest_to_rest", "k": 50.0}
    assert isinstance(parse_planner_params(["N=9"])["N"], int)
    for bad, words in [("N=abc", "expected an integer"), ("N=9.5", "expected an integer"), ("nope=1", "NAME one of"),
                       ("k=0.5", ">= 1"), ("spline=bogus", "one of")]:
        with pytest.raises(ValueError, match=words):
            parse_planner_params([bad])


def test_stl_mission_documents_its_exit_codes(capsys):
    from stl_planner.mission_runner import EXIT_CODES, main

    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert EXIT_CODES == {"satisfied": 0, "violated": 1, "undecided": 3}
    for line in ("0  satisfied", "1  violated", "3  undecided", "2  error"):
        assert line in out


@pytest.mark.parametrize("altitude, words", [
    ("-1", "--altitude -1.0: a 2D mission flies above the floor, within the MPC's altitude band (0, 2] m"),
    ("0", "--altitude 0.0: a 2D mission flies above the floor"),
    ("3", "--altitude 3.0: a 2D mission flies above the floor, within the MPC's altitude band (0, 2] m"),
    ("nan", "--altitude nan: a 2D mission flies above the floor"),
])
def test_stl_mission_refuses_an_altitude_outside_the_mpcs_band_before_flying(altitude, words, capsys, monkeypatch):
    """`stl-mission many_target_2d --altitude -1` started the vehicle below the floor and flew
    the whole mission with every reference refused by the MPC (outside its workspace), ending
    VIOLATED after 13 s: now a usage error before anything starts."""
    from stl_planner import mission_runner

    monkeypatch.setattr(mission_runner, "run_mission", lambda *a, **k: pytest.fail("flown"))
    with pytest.raises(SystemExit) as exit_:
        mission_runner.main(["many_target_2d", "--altitude", altitude])
    assert exit_.value.code == 2
    assert words in capsys.readouterr().err


# ---------------------------------------------------------------------------- recorded flights
class SyntheticBag:
    """A bag as stl-mission records it, written by hand: poses, planner diagnostics (with the
    mission sequence and start), mission_active and references."""

    def __init__(self, path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.ts = get_typestore(Stores.ROS2_JAZZY)
        self.t = self.ts.types
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns = {}

    def _write(self, topic, msgtype, msg, t):
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.ts)
        self.writer.write(self.conns[topic], int(round(t * 1e9)), self.ts.serialize_cdr(msg, msgtype))

    def header(self, t):
        sec, nsec = divmod(int(round(t * 1e9)), 10 ** 9)
        return self.t["std_msgs/msg/Header"](stamp=self.t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                             frame_id="world")

    def pose(self, t, xyz):
        T = self.t
        msg = T["geometry_msgs/msg/PoseStamped"](header=self.header(t), pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
        self._write("/cf1/pose", "geometry_msgs/msg/PoseStamped", msg, t)

    def planner_diag(self, t, message, **values):
        T = self.t
        status = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name="cf1/planner_node", message=message, hardware_id="cf1",
            values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=str(v)) for k, v in values.items()])
        self._write("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                    T["diagnostic_msgs/msg/DiagnosticArray"](header=self.header(t), status=[status]), t)

    def mission(self, t, text):
        self._write("/cf1/stl_plan/mission_active", "std_msgs/msg/String", self.t["std_msgs/msg/String"](data=text), t)

    def reference(self, t, points):
        T = self.t
        pts = []
        for k, xyz in enumerate(points):
            tr = T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            zero = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                               angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
            sec, nsec = divmod(int(round(k * 0.5e9)), 10 ** 9)
            pts.append(T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
                transforms=[tr], velocities=[zero], accelerations=[zero],
                time_from_start=T["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec)))
        msg = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](header=self.header(t), joint_names=["base_link"],
                                                               points=pts)
        self._write("/cf1/reference_trajectory", "trajectory_msgs/msg/MultiDOFJointTrajectory", msg, t)

    def command(self, t):
        T = self.t
        zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        self._write("/cf1/cmd_vel_legacy", "geometry_msgs/msg/Twist",
                    T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), t)

    def fly(self, t0, t1, path):
        """Poses at 50 Hz from t0 to t1 along `path(t)`."""
        for t in np.arange(t0, t1 + 1e-9, 0.02):
            self.pose(t, path(t))

    def close(self):
        self.writer.close()


def piecewise(*legs):
    """path(t) through (time, (x, y)) waypoints, linear in between, at 0.5 m."""
    times = np.array([t for t, _ in legs])
    xy = np.array([p for _, p in legs], float)

    def path(t):
        return (np.interp(t, times, xy[:, 0]), np.interp(t, times, xy[:, 1]), 0.5)

    return path


def _metrics(bag, mission=None):
    from stl_planner.analysis import flight_metrics, metric_topics, mission_from_bag, read_bag

    topics, first = metric_topics()
    data = read_bag(bag, topics, first)
    return flight_metrics(data, mission or mission_from_bag(data))


def test_a_flight_that_ended_early_is_undecided_not_satisfied(tmp_path, capsys):
    """6 s of the 24 s mission: A visited, hovering in B, never in O. Held at its last pose it
    scores > 0; but G[0,24] !O is not settled by 6 s of data."""
    from stl_planner import analyze as cli

    bag = SyntheticBag(tmp_path / "bag")
    bag.mission(99.9, SHORT.read_text())
    bag.planner_diag(99.9, "mission accepted: short_mission", mission="short_mission", mission_seq=1,
                     mission_start_s="")
    for t in np.arange(100.0, 106.0, 0.2):
        bag.planner_diag(t, "plan accepted", mission="short_mission", mission_seq=1, mission_start_s=100.0,
                         accepted=True, solve_time_ms=1.0, robustness=0.2)
    bag.reference(100.0, [(-1, -1, 0.5), (0, -1, 0.5), (0.6, -1, 0.5), (0.6, 0.5, 0.5)])
    bag.fly(100.0, 106.0, piecewise((100, (-1, -1)), (102, (0, -1)), (103, (0.6, -1)), (105, (0.6, 0.5)),
                                    (110, (0.6, 0.5))))
    bag.close()
    r = _metrics(tmp_path / "bag")
    assert r["verdict"] == "undecided" and r["satisfied"] is False
    assert r["robustness"] > 0                          # the held-pose score, for what it is
    assert r["robustness_worst"] is None and r["robustness_best"] > 0
    assert r["flight_time_s"] == pytest.approx(6.0) and r["time_bound_s"] == 24.0
    assert cli.main([str(tmp_path / "bag"), "--out", str(tmp_path / "figs")]) == 0
    assert "short_mission: undecided" in capsys.readouterr().out


def test_a_run_that_ended_before_the_first_plan_says_so(tmp_path, capsys):
    from stl_planner import analyze as cli
    from stl_planner.mission_runner import print_summary

    bag = SyntheticBag(tmp_path / "bag")
    bag.mission(0.0, SHORT.read_text())
    bag.planner_diag(0.0, "mission accepted: short_mission", mission="short_mission", mission_seq=1,
                     mission_start_s="")
    bag.fly(0.0, 0.1, lambda t: (-1.0, -1.0, 0.5))
    bag.close()
    r = _metrics(tmp_path / "bag")
    assert r["planned"] is False and r["verdict"] == "undecided" and not r["satisfied"]
    assert r["robustness"] is None and "nothing was planned" in r["note"]
    print_summary(dict(r, bag=None, interrupted=True))
    assert "UNDECIDED (nothing was planned" in capsys.readouterr().out
    assert cli.main([str(tmp_path / "bag"), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "metrics.json").is_file()
    assert "nothing was planned" in capsys.readouterr().out


def test_after_a_mission_switch_each_mission_is_judged_from_its_own_start(tmp_path):
    """Mission 1 from t = 100; at 110.2 mission 2 ("F[0,5] B", its own t = 0 at 110.2) takes
    over and B is reached at 113: satisfied from its own start, violated from the first's."""
    second = (SHORT.read_text().replace("name: short_mission", "name: second").replace("horizon: 24", "horizon: 6")
              .replace('spec: "F[0,10] A & F[0,24] B & G[0,24] !O"', 'spec: "F[0,5] B & G[0,5] !O"'))
    bag = SyntheticBag(tmp_path / "bag")
    bag.mission(99.9, SHORT.read_text())
    bag.planner_diag(99.9, "mission accepted: short_mission", mission="short_mission", mission_seq=1, mission_start_s="")
    for t in np.arange(100.0, 110.0, 0.2):
        bag.planner_diag(t, "plan accepted", mission="short_mission", mission_seq=1, mission_start_s=100.0,
                         accepted=True, solve_time_ms=1.0)
    bag.reference(100.0, [(-1, -1, 0.5), (0, -1, 0.5)])
    bag.mission(110.0, second)
    bag.planner_diag(110.0, "mission accepted: second", mission="second", mission_seq=2, mission_start_s="")
    for t in np.arange(110.2, 117.0, 0.2):
        bag.planner_diag(t, "plan accepted", mission="second", mission_seq=2, mission_start_s=110.2,
                         accepted=True, solve_time_ms=1.0)
    bag.reference(110.2, [(0, -1, 0.5), (0.6, -1, 0.5), (0.6, 0.5, 0.5)])
    bag.fly(100.0, 117.0, piecewise((100, (-1, -1)), (103, (0, -1)), (110.2, (0, -1)), (111.2, (0.6, -1)),
                                    (113, (0.6, 0.5)), (120, (0.6, 0.5))))
    bag.close()
    r = _metrics(tmp_path / "bag")
    assert r["mission"] == "second" and r["verdict"] == "satisfied" and r["satisfied"]
    assert r["flight_time_s"] == pytest.approx(117.0 - 110.2)
    first, last = r["missions"]
    assert first["mission"] == "short_mission" and first["verdict"] == "undecided"
    assert first["start_s"] == 100.0 and first["end_s"] == 110.2 and first["flight_time_s"] < 10.2
    assert last["start_s"] == 110.2 and last["end_s"] is None and last["replans"] == 34


def test_mpc_tick_intervals_come_from_the_command_stamps(tmp_path):
    """Commands every 20 ms from the mission start, one of them 100 ms late; commands before
    the start (holding position before the first plan) do not count."""
    bag = SyntheticBag(tmp_path / "bag")
    bag.mission(99.9, SHORT.read_text())
    bag.planner_diag(100.0, "plan accepted", mission="short_mission", mission_seq=1, mission_start_s=100.0,
                     accepted=True, solve_time_ms=1.0)
    bag.reference(100.0, [(-1, -1, 0.5), (0, -1, 0.5)])
    stamps = [95.0, 99.0] + [100.0 + 0.02 * k for k in range(200)]
    stamps = stamps[:120] + [s + 0.08 for s in stamps[120:]]      # the 119th interval is 100 ms
    for t in stamps:
        bag.command(t)
    bag.fly(100.0, 104.0, lambda t: (-1.0, -1.0, 0.5))
    bag.close()
    r = _metrics(tmp_path / "bag")
    assert r["mpc_tick_interval_max_s"] == pytest.approx(0.1)
    assert r["mpc_tick_interval_p99_s"] == pytest.approx(float(np.percentile([0.02] * 198 + [0.1], 99)))
    empty = SyntheticBag(tmp_path / "empty")
    empty.mission(0.0, SHORT.read_text())
    empty.close()
    r = _metrics(tmp_path / "empty")
    assert r["mpc_tick_interval_p99_s"] is None and r["mpc_tick_interval_max_s"] is None


def _truncated_copy(bag, dest, fraction=0.9):
    import shutil

    shutil.copytree(bag, dest)
    mcap = next(dest.glob("*.mcap"))
    size = mcap.stat().st_size
    with open(mcap, "r+b") as handle:
        handle.truncate(int(size * fraction))
    return dest


def test_a_truncated_bag_gives_what_its_readable_chunks_hold(short_flight, tmp_path, capsys):
    """The 24 s flight's bag cut to 90% (its summary and last chunks gone): read what the
    complete chunks hold, say where the data stops, and judge only that (undecided)."""
    from stl_planner import analyze as cli
    from stl_planner.analysis import read_bag

    bag, _, full = short_flight
    cut = _truncated_copy(bag, tmp_path / "cut")
    data = read_bag(cut)
    whole = read_bag(bag)
    t = data.truncated
    assert t is not None and whole.truncated is None
    poses, all_poses = data.get("/cf1/pose"), whole.get("/cf1/pose")
    assert 0 < len(poses) < len(all_poses)
    assert [s for s, _ in poses] == [s for s, _ in all_poses[:len(poses)]]     # what was read is right
    assert t["after_s"] == pytest.approx(max(s for msgs in data.messages.values() for s, _ in msgs) * 1e-9)
    assert t["after_s"] < all_poses[-1][0] * 1e-9
    r = _metrics(cut)
    assert r["bag_truncated_after_s"] == t["after_s"] and full["bag_truncated_after_s"] is None
    assert r["verdict"] == "undecided" and not r["satisfied"]
    assert 0 < r["flight_time_s"] < full["flight_time_s"]
    assert cli.main([str(cut), "--out", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr()
    assert f"warning: {cut} is truncated after t = {t['after_s']:.3f} s" in out.err
    assert "short_mission: undecided" in out.out
    assert (tmp_path / "figs" / "metrics.json").is_file()
    (cut / "metadata.yaml").unlink()                    # a recorder killed before it wrote it
    assert len(read_bag(cut).get("/cf1/pose")) == len(poses)
    assert len(read_bag(next(cut.glob("*.mcap"))).get("/cf1/pose")) == len(poses)


def test_a_bag_cut_before_its_first_chunk_is_still_an_error(short_flight, tmp_path, capsys):
    from stl_planner import analyze as cli
    from stl_planner.analysis import BagError, read_bag

    cut = _truncated_copy(short_flight[0], tmp_path / "cut", fraction=0.001)
    with pytest.raises(BagError, match="cannot read the bag"):
        read_bag(cut)
    assert cli.main([str(cut)]) == 2
    assert "Traceback" not in capsys.readouterr().err


# ---------------------------------------------------------------------------- nodes over DDS
class Probe(Node):
    def __init__(self, context):
        super().__init__("fault_probe", context=context)
        self.diags, self.refs, self.cmds = [], [], []
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 100)
        self.create_subscription(MultiDOFJointTrajectory, "/cf1/reference_trajectory", self.refs.append, 10)
        self.create_subscription(Twist, "/cf1/cmd_vel_legacy", self.cmds.append, 100)
        self.odom = self.create_publisher(Odometry, "/cf1/odom", 10)
        self.mission = self.create_publisher(String, "/cf1/stl_plan/mission", 10)
        self.ref = self.create_publisher(MultiDOFJointTrajectory, "/cf1/reference_trajectory", reference_qos(10))
        self.clock = self.create_publisher(Clock, "/clock", 10)

    def status(self, node):
        """(level, message, values) of the node's last diagnostic."""
        for msg in reversed(list(self.diags)):
            for st in msg.status:
                if st.name == f"cf1/{node}":
                    return st.level, st.message, {kv.key: kv.value for kv in st.values}
        return None, "", {}

    def messages(self, node):
        return [st.message for msg in list(self.diags) for st in msg.status if st.name == f"cf1/{node}"]

    def send_odom(self, xyz, stamp=None):
        self.odom.publish(odometry_msg(stamp if stamp is not None else self.get_clock().now().to_msg(), xyz))


@pytest.mark.timeout(60)
def test_planner_survives_nan_odometry_and_keeps_its_plan():
    from stl_planner.planner_node import PlannerNode

    with Spinner() as ros:
        planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(SHORT)), Parameter("replan_period_s", value=0.1)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0
                 and all(s.get_publisher_count() > 0 for s in probe.subscriptions
                         if s.topic_name == "/cf1/reference_trajectory"), 20, "discovery")
        probe.send_odom((-1.0, -1.0, 0.5))
        wait_for(lambda: probe.refs, 10, "the first plan")
        for bad in [(math.nan, -1.0, 0.5), (-1.0, math.inf, 0.5)]:
            probe.send_odom(bad)
        wait_for(lambda: any(m.startswith("odometry rejected") for m in probe.messages("planner_node")),
                 10, "the rejection on /diagnostics")
        assert "not 3 finite numbers" in next(m for m in probe.messages("planner_node")
                                             if m.startswith("odometry rejected"))
        n = len(probe.refs)
        probe.send_odom((-0.95, -1.0, 0.5))
        wait_for(lambda: len(probe.refs) > n, 10, "planning to go on")
        assert planner.odometry_rejections.count == 2 and planner.guard.count == 0
        assert np.all(np.isfinite(planner.position))
        # the replan's diagnostic may arrive after its reference: wait for it, do not race it
        wait_for(lambda: probe.status("planner_node")[2].get("odometry_rejected") == "2", 10,
                 "the count on /diagnostics")


@pytest.mark.timeout(60)
def test_a_mission_switch_during_a_replan_never_breaks_it(tmp_path):
    """The replan timer used mission_start after a switch had reset it (TypeError); a switch
    landing inside the solve now drops that replan's result."""
    from stl_planner.planner_node import PlannerNode

    with ros_context() as ctx:
        planner = PlannerNode(context=ctx, parameter_overrides=[Parameter("mission", value=str(SHORT)),
                                                                Parameter("resume_wait_s", value=0.0)])
        planner.position = np.array([-1.0, -1.0, 0.5])
        first = planner.online
        second = SHORT.read_text().replace("name: short_mission", "name: second")
        real = first.replan

        def switching_replan(t, position):
            result = real(t, position)
            assert planner.load(second, "test")           # a mission arrives while solving
            return result

        first.replan = switching_replan
        published = []
        planner.ref_pub.publish = published.append
        planner.replan()
        assert planner.mission.name == "second" and planner.mission_start is None and not published
        planner.replan()                                   # the new mission's first plan ...
        assert planner.mission_start is None and not published
        planner.replan()                                   # ... starts it, and is published
        assert planner.mission_start is not None and len(published) == 1
        planner.destroy_node()


@pytest.mark.timeout(60)
def test_the_replan_timer_never_raises_and_logs_a_bug_once(capfd):
    from stl_planner.planner_node import PlannerNode

    with ros_context() as ctx:
        planner = PlannerNode(context=ctx, parameter_overrides=[Parameter("mission", value=str(SHORT)),
                                                                Parameter("resume_wait_s", value=0.0)])
        planner.position = np.array([-1.0, -1.0, 0.5])

        def bug(t, position):
            raise RuntimeError("a bug in the planner")

        planner.online.replan = bug
        timer = next(t for t in planner.timers if t.timer_period_ns == int(0.2e9))
        for _ in range(3):
            timer.callback()                            # what the executor calls
        assert planner.guard.count == 3 and "a bug in the planner" in planner.guard.last
        err = capfd.readouterr().err
        assert err.count("Traceback") == 1 and "internal error in replan timer" in err
        planner.destroy_node()


@pytest.mark.timeout(60)
def test_bad_missions_on_the_topic_and_the_parameter_are_rejected(tmp_path):
    from stl_planner.planner_node import PlannerNode

    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage" * 10)
    with Spinner() as ros:
        planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(SHORT))]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.mission.get_subscription_count() > 0, 20, "discovery")
        result = planner.set_parameters([Parameter("mission", value=str(binary))])[0]
        assert not result.successful and "not UTF-8" in result.reason
        result = planner.set_parameters([Parameter("mission", value=str(tmp_path / "none.yaml"))])[0]
        assert not result.successful and "cannot read" in result.reason
        assert not planner.set_parameters([Parameter("k", value="x")])[0].successful
        assert not planner.set_parameters([Parameter("mission", value=5)])[0].successful
        def refusals():
            return [m for m in probe.messages("planner_node") if m.startswith(("mission rejected", "internal error"))]

        wait_for(lambda: len(refusals()) >= 2, 10, "the two parameter rejections on /diagnostics")
        for text in [SHORT.read_text().replace("planner: {N: 7}", "planner: {N: abc}"),
                     SHORT.read_text().replace("planner: {N: 7}", "planner: {N: -3}"),
                     "\x00\x01 not yaml: [}"]:
            probe.mission.publish(String(data=text))
        wait_for(lambda: len(refusals()) >= 5, 10, "three more refusals")
        assert planner.mission.name == "short_mission"
        assert all("/cf1/stl_plan/mission: " in m for m in refusals()[2:])
        good = SHORT.read_text().replace("name: short_mission", "name: after")
        probe.mission.publish(String(data=good))
        wait_for(lambda: planner.mission.name == "after", 10, "the node still accepting missions")


@pytest.mark.timeout(60)
def test_parameters_of_the_wrong_type(tmp_path):
    from crazyflie_sim.sim_node import SimNode
    from stl_planner.planner_node import PlannerNode
    from ros_common.params import ParameterError

    with ros_context() as ctx:
        planner = PlannerNode(context=ctx, parameter_overrides=[Parameter("mission", value=str(SHORT)),
                                                                Parameter("k", value=50)])
        assert planner.p["k"] == 50.0 and planner.get_parameter("k").type_ == Parameter.Type.DOUBLE
        sim = SimNode(context=ctx, parameter_overrides=[Parameter("initial_position", value=[0, 0, 1]),
                                                        Parameter("autostart", value=False)])
        assert list(sim.get_parameter("initial_position").value) == [0.0, 0.0, 1.0]
        assert list(sim.sim.measure().position) == [0.0, 0.0, 1.0]
        for bad, words in [(Parameter("N", value=9.0), "parameter N"), (Parameter("k", value="abc"), "parameter k"),
                           (Parameter("spline", value="bogus"), "one of")]:
            with pytest.raises(ParameterError, match=words):
                PlannerNode(context=ctx, parameter_overrides=[Parameter("mission", value=str(SHORT)), bad])
        planner.destroy_node()
        sim.destroy_node()
    env = dict(__import__("os").environ, ROS_DOMAIN_ID=str((domain_id() + 31) % 200 + 20),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.run([sys.executable, "-m", "stl_planner.planner_node", "--ros-args", "-p", "k:=abc",
                           "-p", f"mission:={SHORT}"], env=env, cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "parameter k: expected a number" in proc.stderr


def _trajectory_msg(stamp, start, end, duration=4.0, transforms=True):
    return straight_reference(stamp, start, end, duration, transforms)


@pytest.mark.timeout(60)
def test_mpc_refuses_absurd_references_and_keeps_the_last_good_one():
    import threading

    from mpc_tracker.mpc_node import MPCNode

    with Spinner() as ros:
        mpc = ros.add(MPCNode(context=ros.context, parameter_overrides=[Parameter("mission", value=str(SHORT))]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.odom.get_subscription_count() > 0 and probe.ref.get_subscription_count() > 0,
                 20, "discovery")
        stop = threading.Event()

        def stream():
            while not stop.is_set():
                probe.send_odom((0.0, 0.0, 0.5))
                time.sleep(0.02)

        feeder = threading.Thread(target=stream, daemon=True)
        feeder.start()
        try:
            now = probe.get_clock().now().to_msg()
            probe.ref.publish(_trajectory_msg(now, (0, 0, 0.5), (0.5, 0, 0.5)))
            wait_for(lambda: mpc.tracker.reference is not None, 10, "the good reference")
            good = mpc.tracker.reference
            far = Time(sec=now.sec + int(68 * 365.25 * 86400), nanosec=0)
            # the bad odometry first, refused before the references are sent: two topics' messages
            # reach the node in no set order, and the last rejection named below must be a reference's
            probe.send_odom((math.nan, 0.0, 0.5))
            wait_for(lambda: mpc.rejected_odometry == 1, 10, "the odometry's rejection")
            for msg in [_trajectory_msg(now, (0, 0, 0.5), (1e6, 1e6, 1e6)), _trajectory_msg(far, (0, 0, 0.5), (0.5, 0, 0.5)),
                        _trajectory_msg(now, (0, 0, 0.5), (0.5, 0, 0.5), transforms=False),
                        _trajectory_msg(now, (0, 0, 0.5), (math.nan, 0, 0.5))]:
                probe.ref.publish(msg)
            wait_for(lambda: mpc.rejected_references == 4 and mpc.rejected_odometry == 1, 10, "the rejections")
            assert mpc.tracker.reference is good
            wait_for(lambda: any(m.startswith("reference rejected") for m in probe.messages("mpc_node")), 10,
                     "a rejection on /diagnostics")
            n = len(probe.cmds)
            wait_for(lambda: len(probe.cmds) > n + 5 and probe.status("mpc_node")[1] == "tracking", 10, "tracking")
        finally:
            stop.set()
            feeder.join(2)
        values = probe.status("mpc_node")[2]
        assert values["rejected_references"] == "4" and "reference:" in values["last_rejection"]
        assert all(math.isfinite(c.linear.z) for c in probe.cmds)


@pytest.mark.timeout(60)
def test_a_stopped_clock_is_an_error_in_planner_and_mpc():
    """Both on sim time; /clock advances, then stops (the simulator was killed): each says so,
    and the MPC's last word is that, not "tracking"."""
    from mpc_tracker.mpc_node import MPCNode
    from stl_planner.planner_node import PlannerNode

    sim_time = [Parameter("use_sim_time", value=True)]
    with Spinner() as ros:
        ros.add(PlannerNode(context=ros.context, parameter_overrides=sim_time + [Parameter("mission", value=str(SHORT))]))
        mpc = ros.add(MPCNode(context=ros.context, parameter_overrides=sim_time + [
            Parameter("run_on_odometry", value=True), Parameter("mission", value=str(SHORT))]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.clock.get_subscription_count() >= 2 and probe.odom.get_subscription_count() >= 2
                 and probe.ref.get_subscription_count() >= 1, 20, "discovery")
        t = 10.0
        ref_sent = False
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (probe.status("mpc_node")[1] == "tracking" and probe.refs):
            t += 0.02
            stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
            probe.clock.publish(Clock(clock=stamp))
            probe.send_odom((-1.0, -1.0, 0.5), stamp)
            if not ref_sent and t > 10.5:
                probe.ref.publish(_trajectory_msg(stamp, (-1, -1, 0.5), (-0.5, -1, 0.5), duration=30.0))
                ref_sent = True
            time.sleep(0.01)
        assert probe.status("mpc_node")[1] == "tracking" and probe.refs
        # the clock and the odometry stop here
        def mpc_says():
            level, message, _ = probe.status("mpc_node")
            return level == DiagnosticStatus.ERROR and "clock stopped" in message and "no odometry" in message

        wait_for(lambda: mpc_says() and probe.status("planner_node")[0] == DiagnosticStatus.ERROR, 10,
                 "both watchdogs")
        assert "clock stopped" in probe.status("planner_node")[1]
        assert mpc.guard.count == 0


@pytest.mark.timeout(60)
def test_a_restarted_planner_resumes_the_mission_time(tmp_path):
    """Planner A flies SHORT from its start; it is killed (its latched messages go with it) and
    planner B, started with the same mission while the MPC keeps A's recorded start latched,
    resumes that mission time instead of starting again at 0. A planner with another mission
    starts its own at 0."""
    import threading

    from mpc_tracker.mpc_node import MPCNode
    from stl_planner.planner_node import PlannerNode

    def planner(mission=SHORT, wait=10.0):
        return PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("mission", value=str(mission)), Parameter("replan_period_s", value=0.1),
            Parameter("resume_wait_s", value=wait)])

    with Spinner() as ros:
        mpc = ros.add(MPCNode(context=ros.context, parameter_overrides=[Parameter("mission", value=str(SHORT))]))
        probe = ros.add(Probe(ros.context))
        a = ros.add(planner(wait=0.0))
        stop = threading.Event()

        def stream():
            while not stop.is_set():
                probe.send_odom((-1.0, -1.0, 0.5))
                time.sleep(0.02)

        feeder = threading.Thread(target=stream, daemon=True)
        feeder.start()
        try:
            wait_for(lambda: a.mission_start is not None and a.replans > 0, 20, "planner A's first plan")
            start = a.mission_start
            wait_for(lambda: mpc.kept_mission_start, 10, "the MPC keeping the mission start")
            ros.destroy(a)                                  # killed: A's latched samples are gone
            b = ros.add(planner())
            wait_for(lambda: b.mission_start is not None and b.replans > 0, 20, "planner B's first plan")
            assert b.mission_start == start and b.resumed
            wait_for(lambda: probe.status("planner_node")[2].get("mission_resumed") == "True", 10,
                     "B saying so on /diagnostics")
            assert probe.status("planner_node")[2]["mission_start_s"] == repr(start)
            ros.destroy(b)
            another = tmp_path / "another.yaml"
            another.write_text(SHORT.read_text().replace("name: short_mission", "name: another"))
            c = ros.add(planner(another, wait=0.5))
            wait_for(lambda: c.mission_start is not None and c.replans > 0, 20, "planner C's first plan")
            assert c.mission_start > start and not c.resumed
        finally:
            stop.set()
            feeder.join(2)


@pytest.mark.timeout(60)
def test_mission_time_0_is_when_the_first_plan_is_ready_not_when_its_solve_began(monkeypatch):
    """On sim time, the simulated clock moves on while a first plan is solved (the simulator in
    a process of its own, in real time): the door puzzle T=30's 8 s first solve was taken from
    its 30 s and the flight was violated. Here the first solve is held until /clock has moved
    5 s on: the mission starts, and its first reference is stamped, that late or later."""
    import threading

    from stl_planner.online import OnlineReplanner
    from stl_planner.planner_node import PlannerNode

    solving, release = threading.Event(), threading.Event()
    replan = OnlineReplanner.replan

    def held_first_replan(self, now, position):
        if not solving.is_set():
            solving.set()
            assert release.wait(30), "the test never released the first solve"
        return replan(self, now, position)

    monkeypatch.setattr(OnlineReplanner, "replan", held_first_replan)

    def stamp(t):
        return Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))

    with Spinner() as ros:
        planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
            Parameter("use_sim_time", value=True), Parameter("mission", value=str(SHORT)),
            Parameter("replan_period_s", value=0.1), Parameter("resume_wait_s", value=0.0)]))
        probe = ros.add(Probe(ros.context))
        wait_for(lambda: probe.clock.get_subscription_count() > 0 and probe.odom.get_subscription_count() > 0
                 and any(s.get_publisher_count() > 0 for s in probe.subscriptions
                         if s.topic_name == "/cf1/reference_trajectory"), 20, "discovery")
        t = 10.0
        deadline = time.monotonic() + 20
        while not solving.is_set() and time.monotonic() < deadline:
            t += 0.02
            probe.clock.publish(Clock(clock=stamp(t)))
            probe.send_odom((-1.0, -1.0, 0.5), stamp(t))
            time.sleep(0.01)
        assert solving.is_set(), "no first replan"
        t = held = t + 5.0
        probe.clock.publish(Clock(clock=stamp(t)))       # while the solve holds the executor
        release.set()
        deadline = time.monotonic() + 20
        while not probe.refs and time.monotonic() < deadline:
            t += 0.02
            probe.clock.publish(Clock(clock=stamp(t)))
            probe.send_odom((-1.0, -1.0, 0.5), stamp(t))
            time.sleep(0.01)
        assert probe.refs, "no first plan published"
        assert planner.mission_start >= held
        first = probe.refs[0].header.stamp
        assert first.sec + first.nanosec * 1e-9 >= held


@pytest.mark.timeout(60)
def test_stamps_ahead_of_a_clock_held_by_a_replan_are_not_from_the_future():
    """A replan holds the executor, and with it the /clock that moves the node's clock; odometry
    queued meanwhile can be taken first. After the door puzzle's 9 s first plan (real time) that
    odometry was rejected "stamped 9.12 s in the future". Until the clock moves again stamps are
    not judged against it; then a stamp from another clock is rejected as ever."""
    from rclpy.time import Time as RosTime

    from rosutil import odometry_msg
    from stl_planner.planner_node import PlannerNode

    def stamp(t):
        return Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))

    with ros_context() as ctx:
        planner = PlannerNode(context=ctx, parameter_overrides=[
            Parameter("use_sim_time", value=True), Parameter("mission", value=str(SHORT)),
            Parameter("resume_wait_s", value=0.0)])
        try:
            clock = planner.get_clock()
            clock.set_ros_time_override(RosTime(seconds=10.0, clock_type=clock.clock_type))
            planner.on_odometry(odometry_msg(stamp(10.0), (-1.0, -1.0, 0.5)))
            planner.replan()                              # the first plan: its solve held the clock
            planner.on_odometry(odometry_msg(stamp(19.0), (-1.0, -1.0, 0.5)))
            assert planner.odometry_rejections.count == 0, planner.odometry_rejections.last
            clock.set_ros_time_override(RosTime(seconds=19.02, clock_type=clock.clock_type))
            planner.on_odometry(odometry_msg(stamp(100.0), (-1.0, -1.0, 0.5)))
            assert planner.odometry_rejections.count == 1
            assert "in the future" in planner.odometry_rejections.last
        finally:
            planner.destroy_node()


def test_a_callback_cut_short_by_shutdown_is_not_reported_as_a_bug():
    """Ctrl-C shuts the context down while a replan is solving; its publish then fails. That is
    the end of the node, not an internal error to log and publish (publishing fails too)."""
    import rclpy

    from ros_common.node import RCLError, LastLine

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    node = Node("guarded", context=ctx)
    reports = []
    guard = LastLine(node, reports.append)

    @guard.wrap("replan timer")
    def publish_after_shutdown():
        rclpy.try_shutdown(context=ctx)
        raise RCLError("Failed to publish: publisher's context is invalid")

    assert publish_after_shutdown() is None
    assert guard.count == 0 and reports == []
    node.destroy_node()


DRIVER = """
import os, signal, sys, threading, atexit
from stl_planner.planner import SplinePlanner
solve, calls, sent = SplinePlanner.solve, [0], []

def solve_interrupted(self, *args, **kwargs):
    calls[0] += 1
    if calls[0] == 2:
        entered = threading.Event()
        def send():
            entered.wait()
            os.kill(os.getpid(), signal.SIGINT)
            sent.append(True)
        threading.Thread(target=send, daemon=True).start()
        entered.set()
    return solve(self, *args, **kwargs)

SplinePlanner.solve = solve_interrupted
atexit.register(lambda: print("SENT", sent, flush=True))
from stl_planner.planner_node import main
main(sys.argv[1:])
"""


@pytest.mark.timeout(90)
def test_ctrl_c_inside_a_replan_ends_planner_node_cleanly():
    import os

    domain = (domain_id() + 53) % 200 + 20
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, "--ros-args", "-p", f"mission:={SHORT}",
                             "-p", "resume_wait_s:=0.0", "-p", "replan_period_s:=0.1"],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        probe = Node("odometry_source", context=ctx)
        pub = probe.create_publisher(Odometry, "/cf1/odom", 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            msg = Odometry()
            msg.header.stamp = probe.get_clock().now().to_msg()
            msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = -1.0, -1.0, 0.5
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.02)
    finally:
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=30)
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert "SENT [True]" in out, out + err
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "internal error" not in err, err


def test_run_node_exits_cleanly_when_rclpy_already_shut_the_context_down(monkeypatch):
    """Ctrl-C right after start: rclpy's signal handler may shut the context down between
    try_shutdown's check and its call; run_node must still return (exit 0), not raise."""
    import rclpy

    from ros_common import node as ros_main

    real = rclpy.try_shutdown

    def racing(context=None):
        real(context=context)
        raise ros_main.RCLError("failed to shutdown: rcl_shutdown already called on the given context")

    class Interrupted:
        def __init__(self):
            raise KeyboardInterrupt

    monkeypatch.setattr(rclpy, "try_shutdown", racing)
    ros_main.run_node(Interrupted, args=[])


def test_run_node_ends_on_a_sigint_without_raising_it_into_rclpy(capfd):
    """A SIGINT is only noted (no KeyboardInterrupt lands inside rclpy: it left half-made Tasks
    and guard conditions whose __del__ printed tracebacks, or came out of spin() as a
    RuntimeError); the spin loop ends at its next turn, the node is destroyed, the context shut
    down, and the previous SIGINT handler is back."""
    import gc
    import signal

    from ros_common import node as ros_main

    ticks = []

    class InterruptsItself(Node):
        def __init__(self):
            super().__init__("interrupts_itself")
            self.create_timer(0.01, self.tick)

        def tick(self):
            ticks.append(self.context.ok())
            if len(ticks) == 3:
                signal.raise_signal(signal.SIGINT)     # Ctrl-C inside a callback
                ticks.append("went on")                # nothing was raised into the callback

    before = signal.getsignal(signal.SIGINT)
    ros_main.run_node(InterruptsItself, args=[])
    gc.collect()
    assert ticks == [True, True, True, "went on"]     # and no tick after the interrupt
    assert signal.getsignal(signal.SIGINT) is before
    assert "Traceback" not in capfd.readouterr().err


def test_run_node_defers_an_interrupt_that_lands_while_its_executor_is_made(monkeypatch, capfd):
    """Ctrl-C right after a node's first log line landed inside Executor.__init__ (rclpy.spin
    making its global executor): the half-made executor's __del__ printed an AttributeError
    traceback at exit. run_node's handler only notes the interrupt: the executor is made
    whole, the node never spun, and it ends."""
    import gc
    import signal

    from rclpy.executors import SingleThreadedExecutor

    from ros_common import node as ros_main

    class Quiet(Node):
        def __init__(self):
            super().__init__("quiet")

    class InterruptedWhileMade(SingleThreadedExecutor):
        def __init__(self, *args, **kwargs):
            signal.raise_signal(signal.SIGINT)        # run_node's handler: noted only
            super().__init__(*args, **kwargs)

        def spin_once(self, *args, **kwargs):
            spun.append(True)
            super().spin_once(*args, **kwargs)

    spun = []
    monkeypatch.setattr(ros_main, "SingleThreadedExecutor", InterruptedWhileMade)
    ros_main.run_node(Quiet, args=[])
    gc.collect()
    assert not spun and "Traceback" not in capfd.readouterr().err


def test_run_node_ends_cleanly_when_sigterm_shuts_the_context_down_mid_spin(monkeypatch, capfd):
    """rclpy's SIGTERM handler shuts the context down from its own thread; landing between the
    spin loop's check and the wait, spin_once raised RCLError making its timeout timer and the
    node exited 1 with a traceback (seen: `kill -TERM` to a lockstep mpc_node). Here the
    shutdown lands exactly there."""
    from rclpy.executors import SingleThreadedExecutor

    from ros_common import node as ros_main

    spins = []
    real = SingleThreadedExecutor.spin_once

    def spin_once(self, timeout_sec=None):
        spins.append(timeout_sec)
        if len(spins) == 3:
            self.context.shutdown()          # as rclpy's SIGTERM handler does, from elsewhere
        return real(self, timeout_sec=timeout_sec)

    monkeypatch.setattr(SingleThreadedExecutor, "spin_once", spin_once)

    class Idle(Node):
        def __init__(self):
            super().__init__("idle_until_sigterm")

    ros_main.run_node(Idle, args=[])
    assert len(spins) == 3
    assert "Traceback" not in capfd.readouterr().err


HUNG_TEARDOWN = textwrap.dedent("""
    import os, signal, sys, time
    from pathlib import Path
    from rclpy.node import Node
    from ros_common import node as ros_main

    ros_main.TEARDOWN_REPORT_S = 0.2
    log = Path(sys.argv[1])

    class HangsOnDestroy(Node):
        def __init__(self):
            super().__init__("hangs_on_destroy")
            self.create_timer(0.01, lambda: signal.raise_signal(signal.SIGINT))

        def destroy_node(self):
            # hung until the stacks are on stderr (a file here): no race with the report's timer
            deadline = time.monotonic() + 60
            while "in destroy_node" not in log.read_text() and time.monotonic() < deadline:
                time.sleep(0.05)
            super().destroy_node()

    ros_main.run_node(HangsOnDestroy, args=[])
    print("ended", flush=True)
""")


@pytest.mark.timeout(90)
def test_a_node_whose_teardown_hangs_prints_where_before_it_is_killed(tmp_path):
    """A node that does not end after Ctrl-C (seen once in CI: mpc_node under ros2 launch, still
    running 15 s after SIGINT and SIGTERM, and killed without a word) prints every thread's stack
    on stderr once its teardown has taken TEARDOWN_REPORT_S, and goes on ending."""
    log = tmp_path / "stderr.txt"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id()), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with log.open("w") as err:
        done = subprocess.run([sys.executable, "-c", HUNG_TEARDOWN, str(log)], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=err, text=True, timeout=80)
    text = log.read_text()
    assert done.returncode == 0 and done.stdout.strip() == "ended", text
    assert "Timeout (0:00:00.200000)!" in text and "in destroy_node" in text and "in _run_node" in text
