"""Checks at a node's boundary that every package's nodes need, free of ROS.

(stl_planner.boundary holds the planner's own: odometry, missions, the mission start record.)
"""
from __future__ import annotations

import math

# the longest mission start record (stl_planner.boundary.start_record, JSON on
# /<name>/stl_plan/mission_start) a node reads or keeps: planner_node parses them, mpc_node
# re-latches them for a restarted planner
MAX_START_RECORD_CHARS = 4096


class Watchdog:
    """Says when a value that should keep changing (the simulated clock, a message count) has not
    changed for `timeout_s` of wall time. Nothing is stalled while the value is still at `rest`
    (0: a simulator holds its clock at 0 until the first setpoint; that is not a stopped one)."""

    def __init__(self, timeout_s: float = 1.0, rest=0):
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"watchdog timeout must be a positive number of seconds, got {timeout_s}")
        self.timeout = float(timeout_s)
        self.rest = rest
        self.value = None
        self.changed_at: float | None = None     # wall time of the last change
        self.fed_at: float | None = None         # wall time of the last look at the value
        self.started = False
        self.reported = False                    # the current stall has been reported

    def feed(self, value, wall: float) -> bool:
        """The watched value at wall time `wall`; True if it moves again after a reported stall.
        A look more than the timeout after the one before restarts the wait: the watcher itself
        was held up (a long callback on its executor, which holds up the callbacks that move the
        value too), so it did not see the value stand still. A lockstep fleet on one executor
        reported "no odometry for 2.3 s of wall time" after a vehicle's long first plan."""
        last, self.fed_at = self.fed_at, wall
        if self.value is None:
            self.value, self.changed_at = value, wall
            self.started = value != self.rest
            return False
        if value == self.value:
            if last is not None and wall - last > self.timeout:
                self.changed_at = wall
            return False
        self.started = True
        self.value, self.changed_at = value, wall
        resumed, self.reported = self.reported, False
        return resumed

    def stalled_for(self, wall: float) -> float | None:
        """Seconds of wall time without a change, if more than the timeout; else None."""
        if not self.started or self.changed_at is None:
            return None
        idle = wall - self.changed_at
        return idle if idle > self.timeout else None


# a mission's workspace and limits, for a node that flies missions without planning them
# (mpc_node's `mission`): read by the package registered under this entry point group
# (setup.py: stl_planner.boundary:mission_limits), so the tracker's package needs not import it
MISSION_LIMITS_GROUP = "ros_common.mission_limits"


def mission_limits(name_or_path) -> dict:
    """{"dim", "workspace_min", "workspace_max", "velocity", "acceleration"} of a mission file
    (or shipped name), from the installed reader; its ValueError (MissionError) if the file does
    not load, LookupError if no reader is installed."""
    from importlib.metadata import entry_points

    readers = sorted(entry_points(group=MISSION_LIMITS_GROUP), key=lambda e: e.name)
    if not readers:
        raise LookupError(f"no mission reader is installed (entry point group {MISSION_LIMITS_GROUP}: "
                          f"install the stl_planner package)")
    return readers[0].load()(name_or_path)
