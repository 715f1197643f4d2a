"""The real-time tick schedule, on an injectable steady clock (``time.monotonic`` by default).

Tick k after an anchor is due at ``wall0 + k / rate`` and carries the state of simulation time
exactly ``sim0 + k · dt`` (dt = real_time_factor / rate). A loop that falls behind jumps to the
newest due tick: the skipped ticks are counted as overruns and never published late.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

__all__ = ["TickClock"]


class TickClock:
    """The schedule of one run (see the module docstring). ``now`` is the clock (s)."""

    def __init__(self, rate: float, dt: float, sim_time: float = 0.0,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.now = now
        self.overruns = 0
        self.anchor(rate, dt, sim_time)

    def anchor(self, rate: float, dt: float, sim_time: float) -> None:
        """Restart the count now: tick k is due k/rate later, at simulation time sim + k·dt."""
        self.rate, self.dt = rate, dt
        self.wall0, self.sim0 = self.now(), sim_time
        self.tick = 0

    def wait(self) -> float:
        """Seconds until the next tick is due (≤ 0: due now)."""
        return self.wall0 + (self.tick + 1) / self.rate - self.now()

    def advance(self) -> tuple[int, int, int]:
        """Move to the newest due tick: returns (previous tick, new tick, skipped ticks)."""
        due = max(self.tick + 1, math.floor((self.now() - self.wall0) * self.rate + 1e-9))
        skipped = due - self.tick - 1
        self.overruns += skipped
        previous, self.tick = self.tick, due
        return previous, due, skipped

    def sim_time(self, tick: int | None = None) -> float:
        """Simulation time of a tick (default: the current one)."""
        return self.sim0 + (self.tick if tick is None else tick) * self.dt

    def crossed(self, rate: float, previous: int, now: int) -> bool:
        """True when a ``rate`` Hz sub-sampling of the ticks is due in (previous, now]."""
        return rate > 0 and (math.floor(now * rate / self.rate)
                             > math.floor(previous * rate / self.rate))
