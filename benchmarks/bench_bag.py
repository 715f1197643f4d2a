"""Bag benchmark: write throughput, analysis time of a 10-minute bag, replay timing
error, and whether a recorder keeps up with the node at 200 Hz pose + 30 Hz cloud.

    python benchmarks/bench_bag.py [--minutes 10] [--record-seconds 10]

Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(201, 232)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from support.monitor import TopicMonitor  # noqa: E402

from msg_adapters.cloud import flagellum_cloud, flagellum_marker  # noqa: E402
from msg_adapters.stamps import from_time  # noqa: E402
from msg_adapters.state import odometry, pose_stamped, twist_stamped  # noqa: E402
from superhelix_ros.bag import BagWriter, open_bag  # noqa: E402
from superhelix_ros.bag.analysis import load, plot, summarize  # noqa: E402
from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.ros.player import BagPlayer  # noqa: E402
from superhelix_ros.ros.qos import CLOUD_QOS, STATE_QOS, profile_dict  # noqa: E402
from superhelix_ros.runtime import Simulation, defaults, prepare, validate  # noqa: E402

TOPICS = {"/swimmer/pose": ("geometry_msgs/msg/PoseStamped", STATE_QOS),
          "/swimmer/twist": ("geometry_msgs/msg/TwistStamped", STATE_QOS),
          "/swimmer/odom": ("nav_msgs/msg/Odometry", STATE_QOS),
          "/swimmer/flagellum": ("sensor_msgs/msg/PointCloud2", CLOUD_QOS),
          "/swimmer/marker": ("visualization_msgs/msg/Marker", STATE_QOS)}


def synthetic_run(minutes: float) -> list[tuple[str, bytes, int]]:
    """What the node publishes over ``minutes`` of simulated time (200 Hz state, 30 Hz
    cloud), serialised, with log times."""
    sim = Simulation(prepare(validate(defaults())))
    out = []
    t0 = time.time_ns()
    ticks = int(minutes * 60 * 200)
    for k in range(1, ticks + 1):
        sim.advance(k / 200 - sim.t)
        log = t0 + k * 5_000_000
        u, w = sim.twist()
        out.append(("/swimmer/pose", serialize_message(pose_stamped(sim.t, sim.x, sim.q)), log))
        out.append(("/swimmer/twist", serialize_message(twist_stamped(sim.t, u, w)), log))
        out.append(("/swimmer/odom", serialize_message(odometry(sim.t, sim.x, sim.q, u, w)), log))
        if (k * 30) // 200 > ((k - 1) * 30) // 200:
            f = sim.flagellum()
            out.append(("/swimmer/flagellum",
                        serialize_message(flagellum_cloud(sim.t, f.points, f.s, f.force)), log))
            out.append(("/swimmer/marker",
                        serialize_message(flagellum_marker(sim.t, f.points[::2])), log))
    return out


def bench_write_and_analyse(minutes: float, tmp: Path) -> Path:
    t = time.perf_counter()
    msgs = synthetic_run(minutes)
    print(f"generated {len(msgs)} messages ({minutes:g} min of run) in "
          f"{time.perf_counter() - t:.1f} s")
    path = tmp / "long.mcap"
    raw = sum(len(m[1]) for m in msgs)
    t = time.perf_counter()
    bag = BagWriter(path)
    for topic, (type_name, qos) in TOPICS.items():
        bag.add_topic(topic, type_name, [profile_dict(qos)])
    for topic, data, log in msgs:
        bag.write(topic, data, log)
    queued = time.perf_counter() - t
    bag.close()
    wall = time.perf_counter() - t
    size = path.stat().st_size
    print(f"write: {len(msgs) / wall:,.0f} msg/s, {raw / wall / 1e6:.1f} MB/s raw "
          f"({size / 1e6:.1f} MB on disk, zstd {raw / size:.1f}x); queueing alone "
          f"{len(msgs) / queued:,.0f} msg/s")
    t = time.perf_counter()
    data = load(path)
    summary = summarize(data)
    t_load = time.perf_counter() - t
    t = time.perf_counter()
    plot(data, tmp / "long.png")
    print(f"analysis of the {minutes:g}-minute bag: load + summary {t_load:.1f} s, plot "
          f"{time.perf_counter() - t:.1f} s; mean speed {summary['mean_speed'] * 1e6:.3f} um/s")
    return path


def bench_replay(tmp: Path, seconds: float = 5.0) -> None:
    msgs = synthetic_run(seconds / 60)
    path = tmp / "short.mcap"
    bag = BagWriter(path)
    for topic, (type_name, qos) in TOPICS.items():
        bag.add_topic(topic, type_name, [profile_dict(qos)])
    for topic, data, log in msgs:
        bag.write(topic, data, log)
    bag.close()
    logs = np.array([m.log_time for m in open_bag(path).messages(["/swimmer/pose"])]) * 1e-9
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    mon = TopicMonitor({"/swimmer/pose": (PoseStamped, STATE_QOS)}, raw=True, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(mon)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    for rate in (1.0, 4.0):
        mon.received["/swimmer/pose"].messages.clear()
        mon.received["/swimmer/pose"].arrivals.clear()
        player = BagPlayer(str(path), rate=rate, topics=["/swimmer/pose"], context=ctx)
        time.sleep(1.0)
        player.play(threading.Event())
        time.sleep(0.3)
        player.destroy_node()
        arr = np.array(mon.received["/swimmer/pose"].arrivals)
        expected = (logs - logs[0]) / rate
        err = (arr - arr[0]) - expected[: len(arr)]
        print(f"replay at rate {rate:g}: {len(arr)}/{len(logs)} poses, span error "
              f"{100 * ((arr[-1] - arr[0]) / expected[-1] - 1):+.2f} %, timing error p50 "
              f"{1e3 * np.median(np.abs(err)):.2f} ms max {1e3 * np.abs(err).max():.2f} ms")
    ex.shutdown()
    spinner.join(5)
    mon.destroy_node()
    rclpy.shutdown(context=ctx)


def bench_recorder(tmp: Path, seconds: float) -> None:
    ref, rec = tmp / "node.mcap", tmp / "recorder.mcap"
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix)
    node = subprocess.Popen([sys.executable, "-m", "superhelix_ros.ros.node", "--bag", str(ref)],
                            env=env, stderr=subprocess.DEVNULL, start_new_session=True)
    recorder = None
    try:
        time.sleep(2.0)
        recorder = subprocess.Popen(
            [sys.executable, "-m", "superhelix_ros.ros.recorder", str(rec), "--topics",
             "/swimmer/pose", "/swimmer/twist", "/swimmer/odom", "/swimmer/flagellum",
             "/swimmer/marker"], env=env, stderr=subprocess.DEVNULL, start_new_session=True)
        time.sleep(seconds)
    finally:
        for proc in (recorder, node):
            if proc is not None:
                os.killpg(proc.pid, signal.SIGINT)
                proc.wait(30)
    got, want = open_bag(rec), open_bag(ref)
    for topic in ("/swimmer/pose", "/swimmer/flagellum"):
        cls = PoseStamped if topic.endswith("pose") else None
        stamps = [_stamp(m.data, cls) for m in got.messages([topic])]
        expected = [s for s in (_stamp(m.data, cls) for m in want.messages([topic]))
                    if stamps[0] <= s <= stamps[-1]]
        missing = len(set(expected) - set(stamps))
        print(f"recorder on {topic}: {len(stamps)} recorded over {stamps[-1] - stamps[0]:.1f} s,"
              f" {missing} dropped of {len(expected)} published")


def _stamp(data: bytes, cls) -> float:
    from sensor_msgs.msg import PointCloud2

    return from_time(deserialize_message(data, cls or PointCloud2).header.stamp)


def main() -> None:
    # a SIGTERM (e.g. `timeout`) must still run the `finally` that stops the node subprocess
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--record-seconds", type=float, default=10.0)
    opts = parser.parse_args()
    use_compute_policy()
    with tempfile.TemporaryDirectory() as tmp:
        bench_write_and_analyse(opts.minutes, Path(tmp))
        bench_replay(Path(tmp))
        bench_recorder(Path(tmp), opts.record_seconds)


if __name__ == "__main__":
    main()
