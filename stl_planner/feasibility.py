"""Cheap checks that prove a mission cannot be satisfied, so the planner refuses it at once.

Each check is sound (it only refuses what no trajectory can satisfy with positive robustness)
and says why:

* a start inside an obstacle that an always-avoid conjunct covering t = 0 forbids;
* a start outside every region that a top-level `G[0,b] (R1 | R2 | ...)` keeps the vehicle in;
* a target that a top-level `F[a,b] T` (a <= b_stay) needs, outside the part of that union
  connected to the start: the vehicle cannot leave its connected component of the union
  without leaving the union (boxes connect where their interiors overlap);
* a top-level `F[a,b] T` (or a disjunction of them) whose every target lies inside obstacles
  that always-avoid conjuncts forbid throughout [a, b] (`F[0,10] A & G[0,10] !A`): being
  strictly inside T there means being inside one of those closed boxes.
"""
from __future__ import annotations

from itertools import product

import numpy as np

from . import spec as stl


def _positive_atoms(state) -> list | None:
    """The region names of an atom or a disjunction of atoms; None for anything else."""
    if isinstance(state, stl.Atom):
        return None if state.negated else [state.region]
    if isinstance(state, stl.Or) and all(isinstance(c, stl.Atom) and not c.negated for c in state.children):
        return [c.region for c in state.children]
    return None


def _inside(point, box) -> bool:
    return bool(np.all(point > box.lo) and np.all(point < box.hi))


def _overlap(a, b) -> bool:
    return bool(np.all(np.minimum(a.hi, b.hi) - np.maximum(a.lo, b.lo) > 0))


def _component(names: list, regions: dict, seeds: list) -> set:
    reached, todo = set(seeds), list(seeds)
    while todo:
        here = todo.pop()
        for other in names:
            if other not in reached and _overlap(regions[here], regions[other]):
                reached.add(other)
                todo.append(other)
    return reached


def _covered(box, covers: list) -> bool:
    """Does the union of the closed boxes `covers` contain every interior point of `box`? The
    boxes' faces cut `box` into cells each of which lies wholly inside or outside every cover,
    so the cells' centres decide."""
    if not covers:
        return False
    lo, hi = np.array([c.lo for c in covers]), np.array([c.hi for c in covers])
    cuts = [np.unique(np.clip(np.concatenate([[box.lo[j], box.hi[j]], lo[:, j], hi[:, j]]), box.lo[j], box.hi[j]))
            for j in range(len(box.lo))]
    centres = np.array(list(product(*[(c[1:] + c[:-1]) / 2 for c in cuts])))
    inside = np.all((centres[:, None, :] >= lo) & (centres[:, None, :] <= hi), axis=2)
    return bool(inside.any(axis=1).all())


def _unreachable_targets(task, avoids: list, regions: dict) -> str | None:
    """Why every alternative of `task` (reach tasks of positive atoms) is in forbidden space
    throughout its window, or None."""
    covering = []
    for alt in task.operands("|"):
        wanted = _positive_atoms(alt.state) if isinstance(alt, stl.ReachTask) else None
        if wanted is None:
            return None
        forbidden = list(dict.fromkeys(atom.region for avoid in avoids if avoid.a <= alt.a and alt.b <= avoid.b
                                       for atom in stl.atoms(avoid.state)))
        if not all(_covered(regions[w], [regions[o] for o in forbidden]) for w in wanted):
            return None
        covering.append(f"{', '.join(wanted)} in {', '.join(forbidden)}")
    return f"{task} cannot be met: its targets lie inside obstacles it must avoid then ({'; '.join(covering)})"


def refusal(mission, start) -> str | None:
    """Why no trajectory from `start` can satisfy the mission, or None if no check proves it."""
    start = np.asarray(start, float)
    regions = mission.regions
    frag = mission.fragment
    conjuncts = frag.operands("&")
    for task in conjuncts:
        if stl.is_avoidance(task) and task.a <= 0.0:
            for atom in stl.atoms(task.state):
                if _inside(start, regions[atom.region]):
                    return (f"the start {start.tolist()} is inside {atom.region}, which {task} "
                            "forbids from t = 0")
    for stay in conjuncts:
        if not (isinstance(stay, stl.HoldTask) and stay.a <= 0.0):
            continue
        names = _positive_atoms(stay.state)
        if names is None:
            continue
        seeds = [n for n in names if _inside(start, regions[n])]
        if not seeds:
            return f"the start {start.tolist()} is in none of the regions that {stay} keeps the vehicle in"
        reachable = _component(names, regions, seeds)
        for task in conjuncts:
            alternatives = task.operands("|")
            targets = []
            for alt in alternatives:
                if not (isinstance(alt, stl.ReachTask) and alt.a <= stay.b):
                    break
                wanted = _positive_atoms(alt.state)
                if wanted is None:
                    break
                targets += wanted
            else:
                if targets and not any(_overlap(regions[t], regions[r]) for t in targets for r in reachable):
                    return (f"{task} cannot be met: {stay} keeps the vehicle in {', '.join(sorted(reachable))} "
                            f"(the regions connected to the start), and none of them overlaps "
                            f"{', '.join(dict.fromkeys(targets))}")
    avoids = [task for task in conjuncts if stl.is_avoidance(task)]
    for task in conjuncts:
        reason = _unreachable_targets(task, avoids, regions) if avoids else None
        if reason is not None:
            return reason
    return None
