"""A private ROS graph for one test: its own rclpy Context, an executor per node spinning in a
daemon thread, and an orderly teardown (executors, nodes, context)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


class Graph:
    """Nodes created in this graph share one context; each spins on its own thread."""

    def __init__(self, args: list[str] | None = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context)
        self._spinning: list[tuple[Node, SingleThreadedExecutor, threading.Thread]] = []
        self._closing = threading.Event()

    def spin(self, node: Node) -> Node:
        """Spin ``node`` on a thread of its own until :meth:`close`."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(node)
        thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
        thread.start()
        self._spinning.append((node, executor, thread))
        return node

    def _spin(self, executor: SingleThreadedExecutor) -> None:
        """``executor.spin()``; a task that touches a handle the teardown has destroyed
        (rclpy's InvalidHandle from a guard condition) ends the thread quietly once
        :meth:`close` has begun, and is raised before."""
        try:
            executor.spin()
        except Exception:
            if not self._closing.is_set():
                raise

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        """Call a service from the test thread (call_async, then poll the future)."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {client.srv_name} not available")
        return self.wait(client.call_async(request), timeout)

    @staticmethod
    def wait(future: Any, timeout: float = 10.0) -> Any:
        """The result of a future completed by a spinning executor."""
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError("no response")
            time.sleep(0.005)
        return future.result()

    @staticmethod
    def until(condition: Callable[[], bool], timeout: float = 10.0) -> bool:
        """Poll ``condition`` until it holds (True) or the timeout passes (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.01)
        return False

    def close(self) -> None:
        """Stop every executor, destroy every node, shut the context down."""
        self._closing.set()
        for node, executor, thread in self._spinning:
            if hasattr(node, "close"):
                node.close()
            executor.shutdown()
            thread.join(timeout=5)
        for node, _, _ in self._spinning:
            node.destroy_node()
        rclpy.shutdown(context=self.context)
