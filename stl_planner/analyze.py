"""stl-analyze: figures and metrics of a recorded flight, from the bag alone (no ROS running).

    stl-analyze runs/mt2d                       # figures + metrics.json into runs/mt2d/analysis
    stl-analyze runs/mt2d --mission config/missions/many_target_2d.yaml --out figs
    stl-analyze --compare runs/a runs/b runs/c  # one metrics table across runs

Figures (PNG, matplotlib headless), after thesis Figures 5.6-5.9:
  path.png         the flown path over the mission regions (obstacles red, one colour per
                   target group), with the first plan, its control points and segment hulls;
                   3D missions get a 3D view beside the top-down one
  tracking.png     reference vs flown position per axis over time
  solve_times.png  planner solve time per replan, MPC solve time per tick
  robustness.png   robustness of the mission formula given the flight so far (the worst and
                   best over every continuation) and each plan's predicted robustness

It prints the verdict: satisfied or violated when the flown data settles it, else undecided
(a flight that ended before the formula's time bound). After a mission switch, the mission
flown last is judged from its own start (metrics.json lists every mission in `missions`).
A run that ended before the first plan gets metrics.json and no figures. Where it can fork
(a command: no ROS loaded) a process reads the bag while this one imports matplotlib
(`read_beside`), and then another draws the path and tracking figures beside the metrics
(`beside`). Exit status 0; 2 for a bag or mission it cannot analyse; 130 on Ctrl-C
(stl_planner.executables.stl_analyze).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ros_common.naming import DEFAULT_ROBOT_NAME

from .analysis import (BagData, BagError, diagnostics, flight_metrics, flown_trajectory,
                       mission_from_bag, mission_segments, mission_start, pose_table, read_bag,
                       segment_replans, stamp_s, truncation_warning)
from .mission import MissionError, load_mission
from .robustness import SampledTrajectory, robustness_bounds_along
from ros_common.stamps import to_seconds


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, **margins) -> Path:
    """Write the figure with fixed margins (fractions of its size): tight_layout's measuring
    pass over every tick label was a third of the drawing time. zlib level 3 instead of PIL's
    6: a fifth of a figure's time went into compressing it, for files about a fifth larger."""
    fig.subplots_adjust(**margins)
    fig.savefig(path, dpi=110, pil_kwargs={"compress_level": 3})
    _plt().close(fig)
    return path


def _title(ax, text: str) -> None:
    """A title at the top edge of the axes: placed by hand, as nothing is drawn above these
    axes, matplotlib skips measuring every artist's extent to lift it clear of them."""
    ax.set_title(text, y=1.0)


def _region_colour(role, group, groups):
    import colorsys

    if role == "obstacle":
        return (0.85, 0.1, 0.1)
    if role == "target":
        return colorsys.hsv_to_rgb((group / max(groups, 1) + 0.15) % 1.0, 0.7, 0.9)
    return (0.6, 0.6, 0.6)


def recorded_references(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> list:
    """Every recorded reference as an mpc_tracker.reference.Reference (read from its bytes as the
    MPC reads them; another layout the ordinary way), once per bag; None for one that is no
    valid reference (the MPC refused it too)."""
    from mpc_tracker.reference import Reference, reference_from_cdr

    key = ("references", name)
    if key not in data.cache:
        refs = data.require(f"/{name}/reference_trajectory")
        out = []
        for k in range(len(refs)):
            try:
                ref = reference_from_cdr(refs.raw(k))
                if ref is None:
                    msg = refs[k][1]
                    pts = [p for p in msg.points if p.transforms]
                    xyz = np.array([(p.transforms[0].translation.x, p.transforms[0].translation.y,
                                     p.transforms[0].translation.z) for p in pts]).reshape(len(pts), 3)
                    zeros = np.zeros_like(xyz)
                    offsets = np.array([to_seconds(p.time_from_start) for p in pts])
                    ref = Reference(stamp_s(msg), offsets, xyz, zeros, zeros)
            except BagError:         # (a ValueError too) a corrupted bag, not a refused reference
                raise
            except ValueError:
                ref = None
            out.append(ref)
        data.cache[key] = out
    return data.cache[key]


def active_reference(data: BagData, name: str = DEFAULT_ROBOT_NAME) -> tuple[np.ndarray, np.ndarray]:
    """The reference the MPC was tracking at each moment: each plan's points until the next one."""
    refs = [ref for ref in recorded_references(data, name) if ref is not None]
    times, pos = [np.zeros(0)], [np.zeros((0, 3))]
    for i, ref in enumerate(refs):
        end = refs[i + 1].stamp if i + 1 < len(refs) else np.inf
        t = ref.stamp + ref.offsets
        keep = t < end
        times.append(t[keep])
        pos.append(ref.positions[keep])
    return np.concatenate(times), np.concatenate(pos)


def first_plan(data: BagData, name: str = DEFAULT_ROBOT_NAME):
    """The first plan of the mission flown last (the first reference from its start on), as a
    Reference."""
    start = mission_start(data, name)
    for ref in recorded_references(data, name):
        if ref is not None and ref.stamp >= start - 1e-6:
            return ref
    raise BagError(f"{data.path}: no plan after the start of the last mission")


def first_plan_markers(data: BagData, name: str = DEFAULT_ROBOT_NAME):
    """The first plan's control points and, per segment, the top-down outline of its hull (the
    marker's own ring in 2D; the outline of its triangles' shadow in 3D)."""
    msgs = data.get(f"/{name}/stl_plan/markers")
    if not msgs:
        return np.zeros((0, 3)), []
    refs = recorded_references(data, name) if data.get(f"/{name}/reference_trajectory") else []
    start = mission_start(data, name)
    index = next((k for k, r in enumerate(refs) if r is not None and r.stamp >= start - 1e-6), 0)
    points, outlines = np.zeros((0, 3)), []
    for m in msgs[min(index, len(msgs) - 1)][1].markers:
        pts = np.array([(p.x, p.y, p.z) for p in m.points])
        if m.ns == "control_points":
            points = pts
        elif m.ns == "segment_hulls" and len(pts):
            outline = pts[:, :2] if m.type == m.LINE_STRIP else _shadow(pts[:, :2])   # 2D: a ring
            if outline is not None:
                outlines.append(outline)
    return points, outlines


def _shadow(xy: np.ndarray):
    """The convex outline of points in the plane, in order; None where they are flat (a
    straight segment: nothing to fill)."""
    from scipy.spatial import ConvexHull, QhullError    # 3D missions only: 0.2 s of start-up

    try:
        return xy[ConvexHull(xy).vertices]
    except QhullError:
        return None


def figure_path(data, mission, out: Path, name=DEFAULT_ROBOT_NAME) -> Path:
    plt = _plt()
    roles = mission.region_roles()
    groups = max([g for r, g in roles.values() if r == "target"] + [0]) + 1
    times, flown = flown_trajectory(data, mission, name)
    first_xyz = first_plan(data, name).positions
    cps, hulls = first_plan_markers(data, name)
    three_d = mission.dim == 3
    fig = plt.figure(figsize=(13 if three_d else 7, 6.5))
    ax = fig.add_subplot(1, 2 if three_d else 1, 1)
    for rname, box in mission.regions.items():
        role, g = roles[rname]
        c = _region_colour(role, g, groups)
        ax.add_patch(plt.Rectangle(box.lo[:2], *(box.hi[:2] - box.lo[:2]), color=c, alpha=0.35))
        ax.text(*box.center[:2], rname, ha="center", va="center", fontsize=8)
    for outline in hulls:
        ax.fill(outline[:, 0], outline[:, 1], color=(0.4, 0.4, 0.9), alpha=0.12, lw=0)
    ax.plot(first_xyz[:, 0], first_xyz[:, 1], "--", color="green", lw=1.2, label="first plan")
    if len(cps):
        ax.plot(cps[:, 0], cps[:, 1], "o", color="green", ms=4, label="its control points")
    ax.plot(flown[:, 0], flown[:, 1], color="tab:blue", lw=1.5, label="flown")
    ax.plot(*flown[0, :2], "k^", label="start")
    ws = mission.workspace
    ax.set_xlim(ws.lo[0] - 0.1, ws.hi[0] + 0.1)
    ax.set_ylim(ws.lo[1] - 0.1, ws.hi[1] + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    _title(ax, f"{mission.name}: top-down")
    ax.legend(loc="upper left", fontsize=7)
    if three_d:
        ax3 = fig.add_subplot(1, 2, 2, projection="3d")
        for rname, box in mission.regions.items():
            role, g = roles[rname]
            _box3d(ax3, box, _region_colour(role, g, groups))
        ax3.plot(first_xyz[:, 0], first_xyz[:, 1], first_xyz[:, 2], "--", color="green", lw=1)
        ax3.plot(flown[:, 0], flown[:, 1], flown[:, 2], color="tab:blue", lw=1.5)
        ax3.set_xlabel("x")
        ax3.set_ylabel("y")
        ax3.set_zlabel("z")
        ax3.set_title("3D view")
    return _save(fig, out / "path.png", left=0.07 if three_d else 0.12, right=0.95 if three_d else 0.98, bottom=0.08, top=0.95,
                 wspace=0.1)


_BOX_EDGES = np.array([(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6), (5, 7), (6, 7)])


def _box3d(ax, box, colour):
    """A box's 12 edges as one line broken by NaN rows: a line per edge was 12 artists per box,
    each autoscaling the 3D axes (a third of a 3D path figure's time)."""
    from itertools import product

    corners = np.array(list(product(*zip(box.lo, box.hi))))
    edges = np.full((len(_BOX_EDGES), 3, 3), np.nan)
    edges[:, 0], edges[:, 1] = corners[_BOX_EDGES[:, 0]], corners[_BOX_EDGES[:, 1]]
    xyz = edges.reshape(-1, 3)
    ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=colour, lw=0.8)


def figure_tracking(data, mission, out: Path, name=DEFAULT_ROBOT_NAME) -> Path:
    plt = _plt()
    t0 = mission_start(data, name)
    pt, pp = flown_trajectory(data, mission, name, dims=3)
    rt, rp = active_reference(data, name)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for k, label in enumerate("xyz"):
        axes[k].plot(rt - t0, rp[:, k], "--", color="green", label="reference")
        axes[k].plot(pt, pp[:, k], color="tab:blue", label="flown")
        axes[k].set_ylabel(f"{label} [m]")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("mission time [s]")
    _title(axes[0], "reference vs flown position")
    return _save(fig, out / "tracking.png", left=0.11, right=0.98, bottom=0.08, top=0.95, hspace=0.08)


def figure_solve_times(data, out: Path, name=DEFAULT_ROBOT_NAME) -> Path:
    plt = _plt()
    t0 = mission_start(data, name)
    planner = [(t - t0, d.number("solve_time_ms"), d.get("accepted") == "True")
               for t, d in diagnostics(data, "planner_node", name) if "solve_time_ms" in d]
    mpc = [(t - t0, d.number("solve_time_ms")) for t, d in diagnostics(data, "mpc_node", name)
           if d.get("solver_status")]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    if planner:
        p = np.array(planner)
        a1.plot(p[:, 0], p[:, 1], ".", ms=3, label="replans")
        dropped = p[p[:, 2] == 0]
        if len(dropped):
            a1.plot(dropped[:, 0], dropped[:, 1], "rx", ms=5, label="dropped")
        a1.legend(fontsize=8)
    a1.set_ylabel("planner solve [ms]")
    _title(a1, "solve times")
    if mpc:
        m = np.array(mpc)
        a2.plot(m[:, 0], m[:, 1], ".", ms=2, color="tab:orange")
    a2.set_ylabel("MPC solve [ms]")
    a2.set_xlabel("mission time [s]")
    return _save(fig, out / "solve_times.png", left=0.09, right=0.98, bottom=0.09, top=0.94, hspace=0.08)


def robustness_over_time(data, mission, name=DEFAULT_ROBOT_NAME, step: float = 0.5):
    times, pos = flown_trajectory(data, mission, name)
    flown = SampledTrajectory(times, pos)
    grid = np.arange(0.0, min(times[-1], mission.horizon) + 1e-9, step)
    bounds = robustness_bounds_along(mission.formula, flown, mission.regions, grid, dt=0.05)
    return grid, bounds


def figure_robustness(data, mission, out: Path, name=DEFAULT_ROBOT_NAME) -> Path:
    plt = _plt()
    grid, bounds = robustness_over_time(data, mission, name)
    t0 = mission_start(data, name)
    pred = [(t - t0, d.number("robustness")) for t, d in diagnostics(data, "planner_node", name)
            if d.get("robustness") not in (None, "nan")]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    worst = np.where(np.isfinite(bounds[:, 0]), bounds[:, 0], np.nan)
    best = np.where(np.isfinite(bounds[:, 1]), bounds[:, 1], np.nan)
    ax.plot(grid, worst, color="tab:red", label="worst over continuations (satisfied once > 0)")
    ax.plot(grid, best, color="tab:green", label="best over continuations")
    if pred:
        p = np.array(pred)
        ax.plot(p[:, 0], p[:, 1], ".", ms=3, color="tab:blue", label="each plan's predicted robustness")
    ax.axhline(0, color="k", lw=0.6)
    finite = np.concatenate([worst[np.isfinite(worst)], best[np.isfinite(best)], [0.0]])
    ax.set_ylim(max(finite.min() - 0.1, -1.5), finite.max() + 0.1)
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("robustness [m]")
    _title(ax, f"{mission.name}: robustness of the mission formula along the flight")
    ax.legend(fontsize=8)
    return _save(fig, out / "robustness.png", left=0.09, right=0.98, bottom=0.12, top=0.92)


def analysis_topics(name: str = DEFAULT_ROBOT_NAME) -> set:
    """What analyze reads of vehicle `name`: flight_metrics' topics with every reference (not
    only the first), and the markers."""
    from .analysis import metric_topics

    return metric_topics(name)[0] | {f"/{name}/stl_plan/markers"}


def read_for_analysis(bag, names=(DEFAULT_ROBOT_NAME,)) -> BagData:
    """The bag's messages analyze reads of the vehicles `names`, read in a forked process beside
    the matplotlib import (read_beside), with what both of analyze's processes read decoded
    there: the poses and the planner's statuses."""
    def read_and_decode():
        data = read_bag(bag, set().union(*(analysis_topics(name) for name in names)))
        for name in names:
            if data.get(f"/{name}/pose"):
                pose_table(data, name)
            diagnostics(data, "planner_node", name)
        return data

    return read_beside(read_and_decode, meanwhile=_plt)


def analyze(bag, mission_file=None, out=None, name: str = DEFAULT_ROBOT_NAME, warn=None,
            data: BagData | None = None) -> dict:
    """Figures and metrics.json for one bag; returns the metrics. warn(line): told if the bag
    was cut short (default: printed to stderr). data: the bag already read (read_for_analysis,
    with `name` among its vehicles: a fleet's bag is read once for all of them)."""
    data = read_for_analysis(bag, (name,)) if data is None else data
    mission = load_mission(mission_file) if mission_file else mission_from_bag(data, name)
    recorded = data.get(f"/{name}/stl_plan/mission_active")
    if mission_file and recorded:
        flown_regions = set(mission_from_bag(data, name).regions)
        if set(mission.regions) != flown_regions:
            raise BagError(f"{mission_file} does not match the mission recorded in {bag} "
                           f"(regions {sorted(mission.regions)} vs {sorted(flown_regions)})")
    judged = mission if mission_file else None
    last = mission_segments(data, name, judged)[-1]
    planned = segment_replans(data, last, name) > 0      # else metrics.json and no figures
    drawn = last.mission if not mission_file else mission
    out = Path(out) if out else (Path(bag) if Path(bag).is_dir() else Path(bag).parent) / "analysis"
    out.mkdir(parents=True, exist_ok=True)

    def metrics_and_the_last_figures():
        metrics = flight_metrics(data, judged, name)
        line = truncation_warning(data, metrics["missions"][-1].get("start_s"))
        if line:
            (warn or (lambda text: print(f"stl-analyze: {text}", file=sys.stderr)))(line)
        if planned:
            figure_solve_times(data, out, name)
            figure_robustness(data, drawn, out, name)
        return metrics

    def the_flown_path_figures():
        figure_path(data, drawn, out, name)
        figure_tracking(data, drawn, out, name)

    if planned:     # about half the drawing each (the metrics are the smaller part)
        metrics = beside(the_flown_path_figures, metrics_and_the_last_figures)
    else:
        metrics = metrics_and_the_last_figures()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def _fork_is_safe() -> bool:
    """fork is there, and copies no lock another thread holds: no other Python threads, and no
    ROS loaded (rclpy's threads, and DDS's once it is initialised, e.g. stl-analyze called from
    a test or a node). numpy's BLAS threads are safe: OpenBLAS mends its pool across a fork."""
    import multiprocessing
    import threading

    return ("fork" in multiprocessing.get_all_start_methods() and "rclpy" not in sys.modules
            and threading.active_count() == 1)


def read_beside(read, meanwhile):
    """read() in a forked process while meanwhile() runs here, and read's result (a BagData:
    the messages' bytes and the tables read derived from them, pickled) back: stl-analyze
    imports matplotlib (0.6-0.8 s) while the bag is read and its poses and the planner's
    statuses deserialised, instead of after. read's BagError or MissionError is raised here; any other
    failure prints its traceback (in the child) and raises RuntimeError here. Where a fork is
    unsafe (`_fork_is_safe`), read() only: what meanwhile() prepares is done when needed."""
    if not _fork_is_safe():
        return read()
    return _in_child(read, meanwhile, "reading the bag", result_wanted=True)[1]


def beside(task, body):
    """body() here while task() runs in a forked process: the figures are most of stl-analyze's
    time, and a second core draws half of them beside the metrics. task's BagError or
    MissionError is raised here as the same error once body is done (body's own errors first);
    any other failure of task prints its traceback (in the child) and raises RuntimeError here.
    Where a fork is unsafe (`_fork_is_safe`), task() runs after body()."""
    if not _fork_is_safe():
        result = body()
        task()
        return result
    return _in_child(task, body, "drawing the figures", result_wanted=False)[0]


def _in_child(task, body, what: str, result_wanted: bool):
    """(body(), task()'s result if result_wanted else None), task() in a forked child (`what`
    it does names it if it fails)."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_report_to, args=(send, task, result_wanted), daemon=True)
    child.start()
    send.close()
    try:
        result = body()
        try:
            report = receive.recv()
        except EOFError:     # the child died without a word (a traceback, or a signal)
            report = ("crash", None)
        child.join()
    finally:
        if child.is_alive():
            child.terminate()
            child.join()
        receive.close()
    kind, value = report
    if kind == "interrupted":    # a Ctrl-C reached the child (and most likely this process too)
        raise KeyboardInterrupt
    if kind == "crash":
        raise RuntimeError(f"stl-analyze: {what} failed (exit code {child.exitcode})")
    if kind in ("bag", "mission"):
        raise (BagError if kind == "bag" else MissionError)(value)
    return result, value


def _report_to(send, task, result_wanted: bool):
    """In the forked child: task(), then ("done", its result or None), (kind, message) of a
    bad bag or mission, or ("interrupted", None) after a Ctrl-C."""
    try:
        value = task()
    except BagError as err:
        send.send(("bag", str(err)))
    except MissionError as err:
        send.send(("mission", str(err)))
    except KeyboardInterrupt:
        send.send(("interrupted", None))     # the parent reports it, once
    else:
        send.send(("done", value if result_wanted else None))


def verdict_line(r: dict, upper: bool = False) -> str:
    """`mission: verdict, robustness ...` as stl-analyze (and, upper case, stl-mission) print it."""
    v = r["verdict"].upper() if upper else r["verdict"]
    if not r.get("planned", True) and r.get("note"):
        return f"{r['mission']}: {v} ({r['note']})"
    detail = f"robustness {r['robustness']:.3f} m" if r.get("robustness") is not None else "no robustness"
    if r["verdict"] == "undecided":
        worst, best = r.get("robustness_worst"), r.get("robustness_best")
        detail += (f"; flown {r['flight_time_s']:.1f} s of the formula's {r['time_bound_s']:g} s, "
                   f"worst {'-inf' if worst is None else format(worst, '.3f')}, best "
                   f"{'+inf' if best is None else format(best, '.3f')} over the continuations")
    return f"{r['mission']}: {v}, {detail}"


COMPARE_FIELDS = [("verdict", "{}"), ("satisfied", "{}"), ("robustness", "{:.3f}"), ("min_obstacle_clearance", "{:.3f}"),
                  ("replans", "{}"), ("planner_solve_time_p95_s", "{:.4f}"), ("planner_solve_time_max_s", "{:.4f}"),
                  ("mpc_solve_time_median_s", "{:.5f}"), ("mpc_tick_interval_p99_s", "{:.4f}"),
                  ("rms_tracking_error_m", "{:.4f}"),
                  ("real_time_factor", "{:.2f}")]


def compare(bags, name: str = DEFAULT_ROBOT_NAME) -> list[dict]:
    from .analysis import metric_topics

    rows = []
    topics, first = metric_topics(name)
    for bag in bags:
        data = read_bag(bag, topics, first)
        line = truncation_warning(data)
        if line:
            print(f"stl-analyze: {line}", file=sys.stderr)
        rows.append({"bag": str(bag), **flight_metrics(data, mission_from_bag(data, name), name)})
    return rows


def print_compare(rows, out=None):
    out = out or sys.stdout
    head = ["bag", "mission"] + [f for f, _ in COMPARE_FIELDS]
    table = [head] + [[r["bag"], r["mission"]] + ["-" if r[f] is None else fmt.format(r[f]) for f, fmt in COMPARE_FIELDS]
                      for r in rows]
    widths = [max(len(str(row[i])) for row in table) for i in range(len(head))]
    for row in table:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)), file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="stl-analyze", description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", help="bag directory (or .mcap file); several with --compare")
    ap.add_argument("--mission", help="mission file (default: the one recorded in the bag)")
    ap.add_argument("--out", help="output directory (default: <bag>/analysis)")
    ap.add_argument("--compare", action="store_true", help="one metrics table across the bags")
    args = ap.parse_args(argv)
    try:
        if args.compare:
            print_compare(compare(args.bags))
            return 0
        if len(args.bags) != 1:
            ap.error("give one bag, or --compare with several")
        from .fleet_analysis import analyze_fleet, recorded_fleet
        fleet = recorded_fleet(args.bags[0])
        if fleet is not None:     # several vehicles: each one, and the distances between them
            if args.mission:
                ap.error("--mission: a fleet bag is judged against each vehicle's recorded mission")
            analyze_fleet(args.bags[0], args.out, fleet)
            return 0
        metrics = analyze(args.bags[0], args.mission, args.out)
    except (BagError, MissionError) as err:
        print(f"stl-analyze: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else None
    where = out or ((Path(args.bags[0]) if Path(args.bags[0]).is_dir() else Path(args.bags[0]).parent) / "analysis")
    print(f"{verdict_line(metrics)}; {'figures and ' if metrics['planned'] else ''}metrics.json in {where}")
    return 0


def command() -> int:
    """The stl-analyze command: main() with the garbage collector kept off what lives to the
    exit. What the imports made is never garbage, and the exit frees the rest without Python's
    last collections over it (0.2-0.3 s of a 3 s analysis on this machine)."""
    import gc

    gc.freeze()
    code = main()
    gc.freeze()
    return code


if __name__ == "__main__":
    from stl_planner.executables import stl_analyze

    sys.exit(stl_analyze())
