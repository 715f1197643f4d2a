"""Loads over DDS (docs/ros.md, "Loads"): a WrenchStamped from another node moves the swimmer as
the core predicts; a rotating MagneticField is followed below step-out and lost above it;
malformed inputs are dropped and counted. Each test run has its own ROS_DOMAIN_ID (conftest)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import MagneticField
from std_srvs.srv import SetBool, Trigger
from support.graph import Graph
from support.monitor import TopicMonitor
from test_bag import rosbags_read

from msg_adapters.loads import InputError, field_from_msg, wrench_from_msg
from msg_adapters.stamps import from_time
from msg_adapters.state import pose_arrays
from superhelix_ros.bag.analysis import load, summarize
from superhelix_ros.model.kinematics import Pose, quat_to_matrix
from superhelix_ros.model.loads import Load
from superhelix_ros.model.swimming import SwimmerState
from superhelix_ros.ros.node import SwimmerNode
from superhelix_ros.ros.qos import SERVICE_QOS, STATE_QOS

TOPICS = {"/swimmer/pose": (PoseStamped, STATE_QOS)}


@pytest.fixture
def graph():
    g = Graph()
    yield g
    g.close()


def start(graph: Graph, **params):
    monitor = graph.spin(TopicMonitor(TOPICS, context=graph.context))
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    swimmer = graph.spin(SwimmerNode(context=graph.context, parameter_overrides=overrides))
    assert monitor.wait_for("/swimmer/pose", 20, timeout=20), "no poses from the swimmer"
    return swimmer, monitor


def wrench(force, torque=(0.0, 0.0, 0.0), frame="base_link") -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame
    (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z) = force
    (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) = torque
    return msg


def test_malformed_load_messages_are_refused_with_the_reason():
    with pytest.raises(InputError, match="frame_id 'map'"):
        wrench_from_msg(wrench((1.0, 0.0, 0.0), frame="map"), "odom", "base_link")
    with pytest.raises(InputError, match="not finite"):
        wrench_from_msg(wrench((math.nan, 0.0, 0.0)), "odom", "base_link")
    force, torque, frame = wrench_from_msg(wrench((1.0, 2.0, 3.0), frame="odom"), "odom",
                                           "base_link")
    assert frame == "lab" and force.tolist() == [1.0, 2.0, 3.0] and not torque.any()
    msg = MagneticField()
    msg.header.frame_id = "base_link"
    with pytest.raises(InputError, match="magnetic field frame_id"):
        field_from_msg(msg, "odom")


def test_a_wrench_from_another_node_moves_the_swimmer_as_the_core_predicts(graph):
    swimmer, mon = start(graph, wrench_timeout=0.0)
    run = swimmer.runtime
    pub = mon.create_publisher(WrenchStamped, "/swimmer/wrench", STATE_QOS)
    pause = mon.create_client(SetBool, "/swimmer/pause", qos_profile=SERVICE_QOS)
    step = mon.create_client(Trigger, "/swimmer/step", qos_profile=SERVICE_QOS)
    reset = mon.create_client(Trigger, "/swimmer/reset", qos_profile=SERVICE_QOS)
    assert graph.call(pause, SetBool.Request(data=True)).success
    assert graph.call(reset, Trigger.Request()).success
    # a malformed wrench is dropped and counted, and nothing else changes
    pub.publish(wrench((math.inf, 0.0, 0.0)))
    assert graph.until(lambda: run.inputs.dropped["wrench"] == 1)
    prepared = run.prepared
    scales, mu = prepared.scales, run.config.run.viscosity
    force_scale = mu * scales.length**2 / scales.time  # μ c_m / k_m
    F = np.array([0.0, 0.0, 40.0 * force_scale])  # body frame, along the axis
    pub.publish(wrench(tuple(F)))
    assert graph.until(lambda: run.inputs.wrench(0.0) is not None)
    steps = 100
    futures = [step.call_async(Trigger.Request()) for _ in range(steps)]
    assert graph.until(lambda: all(f.done() for f in futures), timeout=60)
    assert all(f.result().success for f in futures)
    t_end = run.sim.t
    assert t_end == pytest.approx(steps / 200.0)
    got = run.sim.x.copy()
    # the core, independently: the same load in model units, fine steps from the origin
    load = Load(force=F / force_scale, frame="body")
    model_end = scales.to_model_time(t_end)
    state = SwimmerState(0.0, Pose.identity())
    n = 2000
    for _ in range(n):
        state = prepared.swimmer.step(state, model_end / n, load)
    free = SwimmerState(0.0, Pose.identity())
    for _ in range(n):
        free = prepared.swimmer.step(free, model_end / n)
    expected, unloaded = state.pose.x * scales.length, free.pose.x * scales.length
    assert np.linalg.norm(got - expected) < 1e-4 * np.linalg.norm(expected)
    assert np.linalg.norm(expected - unloaded) > 0.2 * np.linalg.norm(unloaded)


def yaw(msg) -> float:
    m = quat_to_matrix(pose_arrays(msg)[1])
    return math.atan2(m[1, 0], m[0, 0])


def test_a_rotating_field_is_followed_below_step_out_and_lost_above(graph):
    """A rigid helix (r = 0, c = 0) with a head as the magnetic bead, moment along body x."""
    B, time_scale = 1e-3, 1e-2
    gait = {"species": "custom", "chirality": "same", "R": 0.5, "K": 2.0, "r": 0.0,
            "c": 0.0, "N": 3.0, "a": 0.03, "head_radius": 1.0, "length_scale": 1e-6,
            "time_scale": time_scale}
    swimmer, mon = start(graph, **gait, magnetic_moment=[1e-16, 0.0, 0.0])
    run = swimmer.runtime
    scales, mu = run.prepared.scales, run.config.run.viscosity
    # step-out: m·B times the force-free rotational mobility (R⁻¹)_{Ωz,Tz}, in rad/s
    torque = 1e-16 * B / (mu * scales.length**3 / scales.time)
    mobility = np.linalg.inv(run.prepared.swimmer.resistance(0.0))[5, 5]
    step_out = torque * mobility / scales.time
    assert 1.0 < step_out < 20.0  # a field period of 0.3 to 6 s
    pub = mon.create_publisher(MagneticField, "/swimmer/magnetic_field", STATE_QOS)
    omega = {"rate": 0.95 * step_out}

    def publish() -> None:
        t = from_time(mon.latest("/swimmer/pose").header.stamp)
        msg = MagneticField()
        msg.header.frame_id = "odom"
        msg.magnetic_field.x = B * math.cos(omega["rate"] * t)
        msg.magnetic_field.y = B * math.sin(omega["rate"] * t)
        pub.publish(msg)

    timer = mon.create_timer(0.01, publish)
    rates = []
    for frac in (0.95, 1.05):
        omega["rate"] = frac * step_out
        settle = time.monotonic() + 2.0 * 2 * math.pi / step_out
        time.sleep(max(0.0, settle - time.monotonic()))
        begin = time.monotonic()
        time.sleep(4.0 * 2 * math.pi / step_out)
        poses = mon.received["/swimmer/pose"].since(begin)
        angle = np.unwrap([yaw(p) for p in poses])
        span = from_time(poses[-1].header.stamp) - from_time(poses[0].header.stamp)
        rates.append((angle[-1] - angle[0]) / span / omega["rate"])
    timer.cancel()
    assert rates[0] == pytest.approx(1.0, abs=0.02), rates  # locked to the field
    assert rates[1] < 0.85, rates  # slipping: the helix turns slower than the field


def test_applied_inputs_are_recorded_and_the_analysis_says_the_run_was_loaded(graph, tmp_path):
    path = tmp_path / "loaded.mcap"
    swimmer, mon = start(graph, bag_path=str(path), wrench_timeout=0.0)
    run = swimmer.runtime
    pub = mon.create_publisher(WrenchStamped, "/swimmer/wrench", STATE_QOS)
    pub.publish(wrench((0.0, 0.0, math.nan)))  # dropped: not applied, not recorded
    for k in (1, 2, 3):
        pub.publish(wrench((0.0, 0.0, k * 1e-12)))
        assert graph.until(lambda k=k: (w := run.inputs.wrench(0.0)) is not None
                           and w[0][2] == k * 1e-12)
    time.sleep(0.5)
    swimmer.close()
    decoded = rosbags_read(path)
    assert [m.wrench.force.z for m in decoded["/swimmer/wrench"]] == [1e-12, 2e-12, 3e-12]
    assert run.inputs.dropped["wrench"] == 1
    summary = summarize(load(path))
    assert summary["load_messages"] == {"/swimmer/wrench": 3}
    assert "loads were applied" in summary["accuracy"]


def test_a_load_too_strong_to_step_is_dropped_and_the_swimmer_runs_on(graph):
    swimmer, mon = start(graph, magnetic_moment=[1.0, 0.0, 0.0])
    run = swimmer.runtime
    wrenches = mon.create_publisher(WrenchStamped, "/swimmer/wrench", STATE_QOS)
    fields = mon.create_publisher(MagneticField, "/swimmer/magnetic_field", STATE_QOS)
    wrenches.publish(wrench((1e-6, 0.0, 0.0), frame="odom"))  # a µN: 10⁷ times too strong
    field = MagneticField()
    field.header.frame_id = "odom"
    field.magnetic_field.y = 1e-3  # with 1 A m², a torque far beyond any step
    fields.publish(field)
    assert graph.until(lambda: run.inputs.dropped["wrench"] == 1
                       and run.inputs.dropped["magnetic_field"] == 1)
    assert run.inputs.wrench(0.0) is None and not run.inputs.field.any()
    after = time.monotonic()
    assert mon.wait_for("/swimmer/pose", 50, after=after, timeout=10)
    x = pose_arrays(mon.latest("/swimmer/pose"))[0]
    assert np.isfinite(x).all() and np.linalg.norm(x) < 1e-3  # still a micro-swimmer


def test_a_huge_field_is_refused_in_tesla_and_a_moment_that_would_overload_is_refused(graph):
    msg = MagneticField()
    msg.header.frame_id = "odom"
    msg.magnetic_field.x = 1e200
    with pytest.raises(InputError, match=r"\|B\| = 1e\+200 T is out of range: allowed \|B\| "
                                         r"<= 100 T"):
        field_from_msg(msg, "odom")
    swimmer, mon = start(graph)
    run = swimmer.runtime
    fields = mon.create_publisher(MagneticField, "/swimmer/magnetic_field", STATE_QOS)
    msg.magnetic_field.x = 1e-3
    fields.publish(msg)  # held; harmless while the moment is zero
    assert graph.until(lambda: run.inputs.field[0] == 1e-3)
    result = swimmer.set_parameters([Parameter("magnetic_moment", value=[1.0, 0.0, 0.0])])[0]
    assert not result.successful
    assert "make the wrench and field in force too strong" in result.reason
    assert "|B| <= " in result.reason and list(run.config.run.magnetic_moment) == [0.0] * 3
    ok = swimmer.set_parameters([Parameter("magnetic_moment", value=[1e-16, 0.0, 0.0])])[0]
    assert ok.successful and run.inputs.field[0] == 1e-3
