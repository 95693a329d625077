"""QoS for recording: adapt the subscription to the publishers, and describe them as rosbag2 does.

rosbag2 (``rosbag2_storage/qos.cpp``) requests ``reliable`` only if every
publisher offers it, ``transient_local`` only if every publisher offers it,
and leaves deadline and liveliness unspecified; it stores the publishers'
offered profiles as YAML (metadata version 9: policies as strings such as
``keep_last``, ``best_effort``, ``transient_local``; durations as
``{sec, nsec}``). The same rules here.
"""
from __future__ import annotations

from typing import Iterable, List, Sequence

import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

_INFINITE_NS = 0x7FFFFFFFFFFFFFFF


def _duration(d) -> dict:
    ns = int(getattr(d, 'nanoseconds', 0))
    if ns <= 0 or ns >= _INFINITE_NS:
        ns = 0 if ns <= 0 else _INFINITE_NS
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _key(policy) -> str:
    try:
        return policy.short_key
    except (AttributeError, KeyError):
        return 'unknown'


def profile_to_dict(qos: QoSProfile) -> dict:
    """One profile as rosbag2 writes it in ``offered_qos_profiles`` (version 9)."""
    return {
        'history': _key(qos.history),
        'depth': int(qos.depth),
        'reliability': _key(qos.reliability),
        'durability': _key(qos.durability),
        'deadline': _duration(qos.deadline),
        'lifespan': _duration(qos.lifespan),
        'liveliness': _key(qos.liveliness),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def offered_profiles(qos_list: Iterable[QoSProfile]) -> List[dict]:
    return [profile_to_dict(q) for q in qos_list]


def offered_profiles_yaml(profiles: Sequence[dict]) -> str:
    """The MCAP channel metadata value ``offered_qos_profiles`` (a YAML sequence, as text)."""
    if not profiles:
        return ''
    return yaml.safe_dump(list(profiles), default_flow_style=False, sort_keys=False)


def adapt_request_to_offers(offers: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """A subscription QoS that connects to every publisher in ``offers`` and misses none.

    Reliable if all offer reliable, else best effort; transient local if all offer it
    (then latched samples are received), else volatile. Keep-last with ``depth``
    (large, so a burst does not overwrite samples the recorder has not taken yet).
    """
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth)
    if offers and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers):
        qos.reliability = ReliabilityPolicy.RELIABLE
    else:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if offers and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        qos.durability = DurabilityPolicy.VOLATILE
    return qos


def compatible(request: QoSProfile, offers: Sequence[QoSProfile]) -> bool:
    """True if a subscription with ``request`` connects to every publisher in ``offers``."""
    for o in offers:
        if (request.reliability == ReliabilityPolicy.RELIABLE
                and o.reliability != ReliabilityPolicy.RELIABLE):
            return False
        if (request.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and o.durability != DurabilityPolicy.TRANSIENT_LOCAL):
            return False
    return True
