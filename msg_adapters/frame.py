"""One instant of the swimmer (a runtime ``Frame``) → the messages the node publishes.

A frame has ``t`` (s), ``x`` (m), ``q`` (w, x, y, z), body ``u`` (m/s), ``w`` (rad/s), and
optionally ``flagellum`` (points, s, force in the world frame), ``marker_width`` (m), ``trail``
(a path is due) and ``reset`` (the trail restarts). Only message packages are used; ``/tf`` is
built when ``tf2_msgs`` is installed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .cloud import flagellum_cloud, flagellum_marker
from .stamps import clock
from .state import Trail, odometry, pose_stamped, transform_stamped, twist_stamped

try:  # not on PyPI, present on a ROS 2 distro
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

__all__ = ["frame_messages", "HAS_TF"]

HAS_TF = TFMessage is not None


def frame_messages(frame: Any, trail: Trail, *, world: str = "odom", body: str = "base_link",
                   marker_points: int = 100, with_clock: bool = False) -> list[tuple[str, Any]]:
    """``(key, message)`` pairs for a frame: ``pose``, ``twist``, ``odom``, then ``clock``
    (with_clock), ``tf`` (where tf2_msgs exists), ``flagellum`` and ``marker`` (when the frame
    carries the flagellum; the marker keeps ``marker_points`` of its points, ends included),
    ``path`` (when a
    trail sample is due; the trail is cleared first on a reset)."""
    t, x, q = frame.t, frame.x, frame.q
    out: list[tuple[str, Any]] = [
        ("pose", pose_stamped(t, x, q, world)),
        ("twist", twist_stamped(t, frame.u, frame.w, body)),
        ("odom", odometry(t, x, q, frame.u, frame.w, world, body)),
    ]
    if with_clock:
        out.append(("clock", clock(t)))
    if HAS_TF:
        out.append(("tf", TFMessage(transforms=[transform_stamped(t, x, q, world, body)])))
    flag = frame.flagellum
    if flag is not None:
        out.append(("flagellum", flagellum_cloud(t, flag.points, flag.s, flag.force, world)))
        n = len(flag.points)
        idx = np.linspace(0, n - 1, min(marker_points, n)).round().astype(int)
        out.append(("marker", flagellum_marker(t, flag.points[idx], world, frame.marker_width)))
    if frame.reset:
        trail.clear()
    if frame.trail:
        trail.frame_id = world
        out.append(("path", trail.add(t, x, q)))
    return out
