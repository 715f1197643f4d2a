"""The diagnostics window: what the real-time loop did since the last report (rates, real-time
factor, tick cost, overruns), and the one status line a user sees on ``/diagnostics``."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["DiagnosticsWindow", "status"]


class DiagnosticsWindow:
    """Counts over the current window; :meth:`close` returns the window's figures and starts
    the next one."""

    def __init__(self, sim_time: float = 0.0, now: Callable[[], float] = time.monotonic) -> None:
        self._now = now
        self._open(sim_time)

    def _open(self, sim_time: float) -> None:
        self.wall0, self.sim0 = self._now(), sim_time
        self.poses = self.clouds = self.overruns = 0
        self.tick_time_sum = self.tick_time_max = 0.0

    def tick(self, seconds: float, skipped: int, cloud: bool) -> None:
        """Record one published tick: its cost (s), the ticks it skipped, whether a cloud went
        out with it."""
        self.poses += 1
        self.clouds += int(cloud)
        self.overruns += skipped
        self.tick_time_sum += seconds
        self.tick_time_max = max(self.tick_time_max, seconds)

    def close(self, sim_time: float) -> dict[str, float]:
        """Rates (Hz), achieved real-time factor, tick time mean/max (ms) and overruns of the
        window; opens the next window."""
        wall = max(self._now() - self.wall0, 1e-9)
        out = {
            "pose_rate_hz": self.poses / wall,
            "cloud_rate_hz": self.clouds / wall,
            "real_time_factor": (sim_time - self.sim0) / wall,
            "tick_time_mean_ms": 1e3 * self.tick_time_sum / max(self.poses, 1),
            "tick_time_max_ms": 1e3 * self.tick_time_max,
            "overruns_window": self.overruns,
            "window_s": wall,
        }
        self._open(sim_time)
        return out


def status(*, paused: bool, overruns: int, window: float, dimensionless: bool,
           gait_error: str, bag_error: str, preparing: str, accuracy: str = "",
           slow: str = "") -> tuple[str, str]:
    """(level, message) of the node, the most severe condition first: a bag error, a failed
    gait change (error); a real-time factor beyond the loop (``slow``), overruns, a gait short
    of its tolerance (``accuracy``, the reason), dimensionless output (warn); preparing,
    paused, running."""
    if bag_error:
        return "error", bag_error
    if gait_error:
        return "error", f"last gait change failed: {gait_error}"
    if slow:
        return "warn", slow
    if overruns:
        return "warn", f"{overruns} ticks overran in the last {window:.1f} s"
    if accuracy:
        return "warn", f"running gait {accuracy}"
    if dimensionless:
        return "warn", "no physical scales: dimensionless output"
    if preparing:
        return "ok", f"preparing {preparing}"
    return "ok", "paused" if paused else "running"

