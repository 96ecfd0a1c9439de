"""The MPC reads the planner's reference straight from its CDR bytes (a 2,500-point plan took
~50 ms to deserialise into Python objects, in the thread of the control timer): the fast path
must give exactly what rclpy's deserialisation + reference_from_msg give, and hand every
message it does not recognise back to that slow path (None), never a wrong reference."""
import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Transform, Twist
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from mpc_tracker.mpc_node import reference_from_msg
from mpc_tracker.reference import reference_from_cdr


def _msg(n, frame="world", joints=("base_link",), seed=0, velocities=True, accelerations=True, stamp=(12, 345)):
    rng = np.random.default_rng(seed)
    msg = MultiDOFJointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame
    msg.joint_names = list(joints)
    for k in range(n):
        pt = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = map(float, rng.normal(size=3))
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = map(float, rng.normal(size=4))
        vel, acc = Twist(), Twist()
        vel.linear.x, vel.linear.y, vel.linear.z = map(float, rng.normal(size=3))
        vel.angular.z = float(rng.normal())
        acc.linear.x, acc.linear.y, acc.linear.z = map(float, rng.normal(size=3))
        pt.transforms = [tf]
        pt.velocities = [vel] if velocities else []
        pt.accelerations = [acc] if accelerations else []
        pt.time_from_start = Duration(sec=k // 50, nanosec=(k % 50) * 20_000_000)
        msg.points.append(pt)
    return msg


def _same(a, b):
    assert a.stamp == b.stamp
    for name in ("offsets", "positions", "velocities", "accelerations"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("frame", ["", "w", "wo", "wor", "worl", "world", "world_frame", "x" * 13])
@pytest.mark.parametrize("joints", [(), ("base_link",), ("a", "bb", "ccc")])
@pytest.mark.parametrize("n", [1, 2, 3, 101])
def test_the_fast_path_reads_what_rclpy_reads(frame, joints, n):
    msg = _msg(n, frame, joints, seed=n + len(frame))
    fast = reference_from_cdr(serialize_message(msg))
    assert fast is not None and fast.frame == frame
    _same(fast, reference_from_msg(msg))


@pytest.mark.parametrize("kwargs", [dict(velocities=False), dict(accelerations=False)])
def test_other_layouts_go_the_slow_way(kwargs):
    assert reference_from_cdr(serialize_message(_msg(5, **kwargs))) is None


def test_several_transforms_per_point_go_the_slow_way():
    msg = _msg(4)
    msg.points[2].transforms = [Transform(), Transform()]
    assert reference_from_cdr(serialize_message(msg)) is None
    msg = _msg(4)
    msg.points[3].transforms = []
    assert reference_from_cdr(serialize_message(msg)) is None     # reference_from_msg names it


def test_bytes_that_are_not_a_whole_message_go_the_slow_way():
    raw = serialize_message(_msg(50))
    for cut in (0, 3, 4, 10, 40, len(raw) // 2, len(raw) - 9):
        assert reference_from_cdr(raw[:cut]) is None
    assert reference_from_cdr(b"\x00\x00" + raw[2:]) is None     # big-endian encapsulation
    assert reference_from_cdr(serialize_message(MultiDOFJointTrajectory())) is None   # no points


def test_non_finite_values_are_refused_as_by_the_slow_path():
    msg = _msg(5)
    msg.points[3].transforms[0].translation.y = float("nan")
    with pytest.raises(ValueError, match="position of point 3"):
        reference_from_cdr(serialize_message(msg))


def test_the_node_reads_other_layouts_the_ordinary_way():
    from mpc_tracker.mpc_node import reference_from_raw

    msg = _msg(6, velocities=False)
    _same(reference_from_raw(serialize_message(msg)), reference_from_msg(msg))
    assert not reference_from_raw(serialize_message(msg)).velocities.any()
    msg = _msg(4)
    msg.points[1].transforms = []
    with pytest.raises(ValueError, match="point 1 has no transform"):
        reference_from_raw(serialize_message(msg))
    _same(reference_from_raw(serialize_message(_msg(30))), reference_from_msg(_msg(30)))
