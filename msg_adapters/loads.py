"""Load messages → numpy (docs/ros.md, "Loads"): ``geometry_msgs/WrenchStamped`` (frame_id
the world or the body frame, N and N·m) and ``sensor_msgs/MagneticField`` (world frame, T).
A message that cannot be applied raises :class:`InputError` with one line saying why."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["InputError", "wrench_from_msg", "field_from_msg", "MAX_FIELD_T"]

#: Largest field a message may carry (T): the strongest laboratory magnets are about 45 T.
MAX_FIELD_T = 100.0


class InputError(ValueError):
    """An input message that is malformed (frame, non-finite values)."""


def _finite(name: str, v) -> np.ndarray:
    out = np.array([v.x, v.y, v.z], dtype=float)
    if not all(math.isfinite(x) for x in out):
        raise InputError(f"{name} {out.tolist()} is not finite: allowed finite numbers")
    return out


def wrench_from_msg(msg, world_frame: str, body_frame: str
                    ) -> tuple[np.ndarray, np.ndarray, str]:
    """(force N, torque N·m, 'lab' or 'body') of a WrenchStamped whose ``header.frame_id`` is
    ``world_frame`` (lab components) or ``body_frame`` (body components); the force acts at
    the body origin."""
    frame = msg.header.frame_id
    frames = {world_frame: "lab", body_frame: "body"}
    if frame not in frames:
        raise InputError(f"wrench frame_id {frame!r} is not known: allowed {world_frame!r} "
                         f"or {body_frame!r}")
    return (_finite("wrench force", msg.wrench.force),
            _finite("wrench torque", msg.wrench.torque), frames[frame])


def field_from_msg(msg, world_frame: str) -> np.ndarray:
    """The field (T, lab components) of a MagneticField in ``world_frame``."""
    if msg.header.frame_id != world_frame:
        raise InputError(f"magnetic field frame_id {msg.header.frame_id!r} is not known: "
                         f"allowed {world_frame!r}")
    field = _finite("magnetic field", msg.magnetic_field)
    strength = math.hypot(*field)
    if strength > MAX_FIELD_T:
        raise InputError(f"magnetic field |B| = {strength:.3g} T is out of range: allowed |B| "
                         f"<= {MAX_FIELD_T:g} T")
    return field
