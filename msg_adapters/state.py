"""Swimmer state (numpy, SI units) ↔ geometry_msgs / nav_msgs messages.

Conventions (REP-103/105): positions in metres in the world frame ``odom``, orientation as a
unit quaternion; the twist (U, Ω) is in the body frame ``base_link`` (m/s, rad/s). Quaternions
are ``(w, x, y, z)`` arrays on the numpy side, as in ``superhelix_ros.model.kinematics``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

import numpy as np
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    Transform,
    TransformStamped,
    Twist,
    TwistStamped,
    Vector3,
)
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Header

from .stamps import to_time

__all__ = ["header", "pose_msg", "pose_stamped", "twist_stamped", "odometry", "path", "trail",
           "Trail", "pose_arrays", "transform_stamped"]


def header(frame_id: str, t: float) -> Header:
    """Header stamped with simulation time t (s)."""
    return Header(stamp=to_time(t), frame_id=frame_id)


def pose_msg(x: np.ndarray, q: np.ndarray) -> Pose:
    """Position (3,) in m and quaternion (w, x, y, z) → geometry_msgs/Pose."""
    return Pose(position=Point(x=float(x[0]), y=float(x[1]), z=float(x[2])),
                orientation=Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]),
                                       z=float(q[3])))


def pose_stamped(t: float, x: np.ndarray, q: np.ndarray, frame_id: str = "odom") -> PoseStamped:
    """Body-frame origin and orientation in the world frame."""
    return PoseStamped(header=header(frame_id, t), pose=pose_msg(x, q))


def _twist(u: np.ndarray, w: np.ndarray) -> Twist:
    return Twist(linear=Vector3(x=float(u[0]), y=float(u[1]), z=float(u[2])),
                 angular=Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])))


def twist_stamped(t: float, u: np.ndarray, w: np.ndarray,
                  frame_id: str = "base_link") -> TwistStamped:
    """Body-frame velocity U (m/s) and angular velocity Ω (rad/s)."""
    return TwistStamped(header=header(frame_id, t), twist=_twist(u, w))


def odometry(t: float, x: np.ndarray, q: np.ndarray, u: np.ndarray, w: np.ndarray,
             frame_id: str = "odom", child_frame_id: str = "base_link") -> Odometry:
    """REP-105 odometry: pose in ``frame_id``, twist in ``child_frame_id`` (covariances 0)."""
    msg = Odometry(header=header(frame_id, t), child_frame_id=child_frame_id)
    msg.pose.pose = pose_msg(x, q)
    msg.twist.twist = _twist(u, w)
    return msg


def path(t: float, positions: np.ndarray, frame_id: str = "odom",
         stamps: np.ndarray | None = None) -> Path:
    """Trail of past positions (n, 3) as nav_msgs/Path (identity orientations)."""
    stamps = np.full(len(positions), t) if stamps is None else stamps
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    return trail(t, [pose_stamped(float(s), p, ident, frame_id)
                     for s, p in zip(stamps, positions, strict=True)], frame_id)


def trail(t: float, poses: Iterable[PoseStamped], frame_id: str = "odom") -> Path:
    """nav_msgs/Path of already built poses (a trail kept message by message)."""
    return Path(header=header(frame_id, t), poses=list(poses))


class Trail:
    """The swimmer's recent poses as nav_msgs/Path, built pose by pose: each sample becomes one
    PoseStamped once, so a path message costs no rebuilding of the older poses."""

    def __init__(self, length: int, frame_id: str = "odom") -> None:
        self.frame_id = frame_id
        self._poses: deque[PoseStamped] = deque(maxlen=max(1, length))
        self.length = length

    def resize(self, length: int) -> None:
        """Keep at most ``length`` poses (0: the path stays empty)."""
        if length != self.length:
            self._poses = deque(self._poses, maxlen=max(1, length))
            self.length = length

    def clear(self) -> None:
        """Forget every pose (after a reset)."""
        self._poses.clear()

    def add(self, t: float, x: np.ndarray, q: np.ndarray) -> Path:
        """Append the pose at t (unless the length is 0) and return the Path stamped t."""
        if self.length > 0:
            self._poses.append(pose_stamped(t, x, q, self.frame_id))
        return trail(t, self._poses, self.frame_id)


def pose_arrays(msg: PoseStamped | Odometry) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) and quaternion (w, x, y, z) back from a PoseStamped or Odometry."""
    pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
    p, o = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z]), np.array([o.w, o.x, o.y, o.z])


def transform_stamped(t: float, x: np.ndarray, q: np.ndarray, frame_id: str = "odom",
                      child_frame_id: str = "base_link") -> TransformStamped:
    """The body pose as the ``frame_id → child_frame_id`` transform (for /tf)."""
    return TransformStamped(
        header=header(frame_id, t), child_frame_id=child_frame_id,
        transform=Transform(translation=Vector3(x=float(x[0]), y=float(x[1]), z=float(x[2])),
                            rotation=Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]),
                                                z=float(q[3]))))
