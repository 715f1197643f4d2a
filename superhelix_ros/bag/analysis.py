"""Analysis of a swimmer bag: numpy arrays of the run, its mean velocities, and a figure.

Works on our bags and on any rosbag2 MCAP with the same message types. Poses come from the
first ``geometry_msgs/PoseStamped`` topic (else ``nav_msgs/Odometry``), body twists from the
first ``geometry_msgs/TwistStamped`` topic (else the odometry twist), the flagellum from the
first ``sensor_msgs/PointCloud2`` topic. Times are the header stamps (simulation time, s).

* mean lab velocity ``(x(t_end) - x(t_0)) / (t_end - t_0)`` from the poses (after the last
  reset, if the stamps jump back);
* mean body-frame U and Ω: time averages (trapezoid rule over the stamps) of the twists;
* lab-frame velocity ``E(q) U`` against time, for the plot (model.md §4, the paper's
  kinematics figure).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from msg_adapters.cloud import cloud_arrays
from msg_adapters.stamps import from_time
from msg_adapters.state import pose_arrays

from ..model.kinematics import quat_to_matrix
from ..pyplot import pyplot
from .errors import BagError
from .reader import decode, message_class, open_bag
from .writer import METADATA_NAME

__all__ = ["BagData", "load", "summarize", "plot"]

POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")
TWIST_TYPES = ("geometry_msgs/msg/TwistStamped", "nav_msgs/msg/Odometry")
CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"


@dataclass
class BagData:
    """Arrays of one run: pose stamps ``t`` (s), ``positions`` (n, 3) m, ``quaternions`` (n, 4)
    ``(w, x, y, z)``; twist stamps ``twist_t``, body ``U`` (m/s) and ``Omega`` (rad/s); the
    flagellum ``clouds`` as (stamp, field arrays); per-topic counts; the stored run metadata."""

    path: Path
    duration: float
    counts: dict[str, int]
    types: dict[str, str]
    run: dict[str, Any]
    t: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    twist_t: np.ndarray
    U: np.ndarray
    Omega: np.ndarray
    clouds: list[tuple[float, dict[str, np.ndarray]]]
    pose_topic: str = ""
    twist_topic: str = ""
    cloud_topic: str = ""
    warnings: list[str] = field(default_factory=list)


def _pick(types: dict[str, str], wanted: tuple[str, ...], given: str | None) -> str:
    if given:
        return given
    for kind in wanted:
        matches = [t for t, ty in types.items() if ty == kind]
        if matches:
            return sorted(matches, key=lambda t: (not t.endswith(kind.split("/")[-1].lower()),
                                                  t))[0]
    return ""


def _run_metadata(records: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in records.items():
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def load(path: str | os.PathLike, pose_topic: str | None = None,
         twist_topic: str | None = None, clouds: str = "last") -> BagData:
    """Read a bag into arrays. ``clouds``: 'last' (one snapshot), 'all' or 'none'."""
    if clouds not in ("last", "all", "none"):
        raise ValueError(f"clouds = {clouds!r} is not allowed: allowed last, all, none")
    bag = open_bag(path)
    warnings = list(bag.warnings)
    types = {t: info["type"] for t, info in bag.topics.items() if not info["skip"]}
    for topic in list(types):
        try:
            message_class(types[topic])
        except BagError as err:
            warnings.append(f"skipped topic {topic}: {err}")
            del types[topic]
    if not types:
        raise BagError(f"{path}: no topic can be decoded ({'; '.join(warnings) or 'no topics'})")
    pose_topic = _pick(types, POSE_TYPES, pose_topic)
    twist_topic = _pick(types, TWIST_TYPES, twist_topic)
    cloud_topic = _pick(types, (CLOUD_TYPE,), None)
    for topic, what in ((pose_topic, "pose"), (twist_topic, "twist")):
        if topic and topic not in types:
            raise BagError(f"{what} topic {topic} is not in {path}: allowed "
                           f"{', '.join(sorted(types)) or 'none'}")
    poses, twists, cloud_msgs = [], [], []
    first = last = None
    bad: dict[str, int] = {}
    for raw in bag.messages([t for t in (pose_topic, twist_topic, cloud_topic) if t]):
        first = raw.log_time if first is None else min(first, raw.log_time)
        last = raw.log_time if last is None else max(last, raw.log_time)
        if raw.topic == cloud_topic and raw.topic not in (pose_topic, twist_topic):
            if clouds == "all":
                cloud_msgs.append(raw)
            elif clouds == "last":
                cloud_msgs = [raw]
            continue
        try:
            msg = decode(raw)
        except BagError:
            bad[raw.topic] = bad.get(raw.topic, 0) + 1
            continue
        if raw.topic == pose_topic:
            poses.append((from_time(msg.header.stamp), *pose_arrays(msg)))
        if raw.topic == twist_topic:
            tw = msg.twist.twist if hasattr(msg.twist, "twist") else msg.twist
            twists.append((from_time(msg.header.stamp),
                           [tw.linear.x, tw.linear.y, tw.linear.z],
                           [tw.angular.x, tw.angular.y, tw.angular.z]))
    warnings += [f"skipped {n} undecodable messages on {t}" for t, n in bad.items()]
    decoded_clouds = []
    for raw in cloud_msgs:
        try:
            msg = decode(raw)
            decoded_clouds.append((from_time(msg.header.stamp), cloud_arrays(msg)))
        except (BagError, ValueError) as err:
            warnings.append(f"skipped a cloud on {raw.topic}: {err}")
    t = np.array([p[0] for p in poses])
    duration = 0.0 if first is None else (last - first) * 1e-9
    return BagData(
        path=Path(path), duration=duration, counts=dict(bag.counts),
        types={k: v["type"] for k, v in bag.topics.items()},
        run=_run_metadata(bag.topic_metadata(METADATA_NAME)),
        t=t, positions=np.array([p[1] for p in poses]).reshape(-1, 3),
        quaternions=np.array([p[2] for p in poses]).reshape(-1, 4),
        twist_t=np.array([w[0] for w in twists]), U=np.array([w[1] for w in twists]).reshape(-1, 3),
        Omega=np.array([w[2] for w in twists]).reshape(-1, 3), clouds=decoded_clouds,
        pose_topic=pose_topic, twist_topic=twist_topic, cloud_topic=cloud_topic,
        warnings=warnings)


def _last_segment(t: np.ndarray) -> slice:
    """Indices after the last backward jump of the stamps (a reset)."""
    back = np.nonzero(np.diff(t) < 0)[0]
    return slice(int(back[-1]) + 1 if len(back) else 0, len(t))


def _time_mean(t: np.ndarray, values: np.ndarray) -> np.ndarray | None:
    if len(t) < 2 or t[-1] <= t[0]:
        return None
    return np.trapezoid(values, t, axis=0) / (t[-1] - t[0])


def summarize(data: BagData) -> dict[str, Any]:
    """Duration, counts, mean lab velocity and speed (poses), mean body U and Ω (twists), and
    the gait stored in the bag (JSON-ready; None where the bag lacks the data)."""
    out: dict[str, Any] = {"bag": str(data.path), "duration_s": data.duration,
                           "counts": data.counts, "pose_topic": data.pose_topic or None,
                           "twist_topic": data.twist_topic or None}
    mean_u = speed = sim_span = None
    if len(data.t) >= 2:
        seg = _last_segment(data.t)
        t, x = data.t[seg], data.positions[seg]
        if len(t) >= 2 and t[-1] > t[0]:
            sim_span = float(t[-1] - t[0])
            mean_u = (x[-1] - x[0]) / sim_span
            speed = float(np.linalg.norm(mean_u))
    out["sim_time_span_s"] = sim_span
    out["mean_lab_velocity"] = None if mean_u is None else mean_u.tolist()
    out["mean_speed"] = speed
    body_u = body_w = None
    if len(data.twist_t) >= 2:
        seg = _last_segment(data.twist_t)
        body_u = _time_mean(data.twist_t[seg], data.U[seg])
        body_w = _time_mean(data.twist_t[seg], data.Omega[seg])
    out["mean_body_velocity"] = None if body_u is None else body_u.tolist()
    out["mean_body_angular_velocity"] = None if body_w is None else body_w.tolist()
    out["run"] = data.run or None
    out["warnings"] = data.warnings
    return out


def lab_velocity(data: BagData) -> tuple[np.ndarray, np.ndarray]:
    """Lab-frame velocity ``E(q) U`` at the twist stamps that have a pose with the same stamp
    (else finite differences of the positions)."""
    if len(data.twist_t) and len(data.t):
        index = {float(s): i for i, s in enumerate(data.t)}
        rows = [(s, quat_to_matrix(data.quaternions[index[float(s)]]) @ u)
                for s, u in zip(data.twist_t, data.U, strict=True) if float(s) in index]
        if rows:
            return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    if len(data.t) >= 2:
        return 0.5 * (data.t[1:] + data.t[:-1]), np.diff(data.positions, axis=0) / np.diff(
            data.t)[:, None]
    return np.zeros(0), np.zeros((0, 3))


def plot(data: BagData, out: str | os.PathLike) -> Path:
    """PNG with the 3-D trajectory, lab-frame velocity components against time and one
    flagellum snapshot (µm, µm/s for SI bags)."""
    plt = pyplot("--plot")
    si = data.run.get("dimensionless") is not True
    scale, unit = (1e6, "µm") if si else (1.0, "")
    fig = plt.figure(figsize=(15, 4.8))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    if len(data.positions):
        p = data.positions * scale
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.8)
    ax.set(title="trajectory", xlabel=f"x {unit}", ylabel=f"y {unit}", zlabel=f"z {unit}")
    ax = fig.add_subplot(1, 3, 2)
    t, v = lab_velocity(data)
    for i, name in enumerate("xyz"):
        if len(t):
            ax.plot(t, v[:, i] * scale, lw=0.8, label=f"$U_{name}$")
    ax.set(title="lab-frame velocity", xlabel="t (s)", ylabel=f"{unit}/s" if si else "")
    ax.legend(loc="upper right")
    ax = fig.add_subplot(1, 3, 3, projection="3d")
    if data.clouds:
        stamp, c = data.clouds[-1]
        ax.plot(c["x"] * scale, c["y"] * scale, c["z"] * scale, lw=1.2, color="tab:orange")
        ax.set_aspect("equal")
        ax.set_title(f"flagellum at t = {stamp:.3f} s")
    ax.set(xlabel=f"x {unit}", ylabel=f"y {unit}", zlabel=f"z {unit}")
    gait = data.run.get("species")
    fig.suptitle(f"{data.path.name}" + (f": {gait} {data.run.get('chirality', '')}"
                                        if gait else ""))
    fig.tight_layout()
    out = Path(out)
    try:
        fig.savefig(out, dpi=110)
    except OSError as err:
        raise BagError(f"cannot write the plot {out}: {err.strerror}") from None
    finally:
        plt.close(fig)
    return out
