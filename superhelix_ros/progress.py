"""A one-line text progress bar with elapsed time and ETA, on stderr."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``[#####.....]  42.0%  12.3s  ETA 17s  label``; ETA from the mean rate so far. Redraws
    at most every ``interval`` seconds (always at the start and the end) on a terminal; on
    anything else (a log, a pipe) it writes only the finished bar, once."""

    def __init__(self, total: float, width: int = 30, stream=sys.stderr,
                 interval: float = 0.2) -> None:
        self.total, self.width, self.stream, self.interval = total, width, stream, interval
        self.start = time.perf_counter()
        self._drawn = -1.0
        isatty = getattr(stream, "isatty", None)
        self.terminal = bool(isatty and isatty())

    def update(self, done: float, label: str = "") -> None:
        """Redraw at ``done`` of ``total`` units of work."""
        now = time.perf_counter()
        if done < self.total and not self.terminal:
            return
        if 0 < done < self.total and now - self._drawn < self.interval:
            return
        self._drawn = now
        frac = min(1.0, done / self.total) if self.total else 1.0
        fill = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.start
        eta = f"ETA {elapsed * (1 - frac) / frac:5.0f}s" if 0 < frac < 1 else " " * 9
        start = "\r" if self.terminal else ""  # redrawn in place on a terminal only
        self.stream.write(f"{start}[{'#' * fill}{'.' * (self.width - fill)}] {frac * 100:5.1f}% "
                          f"{elapsed:6.1f}s {eta} {label:<28.28s}")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self._drawn < 0:
            return
        self.stream.write("\n")
        self.stream.flush()
