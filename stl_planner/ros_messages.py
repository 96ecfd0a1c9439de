"""Plans and missions as ROS messages (message classes only; no rclpy node here)."""
from __future__ import annotations

import colorsys

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Transform, Twist
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from mpc_tracker.reference import reference_from_cdr
from rclpy.serialization import deserialize_message
from ros_common.messages import poses_msg
from ros_common.stamps import time_parts, to_seconds

from .boundary import Rejected
from .splines import hull_halfwidths

HOLD_AFTER_END_S = 1.0   # the reference repeats the final point this long after the plan ends
# Reference point spacing the MPC needs (the default of planner_node's sample_period_s): the MPC
# interpolates between points by cubic Hermite (mpc_tracker.reference), exact on a cubic, and
# every control point's time is a point too, so the spacing is not what makes it exact; 0.5 s
# (25 MPC steps, at least 4 points per 2 s horizon) keeps a consumer that interpolates linearly
# within a_max h^2 / 8 = 16 mm of the plan at 0.5 m/s^2 (7 mm measured on many_target_2d), at a
# fourth of the points of 0.1 s (57 instead of 219 for many_target_2d's first plan).
REFERENCE_SPACING_S = 0.5
PATH_SPACING_S = 0.25    # stl_plan/path (RViz)
KNOT_GAP_S = 1e-3        # no two points closer than this (time_from_start is in nanoseconds)


def lift(points: np.ndarray, altitude: float) -> np.ndarray:
    """Mission coordinates (2D or 3D) to world 3D: a 2D mission flies at `altitude`."""
    points = np.atleast_2d(points)
    if points.shape[1] == 3:
        return points
    return np.hstack([points, np.full((len(points), 1), altitude)])


def plan_times(plan, t_from: float, period: float) -> np.ndarray:
    """Mission times of the points sent for a plan from t_from: every `period` to HOLD_AFTER_END_S
    past its end, plus, at each control point's time (where one cubic segment of the spline
    ends and the next begins, its acceleration jumping), a point KNOT_GAP_S before it (the end
    of the one segment) and one on it (the start of the next), so the cubic Hermite
    interpolation of mpc_tracker.reference is exact in between; and the end of the plan and
    KNOT_GAP_S after it (the plan stops there: its last velocity does not carry on)."""
    end = max(float(plan.times[-1]), t_from)
    grid = np.arange(t_from, end + HOLD_AFTER_END_S + 1e-9, period)
    inner = np.asarray(plan.times, float)
    inner = inner[(inner > t_from + 2 * KNOT_GAP_S) & (inner < end)]
    knots = np.concatenate([inner - KNOT_GAP_S, inner, [end, end + KNOT_GAP_S] if end > t_from else []])
    knots = knots[knots < grid[-1] - KNOT_GAP_S]
    if not len(knots):
        return grid
    nearest = np.abs(grid[:, None] - knots[None, :]).min(axis=1)
    keep = nearest > KNOT_GAP_S
    keep[0] = True
    return np.sort(np.concatenate([grid[keep], knots]))


def sample_plan(plan, t_from: float, period: float, altitude: float):
    """Times (mission), positions, velocities, accelerations (world 3D) from t_from to the end
    (at plan_times)."""
    times = plan_times(plan, t_from, period)
    p, v, a = plan.make_spline().evaluate(times)
    if p.shape[1] == 2:
        zeros = np.zeros((len(times), 1))
        p, v, a = lift(p, altitude), np.hstack([v, zeros]), np.hstack([a, zeros])
    return times, p, v, a


def reference_msg(plan, t_from: float, stamp: Time, frame: str, altitude: float,
                  period: float = REFERENCE_SPACING_S) -> MultiDOFJointTrajectory:
    """The plan from mission time t_from (header.stamp = `stamp`, the ROS time of t_from), what
    planner_node publishes: points at plan_times() with position, velocity and acceleration.
    (Built on every replan: the fields are set on the objects each message is made with, from
    Python floats, not through numpy scalars and a second Time per point.)"""
    times, p, v, a = sample_plan(plan, t_from, period, altitude)
    msg = MultiDOFJointTrajectory()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.joint_names = ["base_link"]
    points = []
    for offset, (px, py, pz), (vx, vy, vz), (ax, ay, az) in zip(
            (np.asarray(times, float) - t_from).tolist(), p.tolist(), v.tolist(), a.tolist()):
        pt = MultiDOFJointTrajectoryPoint()
        tf, vel, acc = Transform(), Twist(), Twist()
        translation, linear_v, linear_a = tf.translation, vel.linear, acc.linear
        translation.x, translation.y, translation.z = px, py, pz
        tf.rotation.w = 1.0
        linear_v.x, linear_v.y, linear_v.z = vx, vy, vz
        linear_a.x, linear_a.y, linear_a.z = ax, ay, az
        pt.transforms, pt.velocities, pt.accelerations = [tf], [vel], [acc]
        pt.time_from_start.sec, pt.time_from_start.nanosec = time_parts(offset)
        points.append(pt)
    msg.points = points
    return msg


def path_msg(plan, t_from: float, mission_start: float, frame: str, altitude: float) -> Path:
    """The plan from t_from as a nav_msgs/Path (for RViz), poses stamped in ROS time."""
    times, p, _, _ = sample_plan(plan, t_from, PATH_SPACING_S, altitude)
    return poses_msg(mission_start + t_from, frame, mission_start + times, p)


def _colour(r, g, b, a) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _point(xyz) -> Point:
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def region_markers(mission, frame: str, altitude: float) -> list:
    """The mission's regions as markers, coloured by role (obstacles red, one colour per target
    group): the same for every plan of the mission, so a planner builds them once."""
    markers = []
    roles = mission.region_roles()
    groups = max([g for role, g in roles.values() if role == "target"] + [0]) + 1
    for i, (name, box) in enumerate(mission.regions.items()):
        role, g = roles[name]
        m = Marker(ns="regions", id=i, type=Marker.CUBE, action=Marker.ADD)
        m.header.frame_id = frame
        lo, hi = lift(box.lo, altitude - 0.05)[0], lift(box.hi, altitude + 0.05)[0]
        m.pose.position = _point(0.5 * (lo + hi))
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = map(float, hi - lo)
        if role == "obstacle":
            m.color = _colour(0.9, 0.1, 0.1, 0.6)
        elif role == "target":
            m.color = _colour(*colorsys.hsv_to_rgb((g / groups + 0.15) % 1.0, 0.7, 0.9), 0.4)
        else:
            m.color = _colour(0.6, 0.6, 0.6, 0.3)
        m.text = name
        markers.append(m)
    return markers


def markers_msg(mission, plan, frame: str, altitude: float, regions: list | None = None) -> MarkerArray:
    """A DELETEALL first (so a mission switch, or a plan with fewer segments, leaves nothing old
    in RViz), then the regions (`regions`: region_markers' for this mission, frame and
    altitude, made once; None: made here), control points, and the hull bound (4.1)/(2.48) of
    each spline segment."""
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame
    out.markers.append(clear)
    out.markers.extend(region_markers(mission, frame, altitude) if regions is None else regions)
    pts = lift(plan.control_points, altitude)
    cp = Marker(ns="control_points", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
    cp.header.frame_id = frame
    cp.pose.orientation.w = 1.0
    cp.scale.x = cp.scale.y = cp.scale.z = 0.06
    cp.color = _colour(1.0, 1.0, 1.0, 1.0)
    cp.points = [_point(p) for p in pts]
    out.markers.append(cp)
    if plan.spline in ("catmull_rom", "hermite"):
        # the hulls the planner certified: L/4 hypercubes (centripetal) or Bezier polygons (free
        # and hermite timing)
        if plan.timing == "centripetal":
            points = np.stack([plan.control_points[:-1], plan.control_points[1:]], axis=1)
            h = hull_halfwidths(plan.control_points)
        else:
            points = plan.make_spline().segment_hulls()
            h = np.zeros(len(points))
        for i in range(len(points)):
            out.markers.append(_hull_marker(i, points[i], h[i], frame, altitude))
    return out


def _hull_marker(i, points, h, frame, altitude) -> Marker:
    """The convex hull of the hypercubes of half-side h on a segment's hull points."""
    from itertools import product

    from scipy.spatial import ConvexHull

    d = points.shape[1]
    corners = np.array([q + np.array(s) * h for q in points for s in product((-1, 1), repeat=d)])
    m = Marker(ns="segment_hulls", id=i, action=Marker.ADD)
    m.header.frame_id = frame
    m.pose.orientation.w = 1.0
    m.color = _colour(0.5, 0.5, 0.9, 0.25)
    hull = ConvexHull(corners, qhull_options="QJ")   # joggled: Bezier points may be coplanar
    if d == 2:
        m.type = Marker.LINE_STRIP
        m.scale.x = 0.01
        ring = list(hull.vertices) + [hull.vertices[0]]
        m.points = [_point(p) for p in lift(corners[ring], altitude)]
    else:
        m.type = Marker.TRIANGLE_LIST
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.points = [_point(corners[k]) for simplex in hull.simplices for k in simplex]
    return m


def read_trajectory(raw) -> tuple[str, float, np.ndarray, np.ndarray]:
    """(frame_id, header stamp [s], time_from_start (M,) [s], positions (M, 3)) of a serialised
    trajectory_msgs/MultiDOFJointTrajectory: read from its CDR bytes (mpc_tracker.reference) in
    the planner's own layout, else deserialised. Rejected: non-finite numbers, a point without a
    transform, unordered times."""
    try:
        ref = reference_from_cdr(raw)
    except ValueError as err:            # non-finite values or unordered times, named
        raise Rejected(str(err)) from None
    if ref is not None:
        return ref.frame, ref.stamp, ref.offsets, ref.positions
    msg = deserialize_message(bytes(raw), MultiDOFJointTrajectory)
    if any(not pt.transforms for pt in msg.points):
        raise Rejected("a point has no transform")
    offsets = np.array([to_seconds(pt.time_from_start) for pt in msg.points], float)
    positions = np.array([[pt.transforms[0].translation.x, pt.transforms[0].translation.y,
                           pt.transforms[0].translation.z] for pt in msg.points], float).reshape(-1, 3)
    return msg.header.frame_id, to_seconds(msg.header.stamp), offsets, positions
