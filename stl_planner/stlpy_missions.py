"""stlpy's own random benchmark, drawn as stlpy draws it: missions this project did not write.

    stl-bench --stlpy-multitarget 200 --seed 0               # seeds 0..199, ours alone
    stl-bench --stlpy-multitarget 200 --seed 0 --peer stlpy  # side by side with stlpy's solver

RandomMultitarget (Kurtz & Lin, stlpy/benchmarks/random_multitarget.py) with the settings of
stlpy's examples/multitarget.py: one 2 m x 2 m obstacle, 5 groups of two 1 m x 1 m targets,
`G[0,T] !O1 & F[0,T] (T1_1 | T1_2) & ... & F[0,T] (T5_1 | T5_2)` with T = 25, start (5, 2), and
issue 9's double-integrator limits (1 m/s, 0.5 m/s^2 per axis). Every box's corner (x, y) is two
uniform(0, 9) draws of numpy's legacy Mersenne-Twister generator seeded with the seed, the
obstacle first, then the targets group by group: stlpy seeds the global generator
(np.random.seed), RandomState(seed) draws the same numbers without touching global state.

Two differences, both stated where the missions are used:
* A box reaching past the workspace (a corner drawn near 9, plus its side) is clipped to the
  workspace, which a mission file requires. Both planners keep the whole trajectory in the
  workspace, so which such a trajectory satisfies is unchanged; only robustness near the
  workspace's edge is measured to the clipped face (never more than before).
* There is no witness (unlike random_missions): stlpy's draws need not be feasible (seed 2 puts
  the start inside the obstacle), so a failure here is not necessarily the planner's; the peer's
  verdict on the same mission is the comparison.

Seed 0 is config/missions/stlpy_random_multitarget.yaml.
"""
from __future__ import annotations

import numpy as np

from .mission import Mission, mission_from_dict
from .random_missions import ACCELERATION, VELOCITY, WORKSPACE_HI, WORKSPACE_LO

FAMILY = "stlpy_multitarget"      # the label of its rows: stlpy_multitarget:<seed>
MISSION_NAME = "stlpy_random_multitarget"   # (the peer runs it with that example's settings)
HORIZON = 25.0
START = (5.0, 2.0)
OBSTACLES, GROUPS, TARGETS_PER_GROUP = 1, 5, 2
OBSTACLE_SIDE, TARGET_SIDE = 2.0, 1.0
CORNER_RANGE = (0.0, 9.0)         # stlpy: np.random.uniform(0, 9) for x, then for y
SEEDS = 2 ** 32                   # numpy's legacy generator takes seeds below this


def random_multitarget(seed: int) -> Mission:
    """stlpy's RandomMultitarget(1, 5, 2, T=25, seed) as a mission (see the module docstring)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < SEEDS:
        raise ValueError(f"seed must be a whole number in [0, 2**32), got {seed!r}")
    draws = np.random.RandomState(int(seed))
    hi = np.asarray(WORKSPACE_HI, float)

    def box(side: float) -> dict:
        corner = np.array([draws.uniform(*CORNER_RANGE), draws.uniform(*CORNER_RANGE)])
        return {"min": corner.tolist(), "max": np.minimum(corner + side, hi).tolist()}

    regions = {f"O{i}": box(OBSTACLE_SIDE) for i in range(1, OBSTACLES + 1)}
    for g in range(1, GROUPS + 1):
        for j in range(1, TARGETS_PER_GROUP + 1):
            regions[f"T{g}_{j}"] = box(TARGET_SIDE)
    T = f"{HORIZON:g}"
    parts = [f"G[0,{T}] !O{i}" for i in range(1, OBSTACLES + 1)]
    parts += [f"F[0,{T}] (" + " | ".join(f"T{g}_{j}" for j in range(1, TARGETS_PER_GROUP + 1)) + ")"
              for g in range(1, GROUPS + 1)]
    document = {"name": MISSION_NAME, "horizon": HORIZON, "start": list(START),
                "workspace": {"min": list(WORKSPACE_LO), "max": list(WORKSPACE_HI)},
                "limits": {"velocity": VELOCITY, "acceleration": ACCELERATION},
                "regions": regions, "spec": " & ".join(parts)}
    return mission_from_dict(document, source=f"{FAMILY}:{seed}")


def random_multitargets(count: int, first_seed: int) -> list[tuple[int, Mission]]:
    """(seed, random_multitarget(seed)) for seeds first_seed .. first_seed + count - 1."""
    return [(seed, random_multitarget(seed)) for seed in range(first_seed, first_seed + count)]
