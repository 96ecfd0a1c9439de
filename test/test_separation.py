"""Fleets in the planner core: other vehicles' plans as moving obstacles (separation.py)."""
import numpy as np
import pytest

from stl_planner.mission import mission_from_yaml
from stl_planner.online import OnlineReplanner
from stl_planner.planner import PlannerOptions, SplinePlanner
from stl_planner.separation import FAR_M, PeerPlan, linearised_peers, min_distance

SWAP = """
name: swap
horizon: 15
start: [-1.0, 0.0]
workspace: {min: [-1.5, -1.5], max: [1.5, 1.5]}
limits: {velocity: 0.5, acceleration: 0.25}
regions:
  G: {min: [0.8, -0.2], max: [1.2, 0.2]}
spec: "F[0,15] G"
"""


def head_on(plan, horizon=15.0):
    """A peer flying the mirror image of `plan` (x -> -x): straight into it, at the same time."""
    times = np.linspace(0.0, horizon, 151)
    flown = plan.make_spline()(np.minimum(times, plan.times[-1]))
    return PeerPlan("cf2", times, flown * np.array([-1.0, 1.0]))


def dense_distance(plan, peers, horizon=15.0):
    times = np.arange(0.0, horizon, 0.01)
    return min_distance(times, plan.make_spline()(np.minimum(times, plan.times[-1])), peers)


def test_peer_plan_interpolates_and_holds_its_ends():
    peer = PeerPlan("cf2", [1.0, 3.0], [[0.0, 0.0], [2.0, 4.0]])
    np.testing.assert_allclose(peer.position_at([0.0, 2.0, 9.0]), [[0, 0], [1, 2], [2, 4]])


@pytest.mark.parametrize("times, positions", [([0.0, 0.0], [[0, 0], [1, 1]]),
                                              ([0.0, 1.0], [[0, 0]]),
                                              ([0.0, 1.0], [[0, np.nan], [1, 1]])])
def test_peer_plan_rejects_bad_input(times, positions):
    with pytest.raises(ValueError, match="peer cf2"):
        PeerPlan("cf2", times, positions)


def test_peer_plan_velocity_is_its_segment_slope_and_zero_outside():
    peer = PeerPlan("cf2", [1.0, 3.0, 4.0], [[0.0, 0.0], [2.0, 4.0], [2.0, 4.0]])
    np.testing.assert_allclose(peer.velocity_at([0.0, 2.0, 3.5, 9.0]), [[0, 0], [1, 2], [0, 0], [0, 0]])


def test_peak_speed_is_the_steepest_segment_the_window_meets():
    peer = PeerPlan("cf2", [0.0, 1.0, 2.0, 4.0], [[0, 0, 5], [1, 0, 5], [1, 0, 9], [1, 1, 9]])
    # in the plane: 1 m/s, at rest, 0.5 m/s; nothing before 0 or after 4 s
    times, half_widths = [0.5, 1.5, 1.5, 3.0, 5.0, -1.0], [0.1, 0.1, 0.6, 0.1, 0.5, 0.5]
    np.testing.assert_allclose(peer.peak_speed(times, half_widths, dim=2), [1.0, 0.0, 1.0, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(peer.peak_speed([1.5], 0.1), [4.0])      # every dimension: the climb


def test_linearised_peers_refuse_more_peers_than_slots_and_fewer_dimensions():
    peer = PeerPlan("cf2", [0.0, 1.0], [[0, 0, 1], [1, 1, 1]])
    values = linearised_peers([peer], [0.5], 3, 2).reshape(2, 1, 8)
    np.testing.assert_allclose(values[0, 0], [0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 0.0, np.sqrt(2.0)])
    np.testing.assert_allclose(values[1, 0], [0.5, FAR_M, FAR_M, FAR_M, 0.0, 0.0, 0.0, 0.0])   # empty slot
    with pytest.raises(ValueError, match="at most 2"):
        linearised_peers([peer, peer, peer], [0.5], 3, 2)
    with pytest.raises(ValueError, match="2D plan beside a 3D"):
        linearised_peers([PeerPlan("cf3", [0.0, 1.0], [[0, 0], [1, 1]])], [0.5], 3, 1)


@pytest.mark.parametrize("timing", ["free", "centripetal"])
def test_head_on_peer_is_passed_at_the_separation(timing):
    mission = mission_from_yaml(SWAP)
    planner = SplinePlanner(mission, PlannerOptions(timing=timing, max_peers=1))
    alone = planner.solve()
    peer = head_on(alone)
    assert dense_distance(alone, [peer]) < 0.3          # flying alone it would hit the peer
    plan = planner.solve(peers=[peer])
    assert plan.ok and plan.robustness > 0
    assert plan.peer_distance >= 0.3
    assert dense_distance(plan, [peer]) >= 0.3 - 1e-3   # judged on the dense spline, not the samples
    again = planner.solve()                             # peers are per solve, not sticky
    assert again.peer_distance == np.inf


def test_a_refined_plan_keeps_the_separation_from_the_peers_of_its_solve(monkeypatch):
    """The refinement with free tangents (planner._refined) ran on a planner of its own that
    kept the peers of its own last solve, none: a fleet vehicle's refined first plan ignored the
    other vehicles' plans. Here every ok plan is refined, from a Catmull-Rom polish."""
    from stl_planner import planner as planner_module

    mission = mission_from_yaml(SWAP)
    planner = SplinePlanner(mission, PlannerOptions(max_peers=1))
    peer = head_on(planner.solve())
    monkeypatch.setattr(planner_module, "REFINE_BELOW", 10.0)
    monkeypatch.setattr(planner, "_polished_with_free_tangents",
                        lambda guess, p, first_duration: planner._failed(p[:planner.d], 0.0, "solver_error: not here"))
    plan = planner.solve(peers=[peer])
    assert plan.refined and plan.ok
    # judged against the peer (inf: solved as if alone)
    assert 0.3 <= plan.peer_distance < np.inf
    assert dense_distance(plan, [peer]) >= 0.3 - 1e-3


def test_a_plan_ending_beside_a_peer_at_rest_is_not_stretched():
    """The separation rows took every peer at the limits' top speed, and the final hover's
    samples are far apart: beside a peer at rest 0.75 m from its goal, a vehicle had to keep
    1.6 m from it there, and its replans stretched the plan (11.3 s to the goal against 7.7 s
    alone) to shorten the hover; the 3-vehicle fleet's plans ended at 38-42 s instead of 16 s.
    A hovering vehicle does not move, and a peer moves at its plan's own speed."""
    mission = mission_from_yaml(SWAP)

    def fly(peers):
        online = OnlineReplanner(mission, PlannerOptions(max_peers=1), solve_deadline_s=10.0)
        online.set_peers(peers)
        position, plan = mission.start, None
        for t in 0.2 * np.arange(6):        # tracked exactly, replanned every 0.2 s
            if plan is not None:
                position = plan.make_spline()(np.array([t]))[0]
            result = online.replan(t, position)
            plan = result.plan if result.accepted else plan
        return plan

    alone = fly([])
    beside = fly([PeerPlan("cf2", [0.0, 15.0], [[1.0, 0.75], [1.0, 0.75]])])
    assert beside.ok and beside.peer_distance >= 0.3
    assert beside.times[-1] <= alone.times[-1] + 1.0
    assert beside.robustness >= alone.robustness - 1e-3


def test_plan_closer_than_the_separation_is_never_ok():
    mission = mission_from_yaml(SWAP)
    planner = SplinePlanner(mission, PlannerOptions(max_peers=1, separation_m=0.3))
    alone = planner.solve()
    # a peer parked on the goal for the whole horizon: no plan can be satisfied and separated
    parked = PeerPlan("cf2", [0.0, 15.0], [[1.0, 0.0], [1.0, 0.0]])
    plan = planner.solve(peers=[parked])
    assert alone.ok and not plan.ok
    assert plan.status.startswith("separation_violated") or plan.robustness <= 0


def test_online_replans_keep_the_separation_and_refuse_extra_peers():
    mission = mission_from_yaml(SWAP)
    online = OnlineReplanner(mission, PlannerOptions(max_peers=1), solve_deadline_s=10.0)
    alone = online.planner.solve()
    peer = head_on(alone)
    online.set_peers([peer])
    first = online.replan(0.0, mission.start)
    assert first.accepted and first.plan.peer_distance >= 0.3
    with pytest.raises(ValueError, match="at most 1"):
        online.set_peers([peer, peer])


def test_with_peers_a_satisfying_but_less_robust_replan_is_dropped(monkeypatch):
    """With peers any satisfying replan was taken, however much less robust than the current
    plan: four fleets' least robust vehicles flew 0.002-0.150 m where the single-vehicle rule
    flies them 0.294-0.295 (online.py). A crowded current plan still loses to a separated one
    (below)."""
    mission = mission_from_yaml(SWAP)
    online = OnlineReplanner(mission, PlannerOptions(max_peers=1), solve_deadline_s=10.0)
    online.set_peers([PeerPlan("cf2", [0.0, 15.0], [[5.0, 5.0], [5.0, 5.0]])])    # far away
    first = online.replan(0.0, mission.start)
    assert first.accepted
    monkeypatch.setattr(online, "predicted_robustness",                           # new plans worse
                        lambda plan, now: 0.2 if plan is first.plan else 0.05)
    second = online.replan(0.2, mission.start)
    assert not second.accepted and second.reason.startswith("worse than the current plan (0.050 < 0.200)")
    assert online.current is first.plan


def test_a_separated_plan_replaces_a_current_plan_that_a_peer_has_made_unsafe(monkeypatch):
    """Two planners in real time each kept their current plan (more robust than the new,
    separated one) after the other's new plan had made it unsafe, and held each other up past
    their deadlines: a crowded current plan now loses to any separated plan."""
    mission = mission_from_yaml(SWAP)
    online = OnlineReplanner(mission, PlannerOptions(max_peers=1), solve_deadline_s=10.0)
    first = online.replan(0.0, mission.start)
    assert first.accepted and online.current_robustness > 0
    monkeypatch.setattr(online, "predicted_robustness",                           # new plans worse
                        lambda plan, now: 0.2 if plan is first.plan else -0.5)
    online.set_peers([PeerPlan("cf2", [0.0, 15.0], [[5.0, 5.0], [5.0, 5.0]])])    # far away
    assert not online.replan(0.2, mission.start).accepted                         # kept: as before
    online.set_peers([head_on(first.plan)])                                       # now in the way
    second = online.replan(0.4, mission.start)
    assert second.accepted and second.plan.peer_distance >= 0.3
