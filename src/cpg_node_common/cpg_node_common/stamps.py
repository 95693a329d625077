"""Stamps at the node edge: builtin_interfaces/Time <-> integer nanoseconds or seconds.

Integer nanoseconds wherever time is compared or stepped (the simulator and the CPG keep
their time so); float seconds only where a core wants them (the controller).
"""
from __future__ import annotations

from builtin_interfaces.msg import Time as TimeMsg

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or Duration: anything with sec, nanosec) -> integer ns."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> TimeMsg:
    """Integer nanoseconds -> builtin_interfaces/Time (nanosec in [0, 1e9))."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nsec)


def stamp_to_s(stamp) -> float:
    """builtin_interfaces/Time -> float seconds, as sec + 1e-9 nanosec."""
    return stamp.sec + 1e-9 * stamp.nanosec
