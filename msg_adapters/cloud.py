"""Flagellum centreline ↔ ``sensor_msgs/PointCloud2`` and ``visualization_msgs/Marker``, and
the no-slip wall as a Marker.

The cloud has float32 fields ``x y z`` (m, world frame), ``s`` (arc length, m) and
``fx fy fz`` (force density on the filament, N/m), little-endian, dense, one row. The data is
assigned as ``bytes`` (assigning a numpy array is ~25× slower in rclpy).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Vector3
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from .state import header, pose_msg

__all__ = ["CLOUD_FIELDS", "flagellum_cloud", "cloud_arrays", "flagellum_marker",
           "wall_marker"]

CLOUD_FIELDS = ("x", "y", "z", "s", "fx", "fy", "fz")
_DTYPE = np.dtype([(name, "<f4") for name in CLOUD_FIELDS])


def flagellum_cloud(t: float, points: np.ndarray, s: np.ndarray, force: np.ndarray,
                    frame_id: str = "odom") -> PointCloud2:
    """Centreline points (n, 3), arc length (n,) and force density (n, 3) → PointCloud2."""
    n = len(points)
    rec = np.empty(n, dtype=_DTYPE)
    for i, name in enumerate("xyz"):
        rec[name] = points[:, i]
        rec["f" + name] = force[:, i]
    rec["s"] = s
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate(CLOUD_FIELDS)]
    return PointCloud2(header=header(frame_id, t), height=1, width=n, fields=fields,
                       is_bigendian=False, point_step=_DTYPE.itemsize,
                       row_step=_DTYPE.itemsize * n, data=rec.tobytes(), is_dense=True)


def cloud_arrays(msg: PointCloud2) -> dict[str, np.ndarray]:
    """PointCloud2 with float32 fields → dict of field arrays (any field order and padding)."""
    if msg.is_bigendian:
        raise ValueError("big-endian PointCloud2 is not supported: allowed is_bigendian = false")
    names = [f.name for f in msg.fields]
    dtype = np.dtype({"names": names, "formats": ["<f4"] * len(names),
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    rec = np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)
    return {name: rec[name].astype(float) for name in names}


def flagellum_marker(t: float, points: np.ndarray, frame_id: str = "odom", width: float = 1e-6,
                     ns: str = "flagellum", marker_id: int = 0) -> Marker:
    """Centreline as a LINE_STRIP (``width`` in m) for RViz."""
    return Marker(header=header(frame_id, t), ns=ns, id=marker_id, type=Marker.LINE_STRIP,
                  action=Marker.ADD, scale=Vector3(x=float(width), y=0.0, z=0.0),
                  color=ColorRGBA(r=0.9, g=0.6, b=0.1, a=1.0),
                  points=[Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points])


def wall_marker(t: float, point: np.ndarray, normal: np.ndarray, size: float,
                frame_id: str = "odom", marker_id: int = 0) -> Marker:
    """A no-slip plane through ``point`` with unit ``normal`` as a thin CUBE ``size`` wide
    (m; thickness size/1000, its face on the plane, on the fluid's side) for RViz."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    z = np.array([0.0, 0.0, 1.0])
    axis, c = np.cross(z, n), float(z @ n)  # the rotation taking z to the normal
    if np.linalg.norm(axis) < 1e-12:
        q = (1.0, 0.0, 0.0, 0.0) if c > 0 else (0.0, 1.0, 0.0, 0.0)
    else:
        half = np.arccos(np.clip(c, -1.0, 1.0)) / 2
        a = axis / np.linalg.norm(axis) * np.sin(half)
        q = (float(np.cos(half)), float(a[0]), float(a[1]), float(a[2]))
    thick = size / 1000
    centre = np.asarray(point, float) - 0.5 * thick * n
    return Marker(header=header(frame_id, t), ns="wall", id=marker_id, type=Marker.CUBE,
                  action=Marker.ADD, pose=pose_msg(centre, np.array(q)),
                  scale=Vector3(x=float(size), y=float(size), z=float(thick)),
                  color=ColorRGBA(r=0.6, g=0.6, b=0.7, a=0.5))
