"""``bag_recorder``: record topics of the ROS graph to MCAP, like ``ros2 bag record``.

Types come from the graph; a topic is subscribed (serialised, ``raw=True``) as soon as it has a
publisher, with a QoS every publisher can serve (best effort if any offers only that, transient
local only if all offer it) and a deep queue; the publishers' offered QoS go into the bag.
Log time is the reception time (wall clock, ns), as rosbag2 does.

    bag_recorder OUT.mcap --topics /swimmer/pose /swimmer/flagellum [--duration S]
    bag_recorder OUT_DIR --all
"""

from __future__ import annotations

if __name__ == "__main__":  # python -m: own SIGINT/SIGTERM before the heavy imports (launch.py)
    from superhelix_ros.ros.launch import early_stop

    _EARLY_STOP = early_stop()

import argparse
import json
import sys
import threading
import time
from typing import Any

from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_topic_name import validate_topic_name

from ..arguments import OneLineParser
from ..bag.errors import BagError
from ..bag.reader import message_class
from ..bag.writer import METADATA_NAME, BagWriter
from .process import fail, parse_args, run
from .qos import profile_dict

__all__ = ["BagRecorder", "subscription_qos", "main"]


def subscription_qos(offered: list[QoSProfile], depth: int = 1000) -> QoSProfile:
    """A QoS compatible with every offered profile (see the module docstring)."""
    best_effort = any(q.reliability == ReliabilityPolicy.BEST_EFFORT for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(
        depth=depth, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class BagRecorder(Node):
    """Records ``topics`` (or every topic when None) into ``path``."""

    def __init__(self, path: str, topics: list[str] | None = None, **node_kwargs: Any) -> None:
        super().__init__("bag_recorder", **node_kwargs)
        self.wanted = None if topics is None else set(topics)
        self.bag = BagWriter(path, on_error=self._on_error)
        self.bag.add_metadata(f"{METADATA_NAME}.recorder", {
            "topics": json.dumps(sorted(self.wanted) if self.wanted else "all"),
            "command": json.dumps(sys.argv)})
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._discover()
        self._timer = self.create_timer(0.1, self._discover)
        self.get_logger().info(f"recording to {self.bag.file_path}")

    @property
    def subscribed(self) -> list[str]:
        """The topics being recorded so far."""
        return sorted(self._subs)

    def _on_error(self, message: str) -> None:
        self.get_logger().error(message)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if self.wanted is not None and topic not in self.wanted:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos or not types:
                continue
            try:
                cls = message_class(types[0])
                self.bag.add_topic(topic, types[0], [profile_dict(i.qos_profile) for i in infos])
            except BagError as err:
                self._skipped.add(topic)
                self.get_logger().warning(f"not recording {topic}: {err}")
                continue
            self._subs[topic] = self.create_subscription(
                cls, topic, self._writer_for(topic),
                subscription_qos([i.qos_profile for i in infos]), raw=True)
            self.get_logger().info(f"recording {topic} ({types[0]})")

    def _writer_for(self, topic: str):
        write = self.bag.write

        def record(data: bytes) -> None:
            write(topic, data, time.time_ns())

        return record

    def close(self) -> None:
        """Finish the bag (summary, footer, metadata.yaml)."""
        self._timer.cancel()
        self.bag.close()
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.bag.counts.items()))
        self.get_logger().info(f"bag closed: {self.bag.file_path} ({counts or 'no messages'})")
        unheard = sorted((self.wanted or set()) - set(self._subs) - self._skipped)
        if unheard:
            self.get_logger().warning(f"no publisher of {', '.join(unheard)} appeared while "
                                      "recording: nothing was recorded from "
                                      f"{'it' if len(unheard) == 1 else 'them'}")


def _parser(prog: str = "bag_recorder") -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=prog, list_options=("--topics",),
        description="Record topics of the ROS 2 graph into an MCAP bag (like ros2 bag "
                    "record): each topic with its publishers' QoS, until Ctrl-C or --duration.")
    parser.add_argument("output", help="MCAP file (.mcap) or a new rosbag2 bag directory")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics to record")
    group.add_argument("--all", action="store_true", help="record every topic")
    parser.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    return parser


def main(argv: list[str] | None = None, prog: str = "bag_recorder",
         stop: threading.Event | None = None) -> int:
    """Entry point of ``bag_recorder`` (and ``superhelix record``); ``stop``: see
    :func:`.process.run`."""
    opts, argv = parse_args(_parser(prog), argv)
    for topic in opts.topics or []:
        try:
            validate_topic_name(topic)
        except InvalidTopicNameException as err:
            reason = str(err).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
            return fail(prog, f"--topics {topic!r} is not a topic name: {reason}")
    return run(prog, argv, lambda: BagRecorder(opts.output, opts.topics), opts.duration,
               stop=stop)


if __name__ == "__main__":
    sys.exit(main(stop=_EARLY_STOP))
