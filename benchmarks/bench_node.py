"""Node benchmark: achieved pose rate and jitter, cloud rate, CPU use of the node and
gait-change latency, for Culicoides and Tenebrio at real-time factor 1.

    python benchmarks/bench_node.py [--seconds 10] [--species culicoides_melleus ...]

The node runs as a subprocess (``python -m superhelix_ros.ros.node``) on a private DDS domain; an
in-process :class:`TopicMonitor` (test/support) receives. Targets (2 cores): 200 Hz
pose and 30 Hz cloud sustained with p99 jitter < 5 ms, < 25 % of one core; the first pose within
1 s of start (Culicoides); a gait change live within 0.5 s (Culicoides) and 2 s (Tenebrio),
provisional first and then certified (docs/ros.md). Loads (docs/ros.md, "Loads"): with a
WrenchStamped in ``odom`` and a rotating MagneticField both published at 200 Hz, the same rates
within 25 % of a core; a head gait change (head_radius 0 → 2) live within 2 s (Culicoides).
Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import threading
import time

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(201, 232)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "test"))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from sensor_msgs.msg import MagneticField, PointCloud2  # noqa: E402
from support.monitor import TopicMonitor  # noqa: E402

from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.ros.qos import CLOUD_QOS, STATE_QOS  # noqa: E402


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process from /proc (s)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def diag_value(msg: DiagnosticArray, key: str) -> str:
    return {kv.key: kv.value for kv in msg.status[0].values}[key]


def run(species: str, seconds: float) -> None:
    launched = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "superhelix_ros.ros.node", "--ros-args", "-p",
         f"species:={species}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    mon = TopicMonitor({"/swimmer/pose": (PoseStamped, STATE_QOS),
                        "/swimmer/flagellum": (PointCloud2, CLOUD_QOS),
                        "/diagnostics": (DiagnosticArray, STATE_QOS)}, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(mon)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        if not mon.wait_for("/swimmer/pose", 50, timeout=60):
            raise RuntimeError("no poses from the node: " + proc.stderr.read()[-2000:])
        first = mon.received["/swimmer/pose"].arrivals[0] - launched
        print(f"{species}: first pose {first:.2f} s after the process started (interpreter, "
              "imports, DDS discovery and the first gait included)")
        time.sleep(1.0)
        measure(mon, proc, species, "free", seconds)
        client = AsyncParameterClient(mon, "swimmer")
        client.wait_for_services(10.0)
        loads(mon, proc, client, species, seconds)
        change(mon, client, species, "head_radius -> 2", Parameter("head_radius", value=2.0))
        change(mon, client, species, "chirality -> same", Parameter("chirality", value="same"))
        t1 = time.monotonic()
        time.sleep(3.0)
        poses = mon.received["/swimmer/pose"]
        dt = poses.intervals(t1)
        print(f"{species}: after the changes pose {poses.rate(t1, time.monotonic()):.1f} Hz, "
              f"inter-arrival p99 {1e3 * np.percentile(dt, 99):.2f} ms; node overruns in the "
              f"whole run {diag_value(mon.latest('/diagnostics'), 'overruns_total')}")
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(20)
        ex.shutdown()
        spinner.join(5)
        mon.destroy_node()
        rclpy.shutdown(context=ctx)


def measure(mon: TopicMonitor, proc: subprocess.Popen, species: str, label: str,
            seconds: float) -> None:
    """Pose rate and jitter, cloud rate and node CPU over ``seconds``."""
    start, cpu0 = time.monotonic(), cpu_seconds(proc.pid)
    time.sleep(seconds)
    end, cpu1 = time.monotonic(), cpu_seconds(proc.pid)
    poses = mon.received["/swimmer/pose"]
    dt = poses.intervals(start)
    dt = dt[: int(seconds * 200) - 1]
    jitter = np.abs(dt - 1 / 200)
    print(f"{species} ({label}): pose {poses.rate(start, end):.1f} Hz, inter-arrival p50 "
          f"{1e3 * np.percentile(dt, 50):.2f} ms p99 {1e3 * np.percentile(dt, 99):.2f} ms, "
          f"|jitter| p50 {1e3 * np.percentile(jitter, 50):.2f} ms p99 "
          f"{1e3 * np.percentile(jitter, 99):.2f} ms max {1e3 * jitter.max():.2f} ms; cloud "
          f"{mon.received['/swimmer/flagellum'].rate(start, end):.1f} Hz; node CPU "
          f"{100 * (cpu1 - cpu0) / (end - start):.1f} % of one core")


def loads(mon: TopicMonitor, proc: subprocess.Popen, client: AsyncParameterClient,
          species: str, seconds: float) -> None:
    """The rates with a live lab-frame wrench and a rotating field, both at 200 Hz."""
    future = client.set_parameters([Parameter("magnetic_moment", value=[1e-15, 0.0, 0.0])])
    while not future.done():
        time.sleep(0.005)
    wrench_pub = mon.create_publisher(WrenchStamped, "/swimmer/wrench", STATE_QOS)
    field_pub = mon.create_publisher(MagneticField, "/swimmer/magnetic_field", STATE_QOS)
    t0 = time.monotonic()

    def publish() -> None:
        w = WrenchStamped()
        w.header.frame_id = "odom"
        w.wrench.force.x = 1e-12
        wrench_pub.publish(w)
        f = MagneticField()
        f.header.frame_id = "odom"
        phase = 2 * np.pi * (time.monotonic() - t0)
        f.magnetic_field.x, f.magnetic_field.y = 1e-3 * np.cos(phase), 1e-3 * np.sin(phase)
        field_pub.publish(f)

    timer = mon.create_timer(1 / 200, publish)
    time.sleep(1.0)
    measure(mon, proc, species, "wrench and field at 200 Hz", seconds)
    msg = mon.latest("/diagnostics")
    print(f"{species}: under the loads, wrench_active {diag_value(msg, 'wrench_active')}, "
          f"dropped {diag_value(msg, 'wrench_dropped')} wrenches and "
          f"{diag_value(msg, 'magnetic_field_dropped')} fields")
    timer.cancel()
    mon.destroy_timer(timer)


def change(mon: TopicMonitor, client: AsyncParameterClient, species: str, label: str,
           param: Parameter) -> None:
    """A live gait change: time to accept, to go live (provisional) and to certify."""
    before = mon.latest("/diagnostics")
    changes0 = int(diag_value(before, "gait_changes")) if before else 0
    t0 = time.monotonic()
    future = client.set_parameters([param])
    while not future.done():
        time.sleep(0.005)
    accepted = time.monotonic() - t0
    while True:
        msg = mon.latest("/diagnostics")
        if msg is not None and int(diag_value(msg, "gait_changes")) > changes0:
            break
        time.sleep(0.01)
    print(f"{species}: gait change ({label}) accepted in {1e3 * accepted:.0f} ms, live after "
          f"{float(diag_value(msg, 'gait_change_latency_s')):.2f} s "
          f"(estimate {float(diag_value(msg, 'error_estimate')):.1e})")
    while diag_value(mon.latest("/diagnostics"), "converged") != "True":
        time.sleep(0.01)
    print(f"{species}: certified to 1e-4 {time.monotonic() - t0:.2f} s after the request "
          f"(solve {float(diag_value(mon.latest('/diagnostics'), 'solve_time_s')):.2f} s)")


def main() -> None:
    # a SIGTERM (e.g. `timeout`) must still run the `finally` that stops the node subprocess
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--species", nargs="+", default=["culicoides_melleus", "tenebrio_molitor"])
    opts = parser.parse_args()
    use_compute_policy()
    for species in opts.species:
        run(species, opts.seconds)


if __name__ == "__main__":
    main()
