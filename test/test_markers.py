"""The plan's markers for RViz (planner_node's /<ns>/stl_plan/markers): the regions are made
once per mission (ros_messages.region_markers) and each plan's message is the same as when
they were made with it."""
import numpy as np
import pytest
from visualization_msgs.msg import Marker

from stl_planner.mission import load_mission, resolve_mission
from stl_planner.planner import PlannerOptions, SplinePlanner
from stl_planner.ros_messages import markers_msg, region_markers


@pytest.mark.parametrize("name", ["many_target_2d", "many_target_3d"])
def test_regions_made_once_give_the_markers_made_with_every_plan(name):
    mission = load_mission(resolve_mission(name))
    plan = SplinePlanner(mission, PlannerOptions()).solve()
    regions = region_markers(mission, "world", 0.5)
    assert [m.text for m in regions] == list(mission.regions)
    fresh = markers_msg(mission, plan, "world", 0.5)
    assert markers_msg(mission, plan, "world", 0.5, regions) == fresh
    assert fresh.markers[0].action == Marker.DELETEALL
    hulls = [m for m in fresh.markers if m.ns == "segment_hulls"]
    assert len(hulls) == len(plan.control_points) - 1
    if mission.dim == 2:       # each ring closed, at the flight altitude
        for m in hulls:
            assert m.points[0] == m.points[-1]
            assert np.allclose([p.z for p in m.points], 0.5)
