"""Closed-loop magnetic steering: the controller alone (no ROS), then the steering node driving
the swimmer node over real DDS with the shipped ``config/magnetic_helix.yaml``."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import MagneticField
from support.graph import Graph
from support.monitor import TopicMonitor

from msg_adapters.stamps import from_time
from msg_adapters.state import pose_arrays, pose_stamped
from superhelix_ros.model.kinematics import matrix_to_quat
from superhelix_ros.ros.node import SwimmerNode
from superhelix_ros.ros.qos import STATE_QOS
from superhelix_ros.ros.steering import SteeringNode
from superhelix_ros.runtime.config import config_from
from superhelix_ros.runtime.engine import prepare
from superhelix_ros.runtime.steering import LEAD, Drive, Steering, SteeringError
from superhelix_ros.runtime.steering_parameters import STEERING_PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
DEFAULTS = {k: spec.default for k, spec in STEERING_PARAMETERS.items()}
DRIVE = Drive(step_out=1e5, pitch=2e-7, body_length=4e-5, moment=(1e-14, 0.0, 0.0))


def _controller(**values) -> Steering:
    steering = Steering(DEFAULTS | values)
    steering.set_drive(DRIVE)
    return steering


def _observe(steering: Steering, wall: float, sim: float, x=(0.0, 0.0, 0.0)) -> None:
    steering.observe(wall, sim, x, (1.0, 0.0, 0.0, 0.0))


def test_the_field_turns_at_the_margin_of_step_out_about_the_axis_toward_the_goal():
    steering = _controller(turn_per_revolution=math.pi)
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")  # along the body axis: no turn needed
    fields = []
    for k in range(200):  # 2 s of odometry at a real-time factor of 0.1
        _observe(steering, 0.01 * k, 0.001 * k)
        out = steering.field(0.01 * k)
        if out is not None:
            fields.append(out)
    t = np.array([f[0] for f in fields])
    b = np.array([f[1] for f in fields])
    assert np.allclose(np.linalg.norm(b, axis=1), DEFAULTS["field_strength"])
    assert np.allclose(b[:, 2], 0.0, atol=1e-12)  # across the axis (0, 0, 1)
    # the moment starts where the swimmer's moment points: no jerk
    assert b[0] / np.linalg.norm(b[0]) == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    angle = np.unwrap(np.arctan2(b[:, 1], b[:, 0]))
    rate = np.diff(angle) / np.diff(t)
    step_out = DRIVE.step_out * DEFAULTS["field_strength"]
    assert rate == pytest.approx(DEFAULTS["margin"] * step_out, rel=1e-9)
    assert steering.limit == "margin"


def test_the_frequency_is_lowered_when_the_field_could_not_be_sampled_often_enough():
    steering = _controller(field_rate=10.0, samples_per_turn=20)
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    for k in range(100):  # a real-time factor of 1
        _observe(steering, 0.01 * k, 0.01 * k)
        steering.field(0.01 * k)
    assert steering.limit == "field_rate"
    assert steering.omega == pytest.approx(2 * math.pi * 10.0 / 20)  # 20 samples a turn


def _follow(steering: Steering, wall: float, sim: float) -> None:
    """Odometry of a swimmer locked to the field: its moment (body x) along the field, its
    axis (body z) along the field's axis."""
    if steering.axis is None:
        _observe(steering, wall, sim)
        return
    z, x = steering.axis, steering.direction
    q = matrix_to_quat(np.column_stack([x, np.cross(z, x), z]))
    steering.observe(wall, sim, (0.0, 0.0, 0.0), q)


def test_a_new_goal_is_turned_to_gradually_and_the_field_never_jumps():
    steering = _controller(turn_per_revolution=0.1)
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    prev, turns = None, 0.0
    for k in range(1000):
        if k == 40:
            steering.set_goals([[1e-3, 0.0, 0.0]], "odom")  # 90 degrees off
        _follow(steering, 0.01 * k, 0.001 * k)
        before = None if steering.axis is None else steering.axis.copy()
        out = steering.field(0.01 * k)
        if out is None:  # the real-time factor is known after 0.2 s
            assert k < 21
            continue
        b = out[1]
        if prev is not None:
            step = math.acos(np.clip(b @ prev / np.dot(b, b), -1, 1))
            assert step <= steering.omega * 0.001 * 1.001 + 1e-12  # at most the rotation
            turned = math.acos(np.clip(steering.axis @ before, -1, 1))
            assert turned <= 0.1 * steering.omega * 0.001 / (2 * math.pi) + 1e-12
            turns += turned
        prev = b
    assert steering.axis == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    assert turns == pytest.approx(math.pi / 2, rel=1e-6)


def test_a_goal_behind_is_reached_by_turning_the_field_the_other_way_not_the_axis():
    steering = _controller()
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    for k in range(40):
        _follow(steering, 0.01 * k, 0.001 * k)
        steering.field(0.01 * k)
    assert steering.axis == pytest.approx([0.0, 0.0, 1.0])
    b_before = steering.direction.copy()
    steering.set_goals([[0.0, 0.0, -1e-3]], "odom")  # straight behind
    _follow(steering, 0.40, 0.0400)
    steering.field(0.40)
    assert steering.axis == pytest.approx([0.0, 0.0, -1.0])  # the same line, the other sense
    assert math.acos(np.clip(steering.direction @ b_before, -1, 1)) < 0.2  # no jump of b


def test_a_magnetic_helix_turned_90_degrees_reaches_its_goal_without_ros():
    """The shipped helix and the node's runtime on a simulated clock, the steering law between
    them as the nodes wire it: a goal 5 body lengths across its axis (which once left it
    tumbling, slipping for good)."""
    from superhelix_ros.runtime.swimmer import SwimmerRuntime

    clock = [0.0]
    values = yaml.safe_load((ROOT / "config/magnetic_helix.yaml").read_text())
    runtime = SwimmerRuntime(config_from(values["swimmer"]["ros__parameters"]),
                             now=lambda: clock[0])
    d = runtime.diagnostics()[2]
    steering = Steering(DEFAULTS)
    steering.set_drive(Drive(d["step_out_rad_s_per_T"], d["pitch_m_per_rad"], d["body_length_m"],
                             tuple(d["magnetic_moment_body"]), d["field_limit_T"]))
    goal = np.array([5.0, 0.0, 0.0]) * d["body_length_m"]
    steering.set_goals([goal], "odom")
    for _ in range(200 * 40):  # 40 s of wall clock at 200 Hz
        clock[0] += 0.005
        frame = runtime.tick()
        steering.observe(clock[0], frame.t, frame.x, frame.q)
        out = steering.field(clock[0])
        if out is not None:
            runtime.inputs.set_field(out[1], at=out[0], now=runtime.sim.t)
        if steering.state == "arrived":
            break
    assert steering.state == "arrived", steering.status()[1]
    assert np.linalg.norm(runtime.sim.x - goal) <= d["body_length_m"]


def test_at_the_goal_the_field_holds_or_stops_and_steering_resumes_when_pushed_off():
    for arrival, expected in (("hold", DEFAULTS["field_strength"]), ("zero", 0.0)):
        steering = _controller(arrival=arrival, goal_tolerance=1e-5)
        steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
        _observe(steering, 0.0, 0.0)
        _observe(steering, 0.5, 0.05)
        assert steering.field(0.5) is not None and steering.omega > 0  # turning
        _observe(steering, 1.0, 0.1, x=(0.0, 0.0, 1e-3 - 5e-6))
        sim, b = steering.field(1.0)
        assert steering.state == "arrived" and np.linalg.norm(b) == pytest.approx(expected)
        assert steering.field(1.01) is None  # still: refreshed only now and then
        _observe(steering, 2.0, 0.2, x=(0.0, 0.0, 1e-3 - 1.5e-5))  # within twice: stays
        steering.field(2.0)
        assert steering.state == "arrived"
        _observe(steering, 3.0, 0.3, x=(0.0, 0.0, 1e-3 - 3e-5))  # pushed off: steers back
        steering.field(3.0)
        assert steering.state == "steering" and steering.omega > 0


def test_goals_outside_the_workspace_in_another_frame_or_not_finite_are_refused():
    steering = _controller(workspace_radius=1e-3)
    for goals, frame, words in (([[2e-3, 0.0, 0.0]], "odom", "is 0.002 m from the odom origin: "
                                 "allowed within workspace_radius = 0.001 m"),
                                ([[1e-4, 0.0, 0.0]], "map", "goal frame_id 'map' refused: "
                                 "allowed 'odom' (no tf2 on PyPI"),
                                ([[math.nan, 0.0, 0.0]], "odom", "is not finite")):
        with pytest.raises(SteeringError, match=None) as err:
            steering.set_goals(goals, frame)
        assert words in str(err.value)
    assert steering.goal is None and steering.refused_count == 3


def test_no_field_goes_out_before_the_swimmer_reports_its_step_out():
    steering = Steering(DEFAULTS)
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    for k in range(50):
        _observe(steering, 0.01 * k, 0.01 * k)
        assert steering.field(0.01 * k) is None
    assert "waiting for the step-out" in steering.status()[1]


# ---------------------------------------------------------------------- over DDS
@pytest.fixture
def graph():
    g = Graph()
    yield g
    g.close()


def _helix_overrides(**changes) -> list[Parameter]:
    values = yaml.safe_load((ROOT / "config/magnetic_helix.yaml").read_text())
    values = values["swimmer"]["ros__parameters"] | changes
    return [Parameter(k, value=v) for k, v in values.items()]


def test_a_magnetic_helix_is_steered_to_a_goal_off_its_axis_retargets_and_stays_there(graph):
    """The shipped magnetic helix (swimmer_node as a process, with the file) and the steering
    node's defaults: a first goal, then while moving a second one, 10 body lengths from the
    start and off its axis; arrived, it stays; every field sent is below step-out."""
    import subprocess
    import sys


    mon = graph.spin(TopicMonitor({"/swimmer/odom": (Odometry, STATE_QOS),
                                   "/swimmer/magnetic_field": (MagneticField, STATE_QOS),
                                   "/diagnostics": (DiagnosticArray, STATE_QOS)},
                                  context=graph.context))
    node = subprocess.Popen([sys.executable, "-m", "superhelix_ros.ros.node", "--ros-args",
                             "--params-file", str(ROOT / "config/magnetic_helix.yaml")],
                            stderr=subprocess.DEVNULL)
    try:
        _steer_the_helix(graph, mon)
    finally:
        node.terminate()
        node.wait(timeout=30)


def _steer_the_helix(graph: Graph, mon: TopicMonitor) -> None:
    values = yaml.safe_load((ROOT / "config/magnetic_helix.yaml").read_text())
    config = config_from(values["swimmer"]["ros__parameters"])
    prepared = prepare(config)
    length = prepared.body_length_si
    step_out = prepared.step_out_si(config.run.magnetic_moment, 1e-3)[0] * 2e-3
    steering = graph.spin(SteeringNode(context=graph.context))
    assert graph.until(lambda: steering.steering.drive is not None, timeout=30)
    goal_pub = mon.create_publisher(PoseStamped, "/goal_pose", 10)
    goal_pub.publish(pose_stamped(0.0, np.array([0.0, 8.0, 6.0]) * length,
                                  np.array([1.0, 0.0, 0.0, 0.0])))
    assert graph.until(lambda: steering.steering.state == "steering", timeout=10)
    time.sleep(2.0)
    goal = np.array([6.0, 0.0, 8.0]) * length  # 10 body lengths, 37 degrees off the axis
    goal_pub.publish(pose_stamped(0.0, goal, np.array([1.0, 0.0, 0.0, 0.0])))
    assert graph.until(lambda: steering.steering.goal is not None
                       and np.allclose(steering.steering.goal, goal), timeout=10)
    assert graph.until(lambda: steering.steering.state == "arrived", timeout=240), \
        steering.steering.status()[1]
    arrived = time.monotonic()
    time.sleep(3.0)
    for msg in mon.received["/swimmer/odom"].since(arrived):
        assert np.linalg.norm(pose_arrays(msg)[0] - goal) < length  # stays within 1 length
    # every field sent: the steering strength, turning (in simulated time) below step-out
    fields = list(mon.received["/swimmer/magnetic_field"].messages)  # a snapshot: it grows
    assert len(fields) > 100
    b = np.array([[m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z] for m in fields])
    t = np.array([from_time(m.header.stamp) for m in fields])
    strength = np.linalg.norm(b, axis=1)
    assert np.allclose(strength, 2e-3, rtol=1e-9)
    moving = np.flatnonzero(np.diff(t) > 0)
    cos = np.einsum("ij,ij->i", b[moving], b[moving + 1]) / (strength[moving] ** 2)
    rates = np.arccos(np.clip(cos, -1, 1)) / np.diff(t)[moving]
    assert rates.max() < step_out and rates.max() > 0.5 * step_out
    # and it says so on /diagnostics
    said = [s for m in mon.received["/diagnostics"].messages for s in m.status
            if s.name == "steering: /swimmer"]
    assert any(s.message.startswith("steering:") and "locked" in s.message for s in said)
    assert any(s.message.startswith("arrived:") for s in said)


def test_the_steering_node_refuses_a_goal_it_cannot_reach_and_sends_no_field_without_a_drive(
        graph):
    """A Culicoides swimmer (no magnetic moment): the goal is accepted but no field goes out;
    a goal beyond the workspace and one in another frame are refused with the reason."""
    mon = graph.spin(TopicMonitor({"/swimmer/magnetic_field": (MagneticField, STATE_QOS)},
                                  context=graph.context))
    graph.spin(SwimmerNode(context=graph.context))
    steering = graph.spin(SteeringNode(context=graph.context, parameter_overrides=[
        Parameter("workspace_radius", value=1e-3)]))
    goal_pub = mon.create_publisher(PoseStamped, "/goal_pose", 10)
    assert graph.until(lambda: steering.steering.position is not None, timeout=20)
    for x, frame in ((2e-3, "odom"), (1e-4, "map")):
        goal_pub.publish(pose_stamped(0.0, np.array([x, 0.0, 0.0]),
                                      np.array([1.0, 0.0, 0.0, 0.0]), frame))
    assert graph.until(lambda: steering.steering.refused_count == 2, timeout=10)
    assert "frame_id 'map' refused" in steering.steering.refused
    goal_pub.publish(pose_stamped(0.0, np.array([0.0, 0.0, 1e-4]),
                                  np.array([1.0, 0.0, 0.0, 0.0])))
    assert graph.until(lambda: steering.steering.state == "steering", timeout=10)
    time.sleep(2.0)  # the swimmer's /diagnostics came (1 Hz): it reports no drive
    assert steering.steering.drive is None and steering.fields_sent == 0
    assert not mon.received["/swimmer/magnetic_field"].messages
    assert "waiting for the step-out" in steering.steering.status()[1]


def test_the_steering_node_drives_one_swimmer_of_the_swarm_by_its_namespace(graph, tmp_path):
    """A layout of two swimmers, the second a rigid helix with a moment (model units, so
    metres and seconds here): /swimmer_1 reports its drive and turns locked to the field the
    steering node sends it; /swimmer_0 (no moment) turns only in its neighbour's flow."""
    from superhelix_ros.model.kinematics import quat_to_matrix
    from superhelix_ros.ros.swarm import SwarmNode

    layout = tmp_path / "magnetic.yaml"
    layout.write_text("""swimmers:
  - {R: 1.0, K: 1.0, r: 0.0, c: 0.0, N: 2.0, a: 0.05, chirality: same, head_radius: 1.0}
  - {R: 1.0, K: 1.0, r: 0.0, c: 0.0, N: 2.0, a: 0.05, chirality: same, head_radius: 1.0,
     position: [40.0, 0.0, 0.0], load: {moment: [10000.0, 0.0, 0.0], field: [0.0, 0.0, 0.0]}}
""")
    mon = graph.spin(TopicMonitor({"/swimmer_1/odom": (Odometry, STATE_QOS),
                                   "/swimmer_0/odom": (Odometry, STATE_QOS)},
                                  context=graph.context))
    swarm = graph.spin(SwarmNode(context=graph.context, parameter_overrides=[
        Parameter("layout", value=str(layout)), Parameter("steps_per_period", value=256)]))
    steering = graph.spin(SteeringNode(context=graph.context, parameter_overrides=[
        Parameter("swimmer", value="/swimmer_1"), Parameter("workspace_radius", value=100.0),
        Parameter("field_strength", value=0.02)]))
    assert graph.until(lambda: steering.steering.drive is not None, timeout=20)
    step_out = steering.steering.drive.step_out * 0.02  # 3 rad/s: settled in a second
    assert step_out == pytest.approx(swarm.run.drives[1][0] * 0.02)
    goal_pub = mon.create_publisher(PoseStamped, "/goal_pose", 10)
    goal_pub.publish(pose_stamped(0.0, np.array([40.0, 0.0, 60.0]),
                                  np.array([1.0, 0.0, 0.0, 0.0])))
    assert graph.until(lambda: steering.steering.omega > 0, timeout=10)
    time.sleep(2.0)  # locked in
    begin = time.monotonic()
    time.sleep(3.0)
    odoms = mon.received["/swimmer_1/odom"].since(begin)

    def yaw(msg) -> float:
        m = quat_to_matrix(pose_arrays(msg)[1])
        return math.atan2(m[1, 0], m[0, 0])

    angle = np.unwrap([yaw(m) for m in odoms])
    span = from_time(odoms[-1].header.stamp) - from_time(odoms[0].header.stamp)
    assert (angle[-1] - angle[0]) / span == pytest.approx(steering.steering.omega, rel=0.05)
    assert steering.steering.omega < step_out and swarm.run.dropped_fields == 0
    assert steering.steering.locked
    still = mon.received["/swimmer_0/odom"].since(begin)  # not driven: only the flow of its
    assert abs(yaw(still[-1]) - yaw(still[0])) < 1e-3 * (angle[-1] - angle[0])  # neighbour


def test_the_readme_rclpy_lines_call_a_service_set_a_parameter_and_send_a_goal(graph):
    """The pip-only lines of README's "Steer it", run as they are beside the two nodes."""
    import re
    import subprocess
    import sys

    text = (ROOT / "README.md").read_text()
    code = re.search(r"<!-- snippet: steer.py -->\n```python\n(.*?)```\n<!-- end of snippet -->",
                     text, re.S).group(1)
    graph.spin(SwimmerNode(context=graph.context, parameter_overrides=_helix_overrides()))
    steering = graph.spin(SteeringNode(context=graph.context))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert "reset: reset to t = 0" in done.stdout and "margin 0.7: True" in done.stdout
    assert graph.until(lambda: steering.steering.goal is not None, timeout=10)
    assert steering.steering.goal == pytest.approx([1.26e-4, 0.0, 1.68e-4])
    assert steering.get_parameter("margin").value == 0.7


def test_a_field_strength_the_swimmer_would_drop_is_not_sent_and_the_status_says_why():
    steering = Steering(DEFAULTS)
    steering.set_drive(Drive(1e5, 2e-7, 4e-5, (1e-14, 0.0, 0.0), field_limit=1e-3))
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    for k in range(50):
        _observe(steering, 0.01 * k, 0.01 * k)
        assert steering.field(0.01 * k) is None
    level, message, _ = steering.status()
    assert level == "error" and "field_strength 0.002 T is above what /swimmer takes (0.001 T"\
        in message


def test_the_shipped_magnetic_helix_steps_out_at_30_hz_at_2_mt_and_is_sampled_16_times_a_turn():
    """config/magnetic_helix.yaml, as its comments say: a rigid helix with a head, step-out
    30 Hz in the steering node's default 2 mT, 37 um/s at 0.8 of it, and at the file's
    real-time factor the default 200 field samples a second give the field 16 or more a turn
    (the frequency is the margin's, not lowered)."""
    values = yaml.safe_load((ROOT / "config/magnetic_helix.yaml").read_text())
    config = config_from(values["swimmer"]["ros__parameters"])
    prepared = prepare(config)
    assert prepared.result.accuracy.converged
    per_tesla, pitch = prepared.step_out_si(config.run.magnetic_moment, config.run.viscosity)
    step_out_hz = per_tesla * DEFAULTS["field_strength"] / (2 * math.pi)
    assert step_out_hz == pytest.approx(30.0, rel=0.02)
    speed = abs(pitch) * DEFAULTS["margin"] * per_tesla * DEFAULTS["field_strength"]
    assert speed == pytest.approx(37e-6, rel=0.03)
    assert prepared.body_length_si == pytest.approx(41.9e-6, rel=0.01)
    wall_hz = DEFAULTS["margin"] * step_out_hz * config.run.real_time_factor
    assert DEFAULTS["field_rate"] / wall_hz >= DEFAULTS["samples_per_turn"]
    # 5 body lengths in under a minute of wall time at that speed
    assert 5 * prepared.body_length_si / (speed * config.run.real_time_factor) < 60.0


def test_a_swimmer_reset_restarts_the_fields_clock():
    steering = _controller()
    steering.set_goals([[0.0, 0.0, 1e-3]], "odom")
    for k in range(60):
        _observe(steering, 0.01 * k, 5.0 + 0.01 * k)
        steering.field(0.01 * k)
    _observe(steering, 0.61, 0.0)  # reset: back to t = 0
    _observe(steering, 0.9, 0.29)
    sim, _ = steering.field(0.9)  # a sample for LEAD ahead, at the new clock
    assert sim == pytest.approx(0.29 + LEAD * steering.real_time_factor, abs=0.03)
    assert steering.omega > 0
