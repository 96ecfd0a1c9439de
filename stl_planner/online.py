"""Online receding-horizon replanning (thesis section 5.2.1), free of ROS.

* Shrinking horizon: time windows stay in absolute mission time; each replan starts at the
  current mission time t0 with the first control point tied to the current position.
* Warm start from the previous solution; once the vehicle has passed control points their
  slots are dropped and the last point repeated (the thesis's shrinking set of free points).
  The new plan keeps the previous plan's arrival time at the next control point.
* Top-level conjuncts that the flown trajectory has settled (satisfied whatever happens next
  with at least `settle_depth` of robustness, e.g. a target pair visited) are switched off in
  the NLP without rebuilding it; so are ones settled as violated (a missed deadline), which are
  reported.
* When the warm plan and the current one both stop satisfying the formula, the first stage
  (the planner's tours from the current position) is tried once more within the deadline.
* A new plan is accepted only if the solver returned a feasible, uninterrupted iterate
  (planner.INTERRUPTED; any other IPOPT status is judged by what follows) within the deadline and the exact
  robustness of the full mission formula over (flown history + new plan) is positive, or at
  least better than the current plan's; otherwise it is dropped and the current plan stays.
  With peers (fleets, `set_peers`), a current plan that comes closer than the separation to a
  peer's newest plan counts as worse than any separated one.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .mission import Mission
from .planner import NOT_SATISFYING, Plan, PlannerOptions, SplinePlanner
from .robustness import SampledTrajectory, robustness, robustness_bounds
from .separation import SEPARATION_TOLERANCE_M, spline_distance


@dataclass
class ReplanResult:
    accepted: bool
    reason: str                       # "accepted", "first plan", or why it was dropped
    plan: Plan | None
    solve_time: float
    predicted_robustness: float       # exact, mission formula over flown + this plan
    remaining: str                    # the formula still to be satisfied
    settled: dict = field(default_factory=dict)   # conjunct text -> "satisfied" | "violated"
    complete: bool = False            # every conjunct settled: nothing left to plan for


MIN_FIRST_DT = 0.3   # s: never ask to reach the next control point sooner than this
PEAK_TO_MEAN_SPEED = 1.5
# A replan is taken if its predicted robustness (flown history + plan) is at least the current
# plan's, flown on from here, less this. Any satisfying replan was taken, and some were far less
# robust: on stlpy_either_or the prediction sank 0.186 -> 0.106 -> 0.009 over the flight (flown
# 0.015 m). Dropping every less robust one left many_target_3d's replans starting from an ever
# older plan (26 of 103 taken, replan p95 8 -> 29 ms); within 5 mm they go on (122 of 122).
# The 5 mm are a budget, not a tolerance at every replan: what replans taken below the current
# plan gave up adds up until one is taken at least as robust (each replan of many_target_25 came
# out up to 5 mm below the one before and was taken: 0.294 -> 0.276 over eight replans, and the
# mission settled at 20.6 s instead of 15.6 s).
ACCEPT_TOLERANCE_M = 0.005


class OnlineReplanner:
    def __init__(self, mission: Mission, options: PlannerOptions, solve_deadline_s: float = 0.1,
                 check_dt: float = 0.05, settle_depth: float = 0.1, clock=time.perf_counter,
                 should_stop=None):
        """clock: seconds, what a replan's time against solve_deadline_s is measured on (the wall
        clock; planner_node's solve_deadline_clock 'ros' passes its ROS clock). The solve times
        reported are wall time either way. should_stop: asked between the NLP solves of a cold
        solve (SplinePlanner.should_stop), so that a request to stop (planner_node: a held Ctrl-C)
        need not wait for the verified first plan's every candidate and fallback."""
        self.mission = mission
        # no refinement online: a refined plan is another NLP's, which the next replan could
        # not start from (it starts from the current plan's iterate, shifted past its points)
        self.root = SplinePlanner(mission, replace(options, refine=False))
        if should_stop is not None:
            self.root.should_stop = should_stop
        # the planner that replans: the root, or the fallback whose NLP the first plan solves
        # (more points, free tangents), so that the next replan starts from that plan
        self.planner = self.root
        self.deadline = solve_deadline_s
        self.clock = clock
        self.check_dt = check_dt
        self.settle_depth = settle_depth
        self.conjuncts = self.planner.conjuncts
        self._conjunct_formulas = [c.to_formula() for c in self.conjuncts]
        self.settled: dict[int, str] = {}
        self._flown = _FlownPath(self.mission.dim)
        self.current: Plan | None = None
        self._verified = False        # the first plan's verified cold solve has been run
        self.current_robustness = -math.inf
        self.tolerance_spent = 0.0    # of ACCEPT_TOLERANCE_M, since a replan was taken at least as robust
        self.peers: tuple = ()

    def set_peers(self, peers) -> None:
        """Other vehicles' plans (separation.PeerPlan, in this mission's time): the next replans
        keep options.separation_m from them, and a plan that does not is never accepted."""
        peers = tuple(peers)
        if len(peers) > self.planner.opt.max_peers:
            raise ValueError(f"{len(peers)} peers, but the planner was built for at most "
                             f"{self.planner.opt.max_peers} (PlannerOptions.max_peers)")
        self.peers = peers

    @property
    def done(self) -> np.ndarray:
        """The planner's switches: 1 for every settled conjunct."""
        return np.array([float(i in self.settled) for i in range(len(self.conjuncts))])

    def verdicts(self) -> dict:
        return {str(self.conjuncts[i]): v for i, v in self.settled.items()}

    @property
    def build_time(self) -> float:
        return self.root.build_time

    def observe(self, t: float, position) -> None:
        """A flown position (the mission's dimensions) at mission time t; one not after the
        last observed is ignored."""
        self._flown.append(float(t), np.asarray(position, float)[:self.mission.dim])

    def flown(self) -> SampledTrajectory | None:
        return self._flown.trajectory()

    def update_settled(self, now: float) -> None:
        flown = self.flown()
        if flown is None:
            return
        for i, formula in enumerate(self._conjunct_formulas):
            if i in self.settled:
                continue
            worst, best = robustness_bounds(formula, flown, self.mission.regions, now, dt=self.check_dt)
            # satisfied for good once deep enough (or as deep as it can still get): switching a
            # conjunct off at its first, grazing entry would leave its robustness near zero
            if worst > 0 and (worst >= self.settle_depth or worst >= best - 1e-9):
                self.settled[i] = "satisfied"
            elif best < 0:
                self.settled[i] = "violated"

    def remaining(self) -> str:
        parts = [str(c) for i, c in enumerate(self.conjuncts) if i not in self.settled]
        parts += [str(t) for t in self.planner.avoid]
        return " & ".join(parts) if parts else "(nothing: every conjunct is settled)"

    def combined(self, plan: Plan, now: float):
        """Flown history up to now, then the plan."""
        flown, spline = self.flown(), plan.make_spline()

        def sample(times):
            times = np.asarray(times, float)
            out = spline(times)
            if flown is not None:
                past = times <= now
                out[past] = flown(times[past])
            return out

        return sample

    def _crowded(self, plan: Plan, now: float) -> bool:
        """Whether `plan` comes closer than the separation to a peer's plan from now on."""
        if not self.peers:
            return False
        distance = spline_distance(plan.make_spline(), now, self.mission.horizon, self.peers)
        return distance < self.planner.opt.separation_m - SEPARATION_TOLERANCE_M

    def predicted_robustness(self, plan: Plan, now: float) -> float:
        return robustness(self.mission.formula, self.combined(plan, now), self.mission.regions,
                          0.0, self.check_dt)

    def _without_deadline_margin(self, plan: Plan, position, now: float, start_velocity) -> Plan:
        """The first plan solved again (verified, cold) by a planner without the deadline
        margin, when with it no plan satisfies the formula; if that one does, it replaces the
        root and replans go on with it. The margin buys the tracker slack at each deadline, but
        a mission whose tightest deadline leaves less than that has no plan with it: the door
        puzzle T=30 with planner_node's 2 s flew from a plan that missed its goal (-0.31 flown),
        and is satisfied without (0.245 flown, lockstep)."""
        root = SplinePlanner(self.mission, replace(self.root.opt, deadline_margin_s=0.0))
        root.should_stop = self.root.should_stop
        again = root.solve(start=position, t0=now, done=self.done, verify=True,
                           start_velocity=start_velocity, peers=self.peers)
        if not again.ok:
            return plan
        self.root = self.planner = root
        return again

    def replan(self, now: float, position) -> ReplanResult:
        position = np.asarray(position, float)[:self.mission.dim]
        self.observe(now, position)
        self.update_settled(now)
        if self.current is not None and len(self.settled) == len(self.conjuncts):
            # nothing left to gain: replanning would only wander; hover at the last plan's end
            return ReplanResult(False, "mission settled: holding the last plan", self.current, 0.0,
                                self.current_robustness, self.remaining(), self.verdicts(), True)
        start, started = time.perf_counter(), self.clock()
        warm, x0, first_dt = None, None, None
        if self.current is not None and self.planner.owns(self.current):
            times = self.current.times
            # a point due within MIN_FIRST_DT counts as reached: otherwise a point kept at the
            # vehicle's position would be re-timed into the future at every replan, forever
            passed = int(np.searchsorted(times[1:], now + MIN_FIRST_DT, side="right"))
            if passed == 0:
                warm = self.current
            else:
                x0 = self.planner.shifted(self.current, passed)
            if passed + 1 < len(times):       # keep the arrival time at the next point ...
                first_dt = float(times[passed + 1]) - now
                if not self.planner.timing.has_duration_variables:
                    # ... unless the vehicle lags so far behind that catching up would need more
                    # than the speed limit (a Catmull-Rom segment peaks at ~1.5x its mean speed).
                    # Only where that duration is fixed: free timing's NLP holds the limits
                    # itself, and the floor, meant for a segment between cruising neighbours,
                    # stretched a first segment that starts from rest (stlpy_either_or: 4.1 ->
                    # 4.5 s, every later visit late, and the replans from there failed the formula)
                    remaining = float(np.linalg.norm(self.current.control_points[passed + 1] - position))
                    first_dt = max(first_dt, PEAK_TO_MEAN_SPEED * remaining / self.mission.limits.velocity)
        # free timing: start at the velocity the vehicle is tracking, so the new reference
        # continues the current one instead of braking to rest at every replan
        start_velocity = (None if self.current is None
                          else self.current.make_spline().evaluate([now])[1][0])
        # the first plan is a verified cold solve, as stl-bench's: every first-stage candidate
        # and fallback until one satisfies the formula (unverified, only the first candidate is
        # polished: stlpy_either_or flew from a plan at -0.79 whose every replan was worse).
        # Later ones are checked here, over flown history + plan, and must keep the deadline.
        # Once: a mission whose verified solve fails would otherwise pay for every candidate,
        # fallback and stl-certify's proof at each replan until a plan is taken (the door
        # puzzle T=30 with the 2 s deadline margin: 150 replans of 1.7-5 s, never a plan).
        first = self.current is None and not self._verified
        self._verified = self._verified or first
        plan = self.planner.solve(start=position, t0=now, warm=warm, x0=x0, done=self.done,
                                  verify=first, first_duration=first_dt, start_velocity=start_velocity,
                                  peers=self.peers)
        margin = self.root.opt.deadline_margin_s
        # (not after a proof that the mission itself, with its own deadlines, has no solution)
        proved = plan.status.startswith("infeasible")
        if first and not plan.ok and not proved and margin > 0 and not self.root.should_stop():
            plan = self._without_deadline_margin(plan, position, now, start_velocity)
        solve_time, elapsed = time.perf_counter() - start, self.clock() - started
        verdicts = self.verdicts()
        # a verified plan that misses the formula is still feasible: as a first plan it is the
        # best there is, as an unverified one would be ("infeasible: why" is reported, and the
        # next replan, unverified, gives the plan to fly)
        if not (plan.ok or (first and plan.status == NOT_SATISFYING)):
            return ReplanResult(False, f"solver: {plan.status}", plan, solve_time, -math.inf,
                                self.remaining(), verdicts)
        if elapsed > self.deadline and self.current is not None:
            # (a first plan is taken late: there is no other, and the vehicle holds its start)
            return ReplanResult(False, f"missed the {self.deadline * 1e3:.0f} ms deadline", plan,
                                solve_time, -math.inf, self.remaining(), verdicts)
        rho = self.predicted_robustness(plan, now)
        # with peers too, the rule of a single vehicle (below). Any satisfying replan was taken
        # with peers, as it also answers their newest plans: with the separation rows of 25
        # December, the least robust vehicles of two_target_25 and _50 x2, timed_delivery x3 and
        # persistent_surveillance x2 flew 0.002-0.150 m so, and 0.294-0.295 m with this rule
        # (measured once; README "Fleets")
        if self.current is not None:
            # the current plan, flown on from here, is the alternative: a replan is taken only if
            # it is predicted about as robust (ACCEPT_TOLERANCE_M)
            self.current_robustness = self.predicted_robustness(self.current, now)
        if self.current is not None and rho <= 0:
            if self.current_robustness <= 0 and elapsed < 0.5 * self.deadline:
                # the warm plan stopped satisfying the formula, and so did the current one: back
                # to the first stage (its tours from here), within what is left of the deadline
                fresh = self.planner.solve(start=position, t0=now, done=self.done, verify=False,
                                           start_velocity=start_velocity, peers=self.peers)
                solve_time, elapsed = time.perf_counter() - start, self.clock() - started
                if fresh.ok and elapsed <= self.deadline:
                    fresh_rho = self.predicted_robustness(fresh, now)
                    if fresh_rho > rho:
                        plan, rho = fresh, fresh_rho
        if (self.current is not None and rho < self.current_robustness
                and self._crowded(self.current, now)):
            # the current plan comes too close to a peer's newest plan: a separated plan, even a
            # less robust one, beats it (two vehicles each keeping a plan that the other's new
            # plan has made unsafe held each other up until their deadlines passed)
            self.current_robustness = -math.inf
        at_least_as_robust = self.current is None or rho >= self.current_robustness
        given_up = 0.0 if at_least_as_robust else self.current_robustness - rho
        if at_least_as_robust or self.tolerance_spent + given_up <= ACCEPT_TOLERANCE_M:
            self.tolerance_spent = 0.0 if at_least_as_robust else self.tolerance_spent + given_up
            reason = "first plan" if self.current is None else "accepted"
            if self.current is None and self.root.opt.deadline_margin_s < margin:
                reason += (f" (without the {margin:g} s deadline margin: no plan with it satisfies "
                           f"the formula)")
            if elapsed > self.deadline:
                reason += f" (late: {elapsed * 1e3:.0f} ms, the only plan there is)"
            self.current, self.current_robustness = plan, rho
            self.planner = self.root.planner_of(plan) or self.planner
            plan.robustness = rho
            return ReplanResult(True, reason, plan, solve_time, rho, self.remaining(), verdicts)
        return ReplanResult(False, f"worse than the current plan ({rho:.3f} < "
                                   f"{self.current_robustness:.3f})", plan, solve_time, rho,
                            self.remaining(), verdicts)


class _FlownPath:
    """The positions observed so far, in arrays that grow by doubling: every replan reads the
    whole flight (twice), and a list of 5,000 small arrays rebuilt into one each time was 2 %
    of a lockstep many_target_2d flight (py-spy), growing with the flight's length."""

    def __init__(self, dim: int):
        self._times, self._positions, self._count = np.empty(256), np.empty((256, dim)), 0

    def append(self, t: float, position: np.ndarray) -> None:
        if self._count and t <= self._times[self._count - 1]:
            return
        if self._count == len(self._times):
            self._times = np.concatenate([self._times, np.empty_like(self._times)])
            self._positions = np.concatenate([self._positions, np.empty_like(self._positions)])
        self._times[self._count], self._positions[self._count] = t, position
        self._count += 1

    def trajectory(self) -> SampledTrajectory | None:
        if not self._count:
            return None
        return SampledTrajectory(self._times[:self._count], self._positions[:self._count])
