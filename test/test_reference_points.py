"""The reference as the planner sends it and the MPC reads it (issue 12, "a loop fast enough"):
the points are few (every 0.5 s and on each control point's time) and the MPC's cubic Hermite
interpolation between them gives back the planner's spline itself."""
from types import SimpleNamespace

import numpy as np
import pytest
from geometry_msgs.msg import Transform
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from mpc_tracker.mpc_node import reference_from_msg
from mpc_tracker.reference import Reference, reference_from_cdr
from ros_common.stamps import to_duration, to_time
from stl_planner.ros_messages import HOLD_AFTER_END_S, KNOT_GAP_S, REFERENCE_SPACING_S, plan_times, reference_msg
from stl_planner.splines import CatmullRomSpline

def _cubic(t):
    c = np.array([[0.1, -0.2, 0.05], [0.3, 0.1, -0.02], [-0.04, 0.02, 0.01], [0.002, -0.001, 0.003]])
    p = c[0] + np.outer(t, c[1]) + np.outer(t ** 2, c[2]) + np.outer(t ** 3, c[3])
    v = c[1] + np.outer(2 * t, c[2]) + np.outer(3 * t ** 2, c[3])
    a = 2 * c[2] + np.outer(6 * t, c[3])
    return p, v, a


def test_the_mpc_interpolates_a_cubic_exactly_between_far_points():
    knots = np.arange(0.0, 4.01, 0.5)
    ref = Reference(10.0, knots, *_cubic(knots))
    t = np.arange(0.0, 4.0, 0.02)
    p, v, a = ref.sample(10.0 + t)
    P, V, A = _cubic(t)
    assert np.allclose(p, P, atol=1e-12) and np.allclose(v, V, atol=1e-12) and np.allclose(a, A, atol=1e-12)
    before, _, _ = ref.sample(np.array([9.0]))
    p_after, v_after, a_after = ref.sample(np.array([15.0]))
    assert np.allclose(before, ref.positions[0]) and np.allclose(p_after, ref.positions[-1])
    assert not v_after.any() and not a_after.any()


def test_points_without_velocities_are_interpolated_linearly():
    msg = MultiDOFJointTrajectory()
    for k, x in enumerate((0.0, 1.0)):
        pt = MultiDOFJointTrajectoryPoint(time_from_start=to_duration(float(k)))
        tf = Transform()
        tf.translation.x = x
        pt.transforms = [tf]
        msg.points.append(pt)
    ref = reference_from_msg(msg)
    assert not ref.velocities_given and not ref.accelerations_given
    p, _, _ = ref.sample(np.array([0.25]))
    assert p[0, 0] == pytest.approx(0.25)            # a made-up zero tangent would give 0.156


def _plan(times, points):
    spline = CatmullRomSpline(np.asarray(points, float), np.asarray(times, float))
    return SimpleNamespace(times=spline.times, make_spline=lambda: spline)


def test_a_plan_is_sent_in_few_points_and_read_back_as_the_spline():
    plan = _plan([0.0, 3.0, 7.5, 12.0, 20.0], [(-1, -1), (0.2, -0.8), (0.9, 0.1), (0.1, 0.9), (-0.8, 0.2)])
    t_from = 1.3
    times = plan_times(plan, t_from, REFERENCE_SPACING_S)
    assert np.all(np.diff(times) >= KNOT_GAP_S - 1e-12) and times[0] == t_from
    assert times[-1] == pytest.approx(20.0 + HOLD_AFTER_END_S, abs=REFERENCE_SPACING_S)
    assert len(times) < (20.0 + HOLD_AFTER_END_S - t_from) / REFERENCE_SPACING_S + 2 * 5 + 2
    msg = reference_msg(plan, t_from, to_time(100.0 + t_from), "world", 0.5)
    ref = reference_from_cdr(serialize_message(msg))
    assert np.allclose(ref.sample(100.0 + times)[0], reference_from_msg(msg).sample(100.0 + times)[0])
    # what the MPC samples (every 20 ms) is the spline, but within KNOT_GAP_S of a control point
    t = np.arange(t_from, 22.0, 0.02)
    near = np.min(np.abs(t[:, None] - plan.times[None, :]), axis=1) < 2 * KNOT_GAP_S
    p, v, a = ref.sample(100.0 + t)
    P, V, A = plan.make_spline().evaluate(t)
    assert np.allclose(p[:, :2], P, atol=1e-9) and np.allclose(p[:, 2], 0.5)
    assert np.allclose(v[~near, :2], V[~near], atol=1e-9) and np.allclose(a[~near, :2], A[~near], atol=1e-9)
    assert not v[t > 20.0 + KNOT_GAP_S].any()          # the plan stops at its end: the hold


def test_a_planned_mission_is_read_back_exactly_at_the_shipped_spacing(capsys):
    """bench_loop --spacing on a real first plan (the planner's, not a hand-made spline)."""
    from stl_planner.bench_loop import reference_errors

    from stl_planner.mission import load_mission, missions_dir

    (row,) = reference_errors("many_target_2d", [REFERENCE_SPACING_S])
    assert row["hermite_position_m"] < 1e-6 and row["hermite_velocity_mps"] < 1e-4
    # a reader interpolating linearly is off by at most a_max h^2 / 8 (16 mm at h = 0.5 s)
    a_max = load_mission(missions_dir() / "many_target_2d.yaml").limits.acceleration
    assert row["linear_position_m"] < a_max * REFERENCE_SPACING_S ** 2 / 8
    assert "many_target_2d" in capsys.readouterr().out
