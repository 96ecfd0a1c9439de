"""The package's programs that run solvers: the three nodes (`ros2 run stl_planner sim_node |
mpc_node | planner_node`), stl-mission and stl-bench, also as `python -m stl_planner.executables PROGRAM
[ARGS]`. Each holds SIGINT before it imports anything, that is before numpy, CasADi or rclpy
start a thread, so that no solver's SIGINT handler can take a Ctrl-C meant for the program
(ros_common.interrupts). `python -m stl_planner.planner_node` (and the others, and `python -m
stl_planner.mission_runner`) still run, but a Ctrl-C landing at the end of a solve can then be
lost. stl-analyze, stl-replay and stl-certify keep Python's SIGINT handling (stl-certify's
HiGHS solve runs in a thread of its own); they import here too, so that a Ctrl-C during their
imports ends them as one later does: one line and exit status 130."""
import importlib
import sys

from ros_common.interrupts import EXIT_INTERRUPTED, hold_sigint


def sim_node():
    hold_sigint()
    from crazyflie_sim.sim_node import main
    main()


def mpc_node():
    hold_sigint()
    from mpc_tracker.mpc_node import main
    main()


def planner_node():
    hold_sigint()
    from stl_planner.planner_node import main
    main()


def fleet_vehicle():
    """A fleet vehicle's nodes in a process of their own (stl_planner/fleet_vehicle.py)."""
    hold_sigint()
    from stl_planner.fleet_vehicle import main
    return main()


def stl_mission():
    hold_sigint()
    from stl_planner.mission_runner import main
    return main()


def stl_bench():
    hold_sigint()
    from stl_planner.bench import main
    return main()


# what a Ctrl-C leaves undone, said by the programs that keep Python's SIGINT handling
LOST_ON_CTRL_C = {"stl-analyze": "metrics.json and the figures not yet written are missing",
                  "stl-replay": "the rest of the bag is not published",
                  "stl-certify": "nothing is proved"}


def interrupted(program: str) -> int:
    """Say that a Ctrl-C ended `program` and what it leaves undone; the exit status to end with."""
    print(f"{program}: interrupted (Ctrl-C); {LOST_ON_CTRL_C[program]}", file=sys.stderr, flush=True)
    return EXIT_INTERRUPTED


def _ended_by_ctrl_c(program: str, module: str, function: str = "main") -> int:
    """module.function() (imported here); a Ctrl-C it lets through, during its imports or
    later, ends it with `interrupted`'s line and exit status 130."""
    try:
        return getattr(importlib.import_module(module), function)()
    except KeyboardInterrupt:
        return interrupted(program)


def stl_analyze():
    """stl-analyze: a Ctrl-C at any moment (its imports, the bag's reading, a figure) ends it
    with one line and exit status 130."""
    return _ended_by_ctrl_c("stl-analyze", "stl_planner.analyze", "command")


def stl_replay():
    return _ended_by_ctrl_c("stl-replay", "stl_planner.replay")


def stl_certify():
    return _ended_by_ctrl_c("stl-certify", "stl_planner.certificate")


PROGRAMS = {"sim_node": sim_node, "mpc_node": mpc_node, "planner_node": planner_node,
            "stl-mission": stl_mission, "stl-bench": stl_bench, "stl-analyze": stl_analyze,
            "stl-replay": stl_replay, "stl-certify": stl_certify, "fleet_vehicle": fleet_vehicle}

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in PROGRAMS:
        sys.exit(f"usage: python -m stl_planner.executables {{{','.join(PROGRAMS)}}} [ARGS]")
    name = sys.argv.pop(1)
    sys.argv[0] = name
    sys.exit(PROGRAMS[name]())
