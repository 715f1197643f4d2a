"""Recording, killing, repairing and replaying bags over real DDS."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2
from support.graph import Graph
from support.monitor import TopicMonitor
from test_bag import rosbags_read, straight_run

from msg_adapters.stamps import from_time
from superhelix_ros.bag import open_bag, repair
from superhelix_ros.bag.analysis import load, plot, summarize
from superhelix_ros.bag.errors import BagError
from superhelix_ros.ros.node import SwimmerNode
from superhelix_ros.ros.player import BagPlayer
from superhelix_ros.ros.qos import CLOUD_QOS, STATE_QOS
from superhelix_ros.ros.recorder import BagRecorder


@pytest.fixture
def graph():
    g = Graph()
    yield g
    g.close()


def test_bag_recorded_by_the_node_decodes_everything_and_matches_the_core(graph, tmp_path):
    path = tmp_path / "run.mcap"
    swimmer = graph.spin(SwimmerNode(context=graph.context, parameter_overrides=[
        Parameter("bag_path", value=str(path)), Parameter("real_time_factor", value=4.0),
        Parameter("publish_clock", value=True)]))
    time.sleep(3.0)
    swimmer.close()  # finishes the bag; what was published is what was recorded
    published = dict(swimmer.published)
    decoded = rosbags_read(path)
    assert {t: len(v) for t, v in decoded.items()} == published
    assert set(published) >= {"/swimmer/pose", "/swimmer/twist", "/swimmer/odom", "/clock",
                              "/swimmer/flagellum", "/swimmer/marker", "/swimmer/path"}
    data = load(path)
    assert data.run["species"] == "culicoides_melleus"
    assert data.run["gait"]["R"] == swimmer.runtime.prepared.gait.R
    u = np.array(summarize(data)["mean_lab_velocity"])
    target = swimmer.runtime.prepared.mean_velocity_si
    assert np.linalg.norm(u - target) < 0.03 * np.linalg.norm(target)
    assert plot(data, tmp_path / "run.png").stat().st_size > 10_000


def test_kill_9_loses_at_most_the_last_second_and_repair_makes_it_readable(graph, tmp_path):
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix)
    proc = subprocess.Popen([sys.executable, "-m", "superhelix_ros.ros.node", "--bag", str(path)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        mon = graph.spin(TopicMonitor({"/swimmer/pose": (PoseStamped, STATE_QOS)},
                                      context=graph.context))
        assert mon.wait_for("/swimmer/pose", 20, timeout=30)
        time.sleep(3.0)
        os.killpg(proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    received = mon.received["/swimmer/pose"]
    old = [from_time(m.header.stamp) for m, t in zip(received.messages, received.arrivals,
                                                      strict=True) if t < killed - 1.2]
    assert len(old) > 200
    bag = open_bag(path)
    assert not bag.complete
    stamps = {from_time(deserialize_message(m.data, PoseStamped).header.stamp)
              for m in bag.messages(["/swimmer/pose"])}
    assert set(old) <= stamps
    fixed, _, _ = repair(path)
    assert len(rosbags_read(fixed)["/swimmer/pose"]) == len(stamps)


class _VirtualClockPlayer(BagPlayer):
    """The player on a clock of its own that its waits advance: the schedule it keeps is
    exact whatever the machine's load, and what it publishes still goes over DDS."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.clock = 0.0
        #: (topic, clock) of every message published
        self.sent: list[tuple[str, float]] = []
        for topic, publisher in self.publishers_by_topic.items():
            publisher.publish = self._noting(topic, publisher.publish)

    def _noting(self, topic, publish):
        def noted(data):
            self.sent.append((topic, self.clock))
            publish(data)
        return noted

    def _now(self) -> float:
        return self.clock

    def _pause(self, seconds: float) -> None:
        self.clock += seconds
        time.sleep(0.0005)  # a deep reader queue keeps up; this is no timing


def _replay(graph: Graph, bag: Path, rate: float) -> tuple[TopicMonitor, _VirtualClockPlayer]:
    # deep reader queues, as bag_recorder keeps: a Python callback that lags behind a 400 Hz
    # burst on a loaded machine must not lose messages to a keep-last-10 reader history
    deep_state = QoSProfile(depth=1000, reliability=STATE_QOS.reliability)
    deep_cloud = QoSProfile(depth=1000, reliability=CLOUD_QOS.reliability)
    mon = graph.spin(TopicMonitor({"/swimmer/pose": (PoseStamped, deep_state),
                                   "/swimmer/flagellum": (PointCloud2, deep_cloud)},
                                  raw=True, context=graph.context))
    player = _VirtualClockPlayer(str(bag), rate=rate, context=graph.context)
    assert graph.until(lambda: player.count_subscribers("/swimmer/pose") > 0 and
                       player.count_subscribers("/swimmer/flagellum") > 0)
    time.sleep(0.5)
    thread = threading.Thread(target=player.play, args=(threading.Event(),))
    thread.start()
    thread.join(30)
    time.sleep(0.3)
    player.destroy_node()
    return mon, player


@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_replay_publishes_the_same_bytes_in_order_at_the_recorded_timing(graph, tmp_path,
                                                                        rate):
    """Bytes and order over DDS; the timing on the player's own clock (the log times over the
    rate, to round-off), so a busy machine cannot fail it (wall-clock figures: bench_bag)."""
    bag = straight_run(tmp_path / "run.mcap", n=200, rate=100.0)
    played = open_bag(bag)
    recorded = {t: [m.data for m in played.messages([t])]
                for t in ("/swimmer/pose", "/swimmer/flagellum")}
    mon, player = _replay(graph, bag, rate)
    for topic, data in recorded.items():
        assert [bytes(b) for b in mon.received[topic].messages] == data, topic
    player_log = [(m.topic, m.log_time) for m in played.messages()]
    first = player_log[0][1]
    expected = [(topic, (t - first) * 1e-9 / rate) for topic, t in player_log]
    sent = player.sent
    assert [t for t, _ in sent] == [t for t, _ in expected]
    assert np.allclose([c for _, c in sent], [c for _, c in expected], rtol=0, atol=1e-9)
    assert sent[-1][1] == pytest.approx(1.99 / rate)


def test_bag_recorder_records_graph_topics_without_drops(graph, tmp_path):
    reference = tmp_path / "reference.mcap"
    recorded = tmp_path / "recorded"
    swimmer = graph.spin(SwimmerNode(context=graph.context, parameter_overrides=[
        Parameter("bag_path", value=str(reference))]))
    recorder = graph.spin(BagRecorder(str(recorded), ["/swimmer/pose", "/swimmer/flagellum",
                                                      "/swimmer/odom"], context=graph.context))
    assert graph.until(lambda: len(recorder.subscribed) == 3, timeout=10)
    time.sleep(3.0)
    recorder.close()
    swimmer.close()
    got = rosbags_read(recorded)
    ref = rosbags_read(reference)
    for topic in ("/swimmer/pose", "/swimmer/flagellum", "/swimmer/odom"):
        stamps = [from_time(m.header.stamp) for m in got[topic]]
        assert len(stamps) > 20
        expected = [from_time(m.header.stamp) for m in ref[topic]
                    if stamps[0] <= from_time(m.header.stamp) <= stamps[-1]]
        assert stamps == expected, topic
    info = open_bag(recorded).topics["/swimmer/flagellum"]["metadata"]["offered_qos_profiles"]
    assert "best_effort" in info


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_bag_path_that_cannot_record_is_refused_at_start_and_live_the_node_keeps_publishing(
        graph, tmp_path):
    with pytest.raises(BagError, match="cannot record to /dev/full: it is a device"):
        SwimmerNode(context=graph.context, parameter_overrides=[  # a device loses it all
            Parameter("bag_path", value="/dev/full")])
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(BagError, match="file is a file, not a directory"):  # known at once
        SwimmerNode(context=graph.context, parameter_overrides=[
            Parameter("bag_path", value=str(blocker / "run.mcap"))])
    mon = graph.spin(TopicMonitor({"/swimmer/pose": (PoseStamped, STATE_QOS)},
                                  context=graph.context))
    swimmer = graph.spin(SwimmerNode(context=graph.context))
    result = swimmer.set_parameters([Parameter("bag_path", value="/dev/full")])[0]
    assert not result.successful and "it is a device" in result.reason
    assert swimmer.bags.recording is None and not swimmer.bags.failures
    assert mon.wait_for("/swimmer/pose", 100, timeout=30)


def test_replay_command_rejects_bad_input_with_one_line(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_text("nope")
    ok = str(straight_run(tmp_path / "ok.mcap", n=5))
    for args, words in (([str(bad)], "not an MCAP file"), ([str(tmp_path / "missing.mcap")],
                                                           "does not exist"),
                        ([ok, "--rate", "0"], "allowed 0.001 to 1000"),
                        ([ok, "--rate", "inf"], "allowed 0.001 to 1000"),
                        ([ok, "--delay", "inf"], "--delay = inf"),
                        (["--topics", "/nope", ok], "--topics takes every word after it")):
        out = subprocess.run([sys.executable, "-m", "superhelix_ros", "replay", *args],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], lines
        assert lines[0].startswith(("superhelix replay: error: ", "superhelix: error: "))


def test_bag_path_changes_live_and_an_empty_path_finishes_the_file(graph, tmp_path):
    from rclpy.parameter_client import AsyncParameterClient

    swimmer = graph.spin(SwimmerNode(context=graph.context))
    mon = graph.spin(TopicMonitor({"/swimmer/pose": (PoseStamped, STATE_QOS)},
                                  context=graph.context))
    client = AsyncParameterClient(mon, "swimmer")
    assert client.wait_for_services(10.0)
    path = tmp_path / "live.mcap"
    (res,) = graph.wait(client.set_parameters([Parameter("bag_path", value=str(path))])).results
    assert res.successful and graph.until(lambda: swimmer.bags.recording is not None)
    time.sleep(1.0)
    (res,) = graph.wait(client.set_parameters([Parameter("bag_path", value="")])).results
    assert res.successful and swimmer.bags.recording is None
    assert graph.until(lambda: open_bag(path).complete, timeout=10)
    assert len(rosbags_read(path)["/swimmer/pose"]) > 100
    # going back to the finished bag would overwrite it: refused with the reason, bag kept
    before = path.read_bytes()
    (res,) = graph.wait(client.set_parameters([Parameter("bag_path", value=str(path))])).results
    assert not res.successful and "exists" in res.reason and "nothing is overwritten" in res.reason
    assert swimmer.get_parameter("bag_path").value == "" and path.read_bytes() == before
    # a name the system refuses (it raised OSError in the service callback: the node died)
    long = str(tmp_path / ("a" * 300 + ".mcap"))
    (res,) = graph.wait(client.set_parameters([Parameter("bag_path", value=long)])).results
    assert not res.successful and "File name too long" in res.reason
    assert mon.wait_for("/swimmer/pose", 20, timeout=10, after=time.monotonic())  # still up


def test_a_bag_path_under_a_regular_file_and_a_binary_params_file_are_refused(tmp_path):
    from superhelix_ros.bag.writer import check_new_bag

    (tmp_path / "afile").write_text("notes\n")
    with pytest.raises(BagError, match="afile is a file, not a directory"):
        check_new_bag(tmp_path / "afile" / "x.mcap")
    params = tmp_path / "p.yaml"
    params.write_bytes(b"\xff\xfe bad")
    out = subprocess.run([sys.executable, "-m", "superhelix_ros.ros.launch", "swimmer_node",
                          "--duration", "1", "--ros-args", "--params-file", str(params)],
                         capture_output=True, text=True, timeout=60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "is not UTF-8 text" in lines[0], lines


def test_node_started_on_an_existing_bag_exits_2_and_keeps_it(tmp_path):
    path = straight_run(tmp_path / "old.mcap", n=5)
    before = path.read_bytes()
    out = subprocess.run([sys.executable, "-m", "superhelix_ros.ros.node", "--bag", str(path),
                          "--duration", "5"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    last = [line for line in out.stderr.splitlines() if line.strip()][-1]
    assert last.startswith("swimmer_node: error: ") and "exists" in last
    assert "Traceback" not in out.stderr and path.read_bytes() == before


def _catches_sigterm(pid: int) -> bool:
    """True once the process has its own SIGTERM handler (SigCgt in /proc/PID/status)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt"))
    except (OSError, StopIteration):
        return False
    return bool(caught & (1 << (signal.SIGTERM - 1)))


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
@pytest.mark.parametrize("command", [
    ["-m", "superhelix_ros.ros.launch", "swimmer_node", "--bag"],
    ["-m", "superhelix_ros.ros.node", "--bag"],
    ["-m", "superhelix_ros", "record", "--all"],
], ids=["launch", "python -m node", "superhelix record"])
def test_sigterm_during_start_up_still_exits_0_with_a_finished_bag(tmp_path, command):
    """The signal arrives while rclpy and the node are still being imported (the handlers are
    installed first, superhelix_ros.ros.launch): the node or recorder starts, stops at once and
    finishes its bag."""
    path = tmp_path / "early.mcap"
    proc = subprocess.Popen([sys.executable, *command, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not _catches_sigterm(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.001)
    proc.send_signal(signal.SIGTERM)  # at once: rclpy is still being imported (~0.3 s)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and open_bag(path).complete


def test_replay_with_clock_publishes_the_bag_time(graph, tmp_path):
    from rosgraph_msgs.msg import Clock

    from superhelix_ros.ros.qos import CLOCK_QOS

    bag = straight_run(tmp_path / "run.mcap", n=100, rate=100.0)
    logs = [m.log_time for m in open_bag(bag).messages(["/swimmer/pose"])]
    mon = graph.spin(TopicMonitor({"/clock": (Clock, CLOCK_QOS)}, context=graph.context))
    player = BagPlayer(str(bag), rate=2.0, publish_clock=True, context=graph.context)
    assert graph.until(lambda: player.count_subscribers("/clock") > 0)
    time.sleep(0.5)
    player.play(threading.Event())
    time.sleep(0.3)
    player.destroy_node()
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for m in mon.received["/clock"].messages]
    assert len(stamps) > 50 and stamps == sorted(stamps)
    assert logs[0] <= stamps[0] and stamps[-1] <= logs[-1]
    assert np.min(np.diff(stamps)) >= 10_000_000  # at most every 10 ms of bag time


def test_record_refuses_a_bad_topic_name_and_analyze_an_empty_path(tmp_path):
    out = subprocess.run([sys.executable, "-m", "superhelix_ros", "record",
                          str(tmp_path / "r.mcap"), "--topics", "bad topic!"],
                         capture_output=True, text=True, timeout=60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "is not a topic name" in lines[0], lines
    assert not (tmp_path / "r.mcap").exists()
    out = subprocess.run([sys.executable, "-m", "superhelix_ros", "analyze", ""],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "'' is an empty path" in out.stderr
