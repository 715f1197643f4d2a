"""``bag_player`` / ``superhelix replay``: republish a bag's messages on their topics.

Each topic gets a publisher of its recorded type with its recorded QoS (the first
``offered_qos_profiles`` entry); the recorded CDR bytes are published unchanged, in file order,
at their recorded timing: message i goes out at ``start + (log_time_i - log_time_0) / rate``
on the steady clock. ``--clock`` publishes ``/clock`` with the bag time (log time) before every
message, at most every 10 ms of bag time, and then skips a recorded ``/clock`` topic.
``--delay`` waits after creating the publishers so subscribers can match before the first
message (volatile topics are not re-sent).
"""

from __future__ import annotations

if __name__ == "__main__":  # python -m: own SIGINT/SIGTERM before the heavy imports (launch.py)
    from superhelix_ros.ros.launch import early_stop

    _EARLY_STOP = early_stop()

import argparse
import sys
import threading
import time
from typing import Any

import yaml
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from msg_adapters.stamps import clock as clock_msg

from ..arguments import OneLineParser
from ..bag.errors import BagError
from ..bag.reader import Bag, message_class, open_bag
from .process import fail, parse_args, run
from .qos import CLOCK_QOS, profile_from_dict

__all__ = ["BagPlayer", "main"]

#: Playback speed factors allowed (slower than 1e-3 is a pause; faster than 1e3 a dump).
MIN_RATE, MAX_RATE = 1e-3, 1e3

CLOCK_PERIOD_NS = 10_000_000


class BagPlayer(Node):
    """Publishers for a bag's topics and :meth:`play` to replay it."""

    def __init__(self, bag: Bag | str, rate: float = 1.0, topics: list[str] | None = None,
                 publish_clock: bool = False, **node_kwargs: Any) -> None:
        super().__init__("bag_player", **node_kwargs)
        if not MIN_RATE <= rate <= MAX_RATE:
            raise BagError(f"rate = {rate} is out of range: allowed {MIN_RATE:g} to "
                           f"{MAX_RATE:g}")
        self.bag = open_bag(bag) if isinstance(bag, str) else bag
        self.rate = rate
        self.publish_clock = publish_clock
        for warning in self.bag.warnings:
            self.get_logger().warning(warning)
        names = [t for t, info in self.bag.topics.items() if not info["skip"]]
        if topics is not None:
            unknown = sorted(set(topics) - set(names))
            if unknown:
                raise BagError(f"topics {', '.join(unknown)} are not in the bag (or cannot be "
                               f"replayed): allowed {', '.join(sorted(names)) or 'none'}")
            names = [t for t in names if t in topics]
        if publish_clock:
            names = [t for t in names if t != "/clock"]
        self.publishers_by_topic = {}
        for topic in names:
            info = self.bag.topics[topic]
            try:
                cls = message_class(info["type"])
            except BagError as err:
                self.get_logger().warning(f"not replaying {topic}: {err}")
                continue
            self.publishers_by_topic[topic] = self.create_publisher(
                cls, topic, _recorded_qos(info["metadata"]))
        if not self.publishers_by_topic:
            raise BagError(f"nothing to replay in {self.bag.path}")
        self._clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS) if publish_clock \
            else None
        self.published = 0

    def play(self, stop: threading.Event, loop: bool = False) -> int:
        """Replay (once, or until ``stop`` with ``loop``); returns messages published."""
        while not stop.is_set():
            self._play_once(stop)
            if not loop:
                break
        return self.published

    def _now(self) -> float:
        """The replay's clock (monotonic seconds): message k goes out at
        ``start + (log_time_k - log_time_0) / rate`` on it."""
        return time.monotonic()

    def _pause(self, seconds: float) -> None:
        """Wait on the replay's clock."""
        time.sleep(seconds)

    def _play_once(self, stop: threading.Event) -> None:
        start = first = None
        last_clock = None
        for msg in self.bag.messages(list(self.publishers_by_topic)):
            if stop.is_set():
                return
            if first is None:
                first, start = msg.log_time, self._now()
            wait = start + (msg.log_time - first) * 1e-9 / self.rate - self._now()
            while wait > 0 and not stop.is_set():
                self._pause(min(wait, 0.05))
                wait = start + (msg.log_time - first) * 1e-9 / self.rate - self._now()
            if self._clock_pub is not None and (last_clock is None or
                                                msg.log_time - last_clock >= CLOCK_PERIOD_NS):
                self._clock_pub.publish(clock_msg(ns=msg.log_time))
                last_clock = msg.log_time
            self.publishers_by_topic[msg.topic].publish(msg.data)
            self.published += 1


def _recorded_qos(metadata: dict[str, str]):
    try:
        profiles = yaml.safe_load(metadata.get("offered_qos_profiles", "") or "[]") or []
        return profile_from_dict(profiles[0] if profiles else {})
    except (yaml.YAMLError, AttributeError, TypeError, IndexError, KeyError, RecursionError):
        return profile_from_dict({})


def _parser(prog: str = "bag_player") -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=prog, list_options=("--topics",),
        description="Republish a bag's messages on their topics with their recorded QoS and "
                    "timing (like ros2 bag play).")
    parser.add_argument("bag", help="MCAP file or rosbag2 bag directory")
    parser.add_argument("--rate", type=float, default=1.0,
                        help=f"playback speed factor, {MIN_RATE:g} to {MAX_RATE:g} (default 1)")
    parser.add_argument("--loop", action="store_true", help="replay until interrupted")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these")
    parser.add_argument("--clock", action="store_true", help="publish /clock from the bag")
    parser.add_argument("--delay", type=float, default=0.0,
                        help="seconds to wait for subscribers before the first message")
    return parser


def main(argv: list[str] | None = None, prog: str = "bag_player",
         stop: threading.Event | None = None) -> int:
    """Entry point of ``bag_player`` and ``superhelix replay``; ``stop``: see
    :func:`.process.run`."""
    opts, argv = parse_args(_parser(prog), argv)
    if not MIN_RATE <= opts.rate <= MAX_RATE:
        return fail(prog, f"--rate = {opts.rate} is out of range: allowed {MIN_RATE:g} to "
                          f"{MAX_RATE:g}")
    if not 0 <= opts.delay < 1e6:
        return fail(prog, f"--delay = {opts.delay} is out of range: allowed 0 <= s < 1e6")

    def replay(player: BagPlayer, stop: threading.Event) -> None:
        stop.wait(opts.delay)
        count = player.play(stop, opts.loop)
        player.get_logger().info(f"replayed {count} messages")

    return run(prog, argv, lambda: BagPlayer(opts.bag, opts.rate, opts.topics, opts.clock),
               work=replay, stop=stop)


if __name__ == "__main__":
    sys.exit(main(stop=_EARLY_STOP))
