"""Simulation time ↔ ``builtin_interfaces/Time`` (nanosecond-exact split into sec, nanosec),
and the ``rosgraph_msgs/Clock`` message of simulation time."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock

__all__ = ["to_time", "time_from_ns", "from_time", "clock"]


def to_time(seconds: float) -> Time:
    """SI seconds (≥ 0) → Time, rounding to the nearest nanosecond."""
    if not seconds >= 0:
        raise ValueError(f"time = {seconds!r} s is out of range: allowed finite seconds >= 0")
    return time_from_ns(int(round(seconds * 1e9)))


def time_from_ns(ns: int) -> Time:
    """Integer nanoseconds (≥ 0, e.g. an MCAP log time) → Time, exactly."""
    if ns < 0:
        raise ValueError(f"time = {ns} ns is out of range: allowed ns >= 0")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Time) -> float:
    """Time → SI seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock(seconds: float | None = None, ns: int | None = None) -> Clock:
    """``/clock`` message of a time in s (simulation time) or, exactly, in integer ns."""
    return Clock(clock=time_from_ns(ns) if ns is not None else to_time(seconds))
