"""Analysis of a swimmer bag: numpy arrays of the run, its mean velocities, and a figure.

Works on our bags and on any rosbag2 MCAP with the same message types. Poses come from the
first ``geometry_msgs/PoseStamped`` topic (else ``nav_msgs/Odometry``), body twists from the
first ``geometry_msgs/TwistStamped`` topic (else the odometry twist), the flagellum from the
first ``sensor_msgs/PointCloud2`` topic. Times are the header stamps (simulation time, s).

* mean lab velocity ``(x(t_end) - x(t_0)) / (t_end - t_0)`` from the poses (after the last
  reset, if the stamps jump back);
* mean body-frame U and Ω: time averages (trapezoid rule over the stamps) of the twists;
* lab-frame velocity ``E(q) U`` against time, for the plot (docs/model.md §4, the paper's
  kinematics figure).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from msg_adapters.cloud import cloud_arrays
from msg_adapters.stamps import from_time
from msg_adapters.state import pose_arrays

from ..model.kinematics import quat_to_matrix
from ..model.record import RunRecord
from ..paths import special_kind
from ..pyplot import pyplot
from .errors import BagError
from .reader import bag_files, decode, message_class, open_bag
from .writer import METADATA_NAME

__all__ = ["BagData", "load", "summarize", "plot", "MIN_BEATS"]

#: A bag spanning fewer beat periods than this gives a lab velocity that is not yet the
#: long-time mean (the within-beat oscillation dominates): analyze warns.
MIN_BEATS = 3.0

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
    record: RunRecord | None = None
    pose_topic: str = ""
    twist_topic: str = ""
    cloud_topic: str = ""
    warnings: list[str] = field(default_factory=list)
    #: the other swimmers of a swarm bag (``/swimmer_K/pose``): topic → (stamps, positions)
    swimmers: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


#: The pose topics of the swimmers of ``swarm_node``.
SWIMMER_POSE = re.compile(r"^/swimmer_\d+/pose$")


def _pick(types: dict[str, str], wanted: tuple[str, ...], given: str | None) -> str:
    if given:
        return given
    for kind in wanted:
        matches = [t for t, ty in types.items() if ty == kind]
        if matches:
            return sorted(matches, key=lambda t: (not t.endswith(kind.split("/")[-1].lower()),
                                                  t))[0]
    return ""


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
    for topic, what, kinds in ((pose_topic, "pose", POSE_TYPES),
                               (twist_topic, "twist", TWIST_TYPES)):
        if topic and topic not in types:
            raise BagError(f"{what} topic {topic} is not in {path}: allowed "
                           f"{', '.join(sorted(types)) or 'none'}")
        if topic and types[topic] not in kinds:
            fitting = sorted(t for t, ty in types.items() if ty in kinds)
            raise BagError(f"{what} topic {topic} is a {types[topic]}: allowed a topic of type "
                           f"{' or '.join(kinds)} ({', '.join(fitting) or 'none in this bag'})")
    poses, twists, cloud_msgs = [], [], []
    others = sorted(t for t, ty in types.items() if SWIMMER_POSE.match(t) and t != pose_topic
                    and ty == POSE_TYPES[0])
    swimmers: dict[str, list] = {t: [] for t in others}
    first = last = None
    bad: dict[str, int] = {}
    for raw in bag.messages([t for t in (pose_topic, twist_topic, cloud_topic, *others) if t]):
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
        if raw.topic in swimmers:
            swimmers[raw.topic].append((from_time(msg.header.stamp), pose_arrays(msg)[0]))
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
    record, run = RunRecord.from_metadata(bag.topic_metadata(METADATA_NAME))
    if run and record is None:
        warnings.append(f"the {METADATA_NAME} metadata record of {path} is incomplete or "
                        "damaged: the gait and the core's mean velocity are unknown")
    return BagData(
        path=Path(path), duration=duration, counts=dict(bag.counts),
        types={k: v["type"] for k, v in bag.topics.items()}, run=run, record=record,
        t=t, positions=np.array([p[1] for p in poses]).reshape(-1, 3),
        quaternions=np.array([p[2] for p in poses]).reshape(-1, 4),
        twist_t=np.array([w[0] for w in twists]), U=np.array([w[1] for w in twists]).reshape(-1, 3),
        Omega=np.array([w[2] for w in twists]).reshape(-1, 3), clouds=decoded_clouds,
        pose_topic=pose_topic, twist_topic=twist_topic, cloud_topic=cloud_topic,
        warnings=warnings,
        swimmers={t: (np.array([p[0] for p in v]), np.array([p[1] for p in v]).reshape(-1, 3))
                  for t, v in swimmers.items()})


def _last_segment(t: np.ndarray) -> slice:
    """Indices after the last backward jump of the stamps (a reset)."""
    back = np.nonzero(np.diff(t) < 0)[0]
    return slice(int(back[-1]) + 1 if len(back) else 0, len(t))


def _time_mean(t: np.ndarray, values: np.ndarray) -> np.ndarray | None:
    if len(t) < 2 or t[-1] <= t[0]:
        return None
    return np.trapezoid(values, t, axis=0) / (t[-1] - t[0])


def _dimensionless(data: BagData) -> bool:
    return data.run.get("dimensionless") is True


def units(data: BagData) -> dict[str, str]:
    """The units of a bag's numbers: SI (REP-103), or the model's for a dimensionless run."""
    if _dimensionless(data):
        return {"time": "1/(c_m k_m)", "length": "1/k_m", "velocity": "c_m",
                "angular_velocity": "c_m k_m"}
    return {"time": "s", "length": "m", "velocity": "m/s", "angular_velocity": "rad/s"}


def beat_period(data: BagData) -> float | None:
    """The beat period 2π/(c_m k_m) in the bag's time unit (None without run metadata)."""
    if _dimensionless(data):
        return 2 * math.pi
    scales = (data.record.scales if data.record else None) or {}
    return 2 * math.pi * scales["time_s"] if "time_s" in scales else None


#: Message types of the node's load inputs (recorded beside what it publishes).
LOAD_TYPES = ("geometry_msgs/msg/WrenchStamped", "sensor_msgs/msg/MagneticField")


def _mean_lab(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray | None, float | None]:
    """Mean lab velocity from the first and last pose of the last unbroken span, and the
    span (None without two poses)."""
    if len(t) < 2:
        return None, None
    seg = _last_segment(t)
    t, x = t[seg], x[seg]
    if len(t) < 2 or not t[-1] > t[0]:
        return None, None
    span = float(t[-1] - t[0])
    return (x[-1] - x[0]) / span, span


def summarize(data: BagData) -> dict[str, Any]:
    """Duration, counts, mean lab velocity and speed (poses), mean body U and Ω (twists), the
    beats spanned, the units (``units``) and the run's record (JSON-ready; None where the bag
    lacks the data); ``swimmers``: every ``/swimmer_K/pose`` of a swarm bag with its mean lab
    velocity. ``warnings`` include a span of fewer than :data:`MIN_BEATS` beats."""
    out: dict[str, Any] = {"bag": str(data.path), "duration_s": data.duration,
                           "counts": data.counts, "pose_topic": data.pose_topic or None,
                           "twist_topic": data.twist_topic or None,
                           "dimensionless": _dimensionless(data), "units": units(data)}
    mean_u, sim_span = _mean_lab(data.t, data.positions)
    speed = None if mean_u is None else float(np.linalg.norm(mean_u))
    out["swimmers"] = {}
    for topic, (t, x) in ({data.pose_topic: (data.t, data.positions)} | data.swimmers).items():
        if topic and SWIMMER_POSE.match(topic):
            u, span = _mean_lab(t, x)
            out["swimmers"][topic] = {"mean_lab_velocity": None if u is None else u.tolist(),
                                      "sim_time_span": span}
    out["sim_time_span"] = sim_span
    out["mean_lab_velocity"] = None if mean_u is None else mean_u.tolist()
    out["mean_speed"] = speed
    body_u = body_w = None
    if len(data.twist_t) >= 2:
        seg = _last_segment(data.twist_t)
        body_u = _time_mean(data.twist_t[seg], data.U[seg])
        body_w = _time_mean(data.twist_t[seg], data.Omega[seg])
    out["mean_body_velocity"] = None if body_u is None else body_u.tolist()
    out["mean_body_angular_velocity"] = None if body_w is None else body_w.tolist()
    period = beat_period(data)
    out["beats"] = None if period is None or sim_span is None else sim_span / period
    warnings = list(data.warnings)
    if out["beats"] is not None and out["beats"] < MIN_BEATS:
        warnings.append(f"the poses span {out['beats']:.2f} beat periods (< {MIN_BEATS:g}): the "
                        "lab velocity from the first and last pose is not the long-time mean; "
                        "record longer")
    out["accuracy"] = None
    rec = data.record
    core = None if rec is None else (rec.U_mean if _dimensionless(data) else rec.U_mean_si)
    out["core_mean_velocity"] = core
    loads = {t: data.counts.get(t, 0) for t, kind in data.types.items()
             if kind in LOAD_TYPES and data.counts.get(t, 0)}
    out["load_messages"] = loads
    if core is not None and mean_u is not None and np.linalg.norm(core) > 0:
        gap = float(np.linalg.norm(mean_u - np.array(core)) / np.linalg.norm(core))
        out["lab_vs_core_relative"] = gap
        if loads:
            applied = ", ".join(f"{t} {n}" for t, n in loads.items())
            out["accuracy"] = (f"<U> lab is {100 * gap:.2g} % from the core's free long-time "
                               f"mean, which does not describe this run: loads were applied "
                               f"({applied} messages)")
        else:
            out["accuracy"] = (f"<U> lab is {100 * gap:.2g} % from the core's long-time mean "
                               "(the finite span: the within-beat excursion over the span, "
                               "~1/duration)")
    out["run"] = data.record.as_json() if data.record else None
    out["warnings"] = warnings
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


def _equal_3d(ax, points: np.ndarray) -> None:
    """Equal scale on the three axes of a 3-D plot (a cube around the points)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-12)
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))


def plot_path(out: str | os.PathLike, bag: str | os.PathLike) -> Path:
    """The file a plot of ``bag`` goes to (``.png`` added to a name without a suffix), or
    BagError for a directory or for a path that is one of the bag's own files (the same file,
    through a symbolic or a hard link): nothing recorded is overwritten by its figure."""
    raw = Path(out)
    if raw.is_dir():
        raise BagError(f"--plot {raw} is a directory: allowed a PNG file path")
    for named in (raw, raw if raw.suffix else raw.with_name(raw.name + ".png")):
        kind = special_kind(named)
        if kind is not None or named.parent == Path("/dev"):
            raise BagError(f"--plot {named} is {kind or 'a device path'}: allowed a PNG file "
                           "path (a pipe would block, and nothing is written beside a device)")
    path = raw if raw.suffix else raw.with_name(raw.name + ".png")
    if not path.exists():
        return path
    for f in bag_files(bag):
        if os.path.samefile(f, path):
            raise BagError(f"--plot {path} is the bag's own file {f}: allowed a path other than "
                           "the recording (nothing recorded is overwritten)")
    return path


def plot(data: BagData, out: str | os.PathLike, summary: dict[str, Any] | None = None) -> Path:
    """PNG of a run: the trajectory at equal scale (start, end, mean velocity), the lab-frame
    velocity E(q)U over the last beats with the run's means, and the last flagellum at equal
    scale coloured by arc length (µm and µm/s for SI bags, model units otherwise), written to
    :func:`plot_path`."""
    out = plot_path(out, data.path)  # refused before the figure is drawn
    plt = pyplot("--plot")
    from matplotlib.ticker import MaxNLocator

    dimensionless = _dimensionless(data)
    scale, unit, vunit = (1.0, "1/k_m", "c_m") if dimensionless else (1e6, "µm", "µm/s")
    tunit = "1/(c_m k_m)" if dimensionless else "s"
    summary = summarize(data) if summary is None else summary
    period = beat_period(data)
    fig = plt.figure(figsize=(16, 5.6))
    # trajectory
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    if len(data.positions):
        p = data.positions[_last_segment(data.t)] * scale
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.0, color="tab:blue")
        ax.scatter(*p[0], color="tab:green", s=40, label="start", depthshade=False)
        ax.scatter(*p[-1], color="tab:red", s=40, label="end", depthshade=False)
        if summary["mean_lab_velocity"] is not None and summary["sim_time_span"]:
            u = np.array(summary["mean_lab_velocity"]) * scale
            d = u * summary["sim_time_span"] * 0.5
            ax.quiver(*p[0], *d, color="k", lw=1.5, arrow_length_ratio=0.15,
                      label=f"mean velocity {np.linalg.norm(u):.3g} {vunit}\n(arrow: half "
                            "the run's mean displacement)")
        every = [p]
        for k, (topic, (ts, xs)) in enumerate(sorted(data.swimmers.items())):
            q = xs[_last_segment(ts)] * scale
            if len(q):
                ax.plot(q[:, 0], q[:, 1], q[:, 2], lw=0.8, color=f"C{(k + 4) % 10}",
                        label=topic.removesuffix("/pose").lstrip("/"))
                every.append(q)
        _equal_3d(ax, np.concatenate(every))
        ax.legend(loc="upper left", fontsize=8, frameon=False)
    who = data.pose_topic.removesuffix("/pose").lstrip("/") if data.swimmers else ""
    ax.set(title="trajectory (equal scale)" + (f"; analysed: {who}" if who else ""),
           xlabel=f"x ({unit})", ylabel=f"y ({unit})", zlabel=f"z ({unit})")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    # lab-frame velocity over the last beats, with the run's means
    ax = fig.add_subplot(1, 3, 2)
    t, v = lab_velocity(data)
    shown = "the whole run (no beat period in the bag)"
    if len(t):
        show = t >= t[-1] - 3 * period if period else np.ones(len(t), bool)
        x_axis = (t - t[show][0]) / period if period else t
        if period:
            beats = (t[-1] - t[show][0]) / period
            shown = "the last 3 beats" if beats > 2.99 else f"all {beats:.2g} beats"
        for i, (name, color) in enumerate(zip("xyz", ("tab:blue", "tab:orange", "tab:green"),
                                              strict=True)):
            mean = np.trapezoid(v[:, i], t) / (t[-1] - t[0]) if t[-1] > t[0] else v[0, i]
            ax.plot(x_axis[show], v[show, i] * scale, lw=1.0, color=color, label=f"$U_{name}$")
            ax.axhline(mean * scale, color=color, ls="--", lw=1.0)
        ax.plot([], [], color="0.3", ls="--", lw=1.0, label="mean over\nthe run")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.set(title=f"lab-frame velocity (the body twist rotated to the lab): {shown}",
           xlabel="t - t0 (beat periods; t0: the start of the span shown)" if period
           else f"t ({tunit})", ylabel=f"velocity ({vunit})")
    ax.title.set_fontsize(10)
    # the flagellum
    ax = fig.add_subplot(1, 3, 3, projection="3d")
    if data.clouds:
        stamp, c = data.clouds[-1]
        pts = np.stack([c["x"], c["y"], c["z"]], axis=1) * scale
        arc = c["s"] * scale if "s" in c else None
        dots = ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=2, cmap="viridis",
                          c=np.arange(len(pts)) if arc is None else arc, depthshade=False)
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], lw=0.5, color="0.4")
        _equal_3d(ax, pts)
        fig.colorbar(dots, ax=ax, shrink=0.6, pad=0.12,
                     label="point index" if arc is None else
                     f"arc length s ({unit}); 0 at the base, where a head sits")
        ax.set_title(f"flagellum at t = {stamp:.3f} {tunit} (equal scale)", fontsize=10)
    ax.set(xlabel=f"x ({unit})", ylabel=f"y ({unit})", zlabel=f"z ({unit})")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    rec = data.record
    title = data.path.name + (f": {rec.species or 'custom gait'}, {rec.chirality} chirality, "
                              f"{rec.model.upper()}" if rec else "")
    if data.swimmers:
        title += f" ({len(data.swimmers) + 1} swimmers)"
    fig.suptitle(title)
    beats = summary["beats"]
    core = summary["core_mean_velocity"]
    core = None if core is None else float(np.linalg.norm(core)) * scale
    caption = (f"{summary['duration_s']:.1f} s recorded"
               + (f", {beats:.1f} beats" if beats is not None else "")
               + (f"; core long-time speed {core:.3g} {vunit}" if core is not None else "")
               + (f"; measured from the poses {summary['mean_speed'] * scale:.3g} {vunit}"
                  if summary["mean_speed"] else "")
               + (" (model units: no physical scales)" if dimensionless else ""))
    fig.text(0.5, 0.01, caption, ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    try:
        fig.savefig(out, dpi=110)
    except OSError as err:
        raise BagError(f"cannot write the plot {out}: {err.strerror}") from None
    except ValueError as err:  # matplotlib: an unknown file format
        raise BagError(f"cannot write the plot {out}: {err}") from None
    finally:
        plt.close(fig)
    return out
