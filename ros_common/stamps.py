"""builtin_interfaces Time and Duration from and to seconds (message classes only, no rclpy node)."""
from __future__ import annotations

from builtin_interfaces.msg import Duration, Time


def time_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of `t` seconds, to the nearest nanosecond."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)


def to_time(t: float) -> Time:
    sec, nsec = time_parts(t)
    return Time(sec=sec, nanosec=nsec)


def to_seconds(stamp) -> float:
    """builtin_interfaces Time or Duration (or anything with sec and nanosec) in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_duration(t: float) -> Duration:
    sec, nsec = time_parts(t)
    return Duration(sec=sec, nanosec=nsec)
