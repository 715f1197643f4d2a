"""The life of a ROS 2 process: own SIGINT/SIGTERM handlers setting an
event, ``rclpy.init`` without rclpy's signal handlers, a ``spin_once`` loop until the event (or a
deadline), then close, ``executor.shutdown``, ``destroy_node``, ``rclpy.shutdown`` — exit 0
with no traceback, or the node's ``exit_status()`` with its reason (a recording that failed).
Start-up errors print one line ``<prog>: error: …`` and exit 2."""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable

import rclpy
import rclpy.exceptions
from rclpy.executors import SingleThreadedExecutor

try:  # rclpy's C++ events executor: a callback costs a fraction of the Python executor's
    from rclpy.experimental.events_executor import EventsExecutor
except ImportError:  # pragma: no cover - older rclpy
    EventsExecutor = None
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from ..model.errors import SuperhelixError
from ..paths import refuse_special
from .launch import early_stop

__all__ = ["StartupError", "parse_args", "stop_event", "run", "fail"]

#: Errors that end a process at start-up with exit code 2.
StartupError = (SuperhelixError, rclpy.exceptions.ParameterException, OSError)


def parse_args(parser: argparse.ArgumentParser, argv: list[str] | None) -> tuple[
        argparse.Namespace, list[str]]:
    """Parse the non-ROS arguments; returns them and the full argv for ``rclpy.init``. Bad ROS
    arguments (e.g. a params file that does not parse) exit 2 with one line."""
    argv = list(sys.argv if argv is None else argv)
    for i, arg in enumerate(argv[:-1]):  # rcl reads these files while it parses: a FIFO or
        if arg == "--params-file":      # a device would block or never end
            try:
                refuse_special(argv[i + 1], "--params-file")
            except SuperhelixError as err:
                raise SystemExit(fail(parser.prog, err)) from None
    try:
        own = remove_ros_args(argv)[1:]
    except Exception as err:  # noqa: BLE001 - rclpy raises RCLInvalidROSArgsError
        raise SystemExit(fail(parser.prog, str(err).split(", at /")[0])) from None
    return parser.parse_args(own), argv


def fail(prog: str, message: object) -> int:
    """Print ``prog: error: message`` on stderr; return exit code 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


#: An event set by SIGINT or SIGTERM (install before ``rclpy.init``); the one definition is in
#: :mod:`.launch`, which must not import rclpy.
stop_event = early_stop


def run(prog: str, argv: list[str], make_node: Callable[[], Node],
        duration: float | None = None,
        work: Callable[[Node, threading.Event], None] | None = None,
        stop: threading.Event | None = None) -> int:
    """Create the node, then spin it until SIGINT/SIGTERM or ``duration`` wall seconds — or,
    with ``work``, call ``work(node, stop)`` instead (a node that needs no executor). The
    node's ``close()`` (if any) runs before it is destroyed. ``stop``: the event of handlers
    installed earlier (:mod:`.launch`), else new ones are installed here."""
    if duration is not None and not duration > 0:
        return fail(prog, f"--duration = {duration} is out of range: allowed > 0")
    stop = stop_event() if stop is None else stop
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 - rclpy raises RCLError (e.g. logging)
        reason = str(err).split(", at /")[0]
        hint = ""
        if "log" in reason.lower():
            hint = (": allowed a writable log directory (ROS_LOG_DIR, or ROS_HOME/log, "
                    "default ~/.ros/log)")
        return fail(prog, f"ROS 2 could not start: {reason}{hint}")
    try:
        node = make_node()
    except StartupError as err:
        rclpy.shutdown()
        return fail(prog, err)
    executor = None
    try:
        if work is not None:
            work(node, stop)
        else:
            executor = EventsExecutor() if EventsExecutor is not None else \
                SingleThreadedExecutor()
            executor.add_node(node)
            deadline = None if duration is None else time.monotonic() + duration
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
                if deadline is not None and time.monotonic() >= deadline:
                    break
    finally:
        if hasattr(node, "close"):
            node.close()
        if executor is not None:
            executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    status, reason = node.exit_status() if hasattr(node, "exit_status") else (0, "")
    if status:
        print(f"{prog}: error: {reason}", file=sys.stderr)
    return status
