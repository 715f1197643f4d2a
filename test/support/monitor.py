"""A listening node that records what arrives on topics, with arrival times (steady clock):
the independent subscriber of the integration tests and the node benchmark (a scripted
``ros2 topic hz``)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile

__all__ = ["Received", "TopicMonitor"]


@dataclass
class Received:
    """Messages of one topic and their arrival times (``time.monotonic()``, s)."""

    messages: list[Any] = field(default_factory=list)
    arrivals: list[float] = field(default_factory=list)

    def since(self, start: float) -> list[Any]:
        """Messages that arrived at or after ``start`` (a consistent prefix: the recorder
        may be appending to both lists meanwhile)."""
        n = min(len(self.messages), len(self.arrivals))
        return [m for m, t in zip(self.messages[:n], self.arrivals[:n], strict=True)
                if t >= start]

    def rate(self, start: float, end: float) -> float:
        """Arrivals per second in [start, end)."""
        n = sum(1 for t in self.arrivals if start <= t < end)
        return n / (end - start)

    def intervals(self, start: float = 0.0) -> np.ndarray:
        """Inter-arrival times (s) of the arrivals after ``start``."""
        times = np.array([t for t in self.arrivals if t >= start])
        return np.diff(times)


class TopicMonitor(Node):
    """Subscribes to ``topics`` = {name: (type, qos)} and records every message (as CDR bytes
    with ``raw=True``)."""

    def __init__(self, topics: dict[str, tuple[type, QoSProfile]], name: str = "monitor",
                 raw: bool = False, **node_kwargs: Any) -> None:
        super().__init__(name, **node_kwargs)
        self.received: dict[str, Received] = {topic: Received() for topic in topics}
        self._lock = threading.Lock()
        self._subs = [self.create_subscription(kind, topic, self._recorder(topic), qos, raw=raw)
                      for topic, (kind, qos) in topics.items()]

    def _recorder(self, topic: str) -> Callable[[Any], None]:
        rec = self.received[topic]

        def record(msg: Any) -> None:
            with self._lock:
                rec.messages.append(msg)
                rec.arrivals.append(time.monotonic())

        return record

    def wait_for(self, topic: str, count: int = 1, timeout: float = 10.0,
                 after: float = 0.0) -> bool:
        """Block until ``count`` messages arrived on ``topic`` after ``after`` (or timeout)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if sum(1 for t in self.received[topic].arrivals if t >= after) >= count:
                    return True
            time.sleep(0.01)
        return False

    def latest(self, topic: str) -> Any:
        """The newest message on a topic (None if none yet)."""
        with self._lock:
            msgs = self.received[topic].messages
            return msgs[-1] if msgs else None
