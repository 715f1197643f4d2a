"""Flagellum centreline ↔ ``sensor_msgs/PointCloud2`` and ``visualization_msgs/Marker``.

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

from .state import header

__all__ = ["CLOUD_FIELDS", "flagellum_cloud", "cloud_arrays", "flagellum_marker"]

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

