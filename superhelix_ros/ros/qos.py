"""QoS profiles of the swimmer's topics (docs/ros.md "Topics") and their rosbag2 dictionary form.

State: reliable, keep last 10. Point clouds: sensor data (best effort, keep last 5). ``/clock``:
best effort, keep last 1. ``/tf``: reliable, keep last 100. :func:`profile_dict` and
:func:`profile_from_dict` convert to and from the ``offered_qos_profiles`` entries of a bag.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["STATE_QOS", "CLOUD_QOS", "CLOCK_QOS", "TF_QOS", "SERVICE_QOS", "profile_dict",
           "profile_from_dict"]

STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
CLOUD_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST)
#: ``~/pause``, ``~/step``, ``~/reset``: reliable, keep last 1000 (rclpy's default keeps 10 and a
#: burst of 200 calls lost 163 of them; rclpy's parameter services already keep 1000).
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)


def profile_dict(qos: QoSProfile) -> dict[str, Any]:
    """``{history, depth, reliability, durability}`` with rosbag2's lower-case names."""
    return {"history": qos.history.name.lower(), "depth": int(qos.depth),
            "reliability": qos.reliability.name.lower(),
            "durability": qos.durability.name.lower()}


def _policy(enum: type, value: Any, default: Any) -> Any:
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            return enum(value)
        except ValueError:
            return default
    member = enum.__members__.get(str(value).upper())
    if member is None or member.name in ("UNKNOWN", "SYSTEM_DEFAULT", "BEST_AVAILABLE"):
        return default
    return member


def profile_from_dict(entry: Mapping[str, Any]) -> QoSProfile:
    """A publishable profile from an ``offered_qos_profiles`` entry (string or integer enums;
    unknown policies and a depth of 0, as discovered over DDS, fall back to the defaults)."""
    depth = int(entry.get("depth", 10) or 10)
    return QoSProfile(
        depth=depth,
        history=_policy(HistoryPolicy, entry.get("history"), HistoryPolicy.KEEP_LAST),
        reliability=_policy(ReliabilityPolicy, entry.get("reliability"),
                            ReliabilityPolicy.RELIABLE),
        durability=_policy(DurabilityPolicy, entry.get("durability"), DurabilityPolicy.VOLATILE),
    )
