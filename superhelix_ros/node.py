"""The ``swimmer`` node: one superhelical swimmer in real (or scaled) time on ROS 2 topics.

Topics (relative to the node): ``~/pose``, ``~/twist``, ``~/odom``, ``~/flagellum``, ``~/path``,
``~/marker``; ``/clock`` when ``publish_clock``; ``/diagnostics`` when ``diagnostic_msgs`` is
installed; ``/tf`` when ``tf2_msgs`` is. Services ``~/pause`` (SetBool), ``~/reset`` and
``~/step`` (Trigger). Every parameter of :data:`superhelix_ros.simulation.config.PARAMETERS` is
declared with its range and can be changed live through the standard parameter services.

The real-time loop is a thread of its own on the steady clock (``time.monotonic``): tick k is
due at ``anchor + k / publish_rate`` and publishes the state at exactly ``t_anchor + k ·
real_time_factor / publish_rate`` simulation time. When the loop falls more than a tick behind,
it publishes only the newest due state and counts the skipped ticks as overruns. The executor
(spun by the caller) serves parameters, services and diagnostics; shared state is guarded by
one lock. Gait changes are solved in a worker thread and swapped in at a tick, keeping time,
position and orientation. With ``bag_path`` (or ``--bag``) every published message is also recorded.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from collections import Counter, deque
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker

from msg_adapters.cloud import flagellum_cloud, flagellum_marker
from msg_adapters.stamps import clock
from msg_adapters.state import odometry, pose_stamped, trail, transform_stamped, twist_stamped

from .bag.errors import BagError
from .bag.schema import type_name_of
from .bag.writer import METADATA_NAME, BagWriter
from .model.errors import SuperhelixError
from .process import parse_args, run
from .qos import CLOCK_QOS, CLOUD_QOS, STATE_QOS, TF_QOS, profile_dict
from .simulation.config import (
    GAIT_FIELDS,
    PARAMETERS,
    PRESET_KEYS,
    ConfigError,
    SwimmerConfig,
    preset_fields,
    validate,
)
from .simulation.engine import PreparedGait, Simulation, prepare

try:  # optional: the `diagnostics` extra (always present on a ROS 2 distro)
    from diagnostic_msgs.msg import DiagnosticArray

    from msg_adapters.diagnostics import diagnostic_array
except ImportError:  # pragma: no cover - depends on the installation
    DiagnosticArray = None
try:  # optional: not on PyPI, present on a ROS 2 distro
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

__all__ = ["SwimmerNode", "main"]


def _descriptor(name: str) -> ParameterDescriptor:
    spec = PARAMETERS[name]
    text = spec.description + (f" [{spec.unit}]" if spec.unit else "")
    desc = ParameterDescriptor(name=name, description=text)
    if spec.kind is float:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                        to_value=float(spec.high), step=0.0)]
    elif spec.kind is int:
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
    if spec.choices:
        desc.additional_constraints = "one of: " + ", ".join(spec.choices)
    return desc


class _Rates:
    """Counts over the current diagnostics window."""

    def __init__(self) -> None:
        self.reset(time.monotonic(), 0.0)

    def reset(self, wall: float, sim: float) -> None:
        self.wall0, self.sim0 = wall, sim
        self.poses = self.clouds = self.overruns = 0
        self.tick_time_sum = self.tick_time_max = 0.0


class SwimmerNode(Node):
    """The swimmer node (see the module docstring). ``bag_path`` is reserved for recording."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("swimmer", **node_kwargs)
        self._declare_parameters()
        unknown = sorted(set(self._parameter_overrides) - set(PARAMETERS)
                         - {"use_sim_time", "start_type_description_service"})
        if unknown:
            self.get_logger().warning(f"ignoring unknown parameters {', '.join(unknown)}: "
                                      f"allowed {', '.join(PARAMETERS)}")
        self.config: SwimmerConfig = validate(self._values())
        if self.config.dimensionless:
            self.get_logger().warning(
                f"species = {self.config.values['species']!r} has no physical scales: running "
                "dimensionless (set length_scale and time_scale, in m and s, for SI output)")
        self._prepared = prepare(self.config)
        self.get_logger().info(f"gait ready in {self._prepared.prepare_time:.2f} s: "
                               f"{self._describe(self._prepared)}")
        self.sim = Simulation(self._prepared, self.config.run.steps_per_period)
        self.paused = False
        self.overruns = 0
        self.last_solve_time = self._prepared.prepare_time
        self.gait_error = ""
        self.gait_changes = 0
        self.gait_change_latency = 0.0
        self._trail: deque[PoseStamped] = deque(maxlen=max(1, self.config.run.path_length))
        self._pending: tuple[int, PreparedGait | None, str] | None = None
        self._generation = 0
        self._solve_lock = threading.Lock()
        self._candidate: SwimmerConfig = self.config
        #: what the running or the requested gait solves: a change to anything else is no solve
        self._target_key = self.config.solve_key
        self._requested_at = 0.0
        self._closed = False
        self._rates = _Rates()

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._make_publishers()
        self.bag: BagWriter | None = None
        self.bag_error = ""
        self.published: Counter[str] = Counter()
        #: held while a tick, service or diagnostics publishes; close() waits for it
        self._publishing = threading.Lock()
        self._start_recording(self.config.run.bag_path)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/step", self._on_step)
        self.add_pre_set_parameters_callback(self._pre_set)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self._diag_timer = None
        self._revert_to: SwimmerConfig | None = None
        self._housekeeping = self.create_timer(0.1, self._on_housekeeping, clock=self._steady)
        self._start_timers()
        self._anchor()
        self._ticker = threading.Thread(target=self._tick_loop, name="swimmer-ticks",
                                        daemon=True)
        self._ticker.start()

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self) -> None:
        for name in PRESET_KEYS:
            self.declare_parameter(name, PARAMETERS[name].default, _descriptor(name))
        try:
            fields = preset_fields(self.get_parameter("species").value,
                                   self.get_parameter("chirality").value)
        except SuperhelixError:
            fields = {}  # validate() reports the bad species or chirality
        for name, spec in PARAMETERS.items():
            if name not in PRESET_KEYS:
                self.declare_parameter(name, fields.get(name, spec.default), _descriptor(name))

    def _values(self, changes: list[Parameter] | None = None) -> dict[str, Any]:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        for p in changes or []:
            values[p.name] = p.value
        return values

    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        """A species or chirality change re-derives the gait fields not given alongside."""
        names = {p.name for p in params}
        if not names & set(PRESET_KEYS):
            return params
        values = self._values(params)
        try:
            fields = preset_fields(values["species"], values["chirality"])
        except SuperhelixError:
            return params  # _on_set rejects it with the reason
        return params + [Parameter(k, value=v) for k, v in fields.items() if k not in names]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Whole-set validation: the merged parameter set must give a runnable configuration."""
        try:
            self._candidate = validate(self._values(params))
        except ConfigError as err:
            self.get_logger().warning(f"parameter change rejected: {err}")
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Parameter]) -> None:
        with self._publishing:
            self._apply(self._candidate)

    def _apply(self, new: SwimmerConfig) -> None:
        old = self.config
        self.config = new
        self._apply_run_settings(old, new)
        if new.solve_key == self._target_key:
            return
        if new.solve_key == self._prepared.config.solve_key:  # back to the running gait
            self._generation += 1  # drops the solve in flight
            self._target_key = new.solve_key
        else:
            self._request_gait(new)

    def _apply_run_settings(self, old: SwimmerConfig, new: SwimmerConfig) -> None:
        run = new.run
        self.sim.steps_per_period = run.steps_per_period
        if run.path_length != old.run.path_length:
            self._trail = deque(self._trail, maxlen=max(1, run.path_length))
        if (run.publish_rate, run.real_time_factor) != (old.run.publish_rate,
                                                        old.run.real_time_factor):
            self._anchor()
        if run.publish_clock != old.run.publish_clock and run.publish_clock:
            self._clock_pub = self._clock_pub or self.create_publisher(ClockMsg, "/clock",
                                                                       CLOCK_QOS)
        if run.diagnostics_rate != old.run.diagnostics_rate:
            self._start_timers()
        if run.bag_path != old.run.bag_path:
            self._stop_recording(wait=False)
            self._start_recording(run.bag_path)

    # ------------------------------------------------------------------ gait changes
    def _request_gait(self, config: SwimmerConfig) -> None:
        """Prepare the gait off the publishing path; the newest request wins."""
        self._target_key = config.solve_key
        self._generation += 1
        generation = self._generation
        requested = time.monotonic()

        def work() -> None:
            with self._solve_lock:
                if generation != self._generation or self._closed:
                    return
                try:
                    prepared, error = prepare(config), ""
                except (SuperhelixError, ArithmeticError, np.linalg.LinAlgError) as err:
                    prepared, error = None, f"{type(err).__name__}: {err}"
                if generation == self._generation:
                    self._pending = (generation, prepared, error)
                    self._requested_at = requested

        threading.Thread(target=work, name="gait-solver", daemon=True).start()

    def _take_pending(self) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        generation, prepared, error = pending
        if generation != self._generation:
            return
        latency = time.monotonic() - self._requested_at
        if prepared is None:
            self.gait_error = error
            self.get_logger().error(f"gait change failed, keeping the running gait ({error})")
            self._target_key = self._prepared.config.solve_key
            self._revert_to = self._prepared.config  # done by the executor (housekeeping)
            return
        self.gait_error = ""
        self._prepared = prepared
        self.sim.swap(prepared)
        self.last_solve_time = prepared.prepare_time
        self.gait_changes += 1
        self.gait_change_latency = latency
        if self.bag is not None:
            self.bag.add_metadata(f"{METADATA_NAME}.gait_change", self._run_record(prepared))
        self.get_logger().info(f"gait changed in {latency:.2f} s (solve {prepared.prepare_time:.2f}"
                               f" s): {self._describe(prepared)}")

    def _on_housekeeping(self) -> None:
        """Executor-side chores of the tick thread: revert the parameters of a failed gait."""
        config, self._revert_to = self._revert_to, None
        if config is not None:
            self._revert_parameters(config)

    def _revert_parameters(self, config: SwimmerConfig) -> None:
        keys = ("species", "chirality", *GAIT_FIELDS, "model", "modes", "panels", "time_samples",
                "length_scale", "time_scale")
        self.set_parameters([Parameter(k, value=config.values[k]) for k in keys])

    @staticmethod
    def _describe(prepared: PreparedGait) -> str:
        cfg, res = prepared.config, prepared.result
        speed = float(np.linalg.norm(prepared.mean_velocity_si))
        unit = "1" if cfg.dimensionless else "m/s"
        return (f"{cfg.values['species']} {cfg.values['chirality']} {cfg.model}, "
                f"M = {cfg.resolution.modes}, U~ = {res.U_tilde:.4g} ({speed:.4g} {unit}), "
                f"eta = {100 * res.eta:.3g} %")

    # ------------------------------------------------------------------ publishing
    def _make_publishers(self) -> None:
        self._pose_pub = self.create_publisher(PoseStamped, "~/pose", STATE_QOS)
        self._twist_pub = self.create_publisher(TwistStamped, "~/twist", STATE_QOS)
        self._odom_pub = self.create_publisher(Odometry, "~/odom", STATE_QOS)
        self._cloud_pub = self.create_publisher(PointCloud2, "~/flagellum", CLOUD_QOS)
        self._path_pub = self.create_publisher(Path, "~/path", STATE_QOS)
        self._marker_pub = self.create_publisher(Marker, "~/marker", STATE_QOS)
        self._clock_pub = (self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
                           if self.config.run.publish_clock else None)
        self._diag_pub = (self.create_publisher(DiagnosticArray, "/diagnostics", STATE_QOS)
                          if DiagnosticArray is not None else None)
        if DiagnosticArray is None:
            self.get_logger().warning("diagnostic_msgs is not installed: no /diagnostics "
                                      "(pip install 'superhelix_ros[diagnostics]')")
        self._tf_pub = (self.create_publisher(TFMessage, "/tf", TF_QOS)
                        if TFMessage is not None else None)

    def _start_timers(self) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(1.0 / self.config.run.diagnostics_rate,
                                             self._on_diagnostics, clock=self._steady)

    def _anchor(self) -> None:
        """Restart the tick count now: tick k is due k/publish_rate later, at sim time
        t + k·dt."""
        self._anchor_wall = time.monotonic()
        self._anchor_sim = self.sim.t
        self._ticks = 0

    @property
    def tick_dt(self) -> float:
        """Simulation seconds per tick: real_time_factor / publish_rate."""
        run = self.config.run
        return run.real_time_factor / run.publish_rate

    def _tick_loop(self) -> None:
        """The real-time loop (its own thread, steady clock): sleep until the next tick is due,
        then advance and publish under the lock. The executor thread only serves parameters,
        services and diagnostics, so a tick costs no executor round trip."""
        while not self._closed:
            with self._publishing:
                due_at = self._anchor_wall + (self._ticks + 1) / self.config.run.publish_rate
                idle = self.paused
                if idle:
                    self._take_pending()
            wait = 0.02 if idle else due_at - time.monotonic()
            if wait > 0:
                time.sleep(min(wait, 0.05))
                continue
            with self._publishing:
                if not (self._closed or self.paused):
                    self._tick()

    def _tick(self) -> None:
        start = time.perf_counter()
        self._take_pending()
        rate = self.config.run.publish_rate
        # the newest due tick; more than one means the loop fell behind: those are overruns
        due = max(self._ticks + 1,
                  math.floor((time.monotonic() - self._anchor_wall) * rate + 1e-9))
        skipped = due - self._ticks - 1
        self.overruns += skipped
        self._rates.overruns += skipped
        previous, self._ticks = self._ticks, due
        self.sim.advance(self._anchor_sim + due * self.tick_dt - self.sim.t)
        self._publish(previous, due)
        elapsed = time.perf_counter() - start
        self._rates.tick_time_sum += elapsed
        self._rates.tick_time_max = max(self._rates.tick_time_max, elapsed)

    @staticmethod
    def _crossed(rate: float, base: float, previous: int, now: int) -> bool:
        """True when a ``rate`` Hz sub-sampling of ``base`` Hz ticks is due between ticks."""
        return rate > 0 and math.floor(now * rate / base) > math.floor(previous * rate / base)

    def _publish(self, previous: int, now: int, everything: bool = False) -> None:
        run = self.config.run
        sim = self.sim
        t, x, q = sim.t, sim.x, sim.q
        u, w = sim.twist()
        world, body = run.world_frame, run.body_frame
        self._out(self._pose_pub, pose_stamped(t, x, q, world))
        self._out(self._twist_pub, twist_stamped(t, u, w, body))
        self._out(self._odom_pub, odometry(t, x, q, u, w, world, body))
        self._rates.poses += 1
        if self._clock_pub is not None and run.publish_clock:
            self._out(self._clock_pub, clock(t))
        if self._tf_pub is not None:
            self._out(self._tf_pub,
                      TFMessage(transforms=[transform_stamped(t, x, q, world, body)]))
        base = run.publish_rate
        if everything or self._crossed(run.cloud_rate, base, previous, now):
            flag = sim.flagellum(run.cloud_stride, run.viscosity)
            self._out(self._cloud_pub, flagellum_cloud(t, flag.points, flag.s, flag.force, world))
            idx = np.linspace(0, len(flag.points) - 1, min(run.marker_points, len(flag.points)))
            width = 2.0 * float(self._prepared.scales.to_si_length(self._prepared.gait.a))
            self._out(self._marker_pub, flagellum_marker(t, flag.points[idx.round().astype(int)],
                                                         world, width))
            self._rates.clouds += 1
        if everything or self._crossed(run.path_rate, base, previous, now):
            if run.path_length > 0:
                self._trail.append(pose_stamped(t, x, q, world))
            self._out(self._path_pub, trail(t, self._trail, world))

    def _on_diagnostics(self) -> None:
        with self._publishing:
            if self._diag_pub is not None and not self._closed:
                self._diagnostics()

    def _diagnostics(self) -> None:
        rates, now = self._rates, time.monotonic()
        wall = max(now - rates.wall0, 1e-9)
        prep = self._prepared
        level, message = "ok", "running"
        if self.paused:
            message = "paused"
        if rates.overruns:
            level, message = "warn", f"{rates.overruns} ticks overran in the last {wall:.1f} s"
        if self.config.dimensionless:
            level, message = "warn", "no physical scales: dimensionless output"
        if self.gait_error:
            level, message = "error", f"last gait change failed: {self.gait_error}"
        if self.bag_error:
            level, message = "error", self.bag_error
        values = {
            "pose_rate_hz": rates.poses / wall,
            "cloud_rate_hz": rates.clouds / wall,
            "real_time_factor": (self.sim.t - rates.sim0) / wall,
            "real_time_factor_target": self.config.run.real_time_factor,
            "tick_time_mean_ms": 1e3 * rates.tick_time_sum / max(rates.poses, 1),
            "tick_time_max_ms": 1e3 * rates.tick_time_max,
            "overruns_window": rates.overruns,
            "overruns_total": self.overruns,
            "solve_time_s": self.last_solve_time,
            "gait_changes": self.gait_changes,
            "gait_change_latency_s": self.gait_change_latency,
            "sim_time_s": self.sim.t,
            "paused": self.paused,
            "species": prep.config.values["species"],
            "chirality": prep.config.values["chirality"],
            "model": prep.config.model,
            "modes": prep.config.resolution.modes,
            "mean_speed": float(np.linalg.norm(prep.mean_velocity_si)),
            "efficiency": prep.result.eta,
            "recording": self.bag.file_path if self.bag is not None else "",
            "recorded_messages": sum(self.bag.counts.values()) if self.bag is not None else 0,
        }
        self._out(self._diag_pub, diagnostic_array(self.sim.t, "swimmer: simulation", level,
                                                   message, values, "superhelix_ros"))
        rates.reset(now, self.sim.t)

    # ------------------------------------------------------------------ recording
    def _out(self, publisher, msg) -> None:
        """Publish, and record the message when a bag is open (log time = wall clock, ns)."""
        publisher.publish(msg)
        self.published[publisher.topic_name] += 1
        if self.bag is not None:
            self.bag.write(publisher.topic_name, serialize_message(msg), time.time_ns())

    def _run_record(self, prepared: PreparedGait) -> dict[str, str]:
        """The MCAP metadata record of a run: gait, settings and the core's averages (JSON)."""
        cfg, res = prepared.config, prepared.result
        return {
            "species": json.dumps(cfg.values["species"]),
            "chirality": json.dumps(cfg.values["chirality"]),
            "model": json.dumps(cfg.model),
            "gait": json.dumps(cfg.gait.as_dict()),
            "resolution": json.dumps(cfg.resolution.as_dict()),
            "scales": json.dumps({"length_m": cfg.scales.length, "time_s": cfg.scales.time}),
            "dimensionless": json.dumps(cfg.dimensionless),
            "parameters": json.dumps(dict(self.config.values)),
            "mean_velocity": json.dumps(prepared.mean_velocity_si.tolist()),
            "U_tilde": json.dumps(res.U_tilde),
            "eta": json.dumps(res.eta),
            "sim_time_s": json.dumps(self.sim.t),
        }

    def _start_recording(self, path: str) -> None:
        """Open a bag and declare every publisher's topic; a failure is logged and reported in
        /diagnostics, and publishing goes on."""
        if not path:
            return
        try:
            bag = BagWriter(path, on_error=self._on_bag_error)
            for pub in (self._pose_pub, self._twist_pub, self._odom_pub, self._cloud_pub,
                        self._path_pub, self._marker_pub, self._clock_pub, self._diag_pub,
                        self._tf_pub):
                if pub is not None:
                    bag.add_topic(pub.topic_name, type_name_of(pub.msg_type),
                                  [profile_dict(pub.qos_profile)])
            bag.add_metadata(METADATA_NAME, self._run_record(self._prepared))
        except BagError as err:
            self._on_bag_error(str(err))
            return
        self.bag, self.bag_error = bag, ""
        self.get_logger().info(f"recording to {bag.file_path}")

    def _on_bag_error(self, message: str) -> None:
        self.bag_error = message
        self.get_logger().error(f"{message}; recording stopped, publishing continues")

    def _stop_recording(self, wait: bool = True) -> None:
        bag, self.bag = self.bag, None
        if bag is None:
            return
        if wait:
            bag.close()
            self.get_logger().info(f"bag closed: {bag.file_path} "
                                   f"({sum(bag.counts.values())} messages)")
        else:
            threading.Thread(target=bag.close, name="bag-close", daemon=False).start()

    # ------------------------------------------------------------------ services
    def _on_pause(self, request: SetBool.Request, response: SetBool.Response):
        with self._publishing:
            return self._pause(request.data, response)

    def _pause(self, pause: bool, response: SetBool.Response) -> SetBool.Response:
        if pause and not self.paused:
            self.paused = True
        elif not pause and self.paused:
            self.paused = False
            self._anchor()
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at t = {self.sim.t:.6f} s"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        with self._publishing:
            return self._reset(response)

    def _reset(self, response: Trigger.Response) -> Trigger.Response:
        self.sim.reset()
        self._trail.clear()
        self._anchor()
        self._publish(0, 0, everything=True)
        response.success = True
        response.message = "reset to t = 0 at the origin"
        return response

    def _on_step(self, request: Trigger.Request, response: Trigger.Response):
        with self._publishing:
            return self._step(response)

    def _step(self, response: Trigger.Response) -> Trigger.Response:
        if not self.paused:
            response.success = False
            response.message = "step is only allowed while paused: call ~/pause with data: true"
            return response
        self._take_pending()
        self.sim.advance(self.tick_dt)
        self._publish(0, 0, everything=True)
        response.success = True
        response.message = f"stepped {self.tick_dt:.6g} s to t = {self.sim.t:.6f} s"
        return response

    # ------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """Stop timers and the solver thread's hand-over, finish the bag; idempotent."""
        self._closed = True
        self._generation += 1
        if self._ticker is not threading.current_thread():
            self._ticker.join(timeout=5)
        with self._publishing:
            for timer in (self._diag_timer, self._housekeeping):
                if timer is not None:
                    timer.cancel()
            self._stop_recording()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swimmer_node",
        description="Real-time superhelical swimmer (SBT) on ROS 2 topics. ROS arguments go "
                    "after --ros-args, e.g. --ros-args --params-file config/tenebrio_molitor.yaml"
                    " -p real_time_factor:=0.5")
    parser.add_argument("--bag", default=None, metavar="PATH",
                        help="record every published message to PATH (.mcap file or rosbag2 "
                             "directory); same as -p bag_path:=PATH")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many wall-clock seconds (default: run until "
                             "SIGINT/SIGTERM)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``swimmer_node``: run until SIGINT/SIGTERM (or --duration), exit 0;
    a configuration error prints one line and exits 2."""
    opts, argv = parse_args(_parser(), argv)
    sys.setswitchinterval(5e-4)  # the solver thread must not hold the GIL for long
    overrides = [] if opts.bag is None else [Parameter("bag_path", value=opts.bag)]
    return run("swimmer_node", argv, lambda: SwimmerNode(parameter_overrides=overrides),
               opts.duration)


if __name__ == "__main__":
    sys.exit(main())
