"""Gait changes off the publishing path: a period solve on a worker thread, the newest
request wins (an older result is dropped, a request not yet started is never solved, and a
solve in progress stops at its next time sample once a newer request arrives). A solve first
offers a provisional gait (good to 1e-2) and goes on to the requested tolerance: both are
delivered, the provisional one as soon as it exists."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .config import SwimmerConfig
from .engine import PreparedGait, prepare

__all__ = ["GaitChange", "GaitWorker"]


class _Superseded(Exception):
    """Raised inside a solve whose request is no longer the newest."""


@dataclass(frozen=True)
class GaitChange:
    """The outcome of one request: the prepared gait (None on failure), the error text, the
    latency from request to result (s), ``provisional`` for the early gait of a solve still
    refining, and the exception of a failure."""

    config: SwimmerConfig
    prepared: PreparedGait | None
    error: str
    latency: float
    provisional: bool = False
    exception: BaseException | None = None


class GaitWorker:
    """``request(config)`` starts (or queues behind the running solve) a preparation;
    ``take()`` returns the newest finished change once; ``cancel()`` drops what is pending."""

    def __init__(self, prepare_gait: Callable[..., PreparedGait] = prepare,
                 now: Callable[[], float] = time.monotonic,
                 note: Callable[[SwimmerConfig, str], None] | None = None) -> None:
        self._prepare = prepare_gait
        self._now = now
        self._note = note
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._solving = threading.Lock()
        self._generation = 0
        self._done: GaitChange | None = None
        self.pending: SwimmerConfig | None = None

    def request(self, config: SwimmerConfig) -> None:
        """Prepare ``config`` on a worker thread; any older request is superseded."""
        with self._lock:
            self._generation += 1
            generation, self._done, self.pending = self._generation, None, config
        requested = self._now()
        threading.Thread(target=self._work, args=(config, generation, requested),
                         name="gait-solver", daemon=True).start()

    def cancel(self) -> None:
        """Forget every request (a result still being computed is dropped when it ends)."""
        with self._lock:
            self._generation += 1
            self._done, self.pending = None, None

    def take(self) -> GaitChange | None:
        """The newest finished change, once (None if there is none); a provisional change
        leaves its request pending."""
        with self._lock:
            done, self._done = self._done, None
            if done is not None and not done.provisional:
                self.pending = None
            return done

    def wait(self, timeout: float | None = None) -> GaitChange | None:
        """Block until a change (provisional or final) is ready, then :meth:`take` it."""
        with self._arrived:
            self._arrived.wait_for(lambda: self._done is not None, timeout)
        return self.take()

    def _deliver(self, generation: int, change: GaitChange) -> None:
        with self._lock:
            if generation == self._generation:
                self._done = change
                self._arrived.notify_all()

    def _current(self, generation: int) -> bool:
        with self._lock:
            return generation == self._generation

    def _work(self, config: SwimmerConfig, generation: int, requested: float) -> None:
        with self._solving:  # one solve at a time: both cores stay with the real-time loop
            if not self._current(generation):
                return  # superseded before it started
            def progress(text: str) -> None:
                if not self._current(generation):
                    raise _Superseded
                if self._note is not None:
                    self._note(config, text)

            def offer(prepared: PreparedGait) -> None:
                if not self._current(generation):
                    raise _Superseded
                self._deliver(generation, GaitChange(config, prepared, "",
                                                     self._now() - requested, True))

            failure = None
            try:
                prepared, error = self._prepare(config, progress, offer), ""
            except _Superseded:
                return
            except Exception as err:  # any failure ends the request, with its type
                prepared, error, failure = None, f"{type(err).__name__}: {err}", err
            self._deliver(generation, GaitChange(config, prepared, error,
                                                 self._now() - requested, exception=failure))
