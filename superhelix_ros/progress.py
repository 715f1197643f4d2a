"""A one-line text progress bar with elapsed time and ETA, on stderr."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``[#####.....]  42.0%  12.3s  ETA 17s  label``; ETA from the mean rate so far. On a
    terminal it is redrawn in place at most every ``interval`` seconds (always at the start and
    the end); on anything else (a log, a pipe) it writes a whole line at most every
    ``log_interval`` seconds and at the end, so a long run under nohup or CI still shows it
    is alive without filling the log."""

    def __init__(self, total: float, width: int = 30, stream=sys.stderr,
                 interval: float = 0.2, log_interval: float = 30.0) -> None:
        self.total, self.width, self.stream, self.interval = total, width, stream, interval
        self.log_interval = log_interval
        self.start = time.perf_counter()
        self._drawn = -1.0
        self._open = False  # a terminal line not yet ended
        isatty = getattr(stream, "isatty", None)
        self.terminal = bool(isatty and isatty())

    def update(self, done: float, label: str = "") -> None:
        """Draw at ``done`` of ``total`` units of work."""
        now = time.perf_counter()
        if self.terminal:
            if 0 < done < self.total and now - self._drawn < self.interval:
                return
        elif done < self.total and now - max(self._drawn, self.start) < self.log_interval:
            return
        self._drawn = now
        frac = min(1.0, done / self.total) if self.total else 1.0
        fill = int(round(frac * self.width))
        elapsed = now - self.start
        eta = f"ETA {elapsed * (1 - frac) / frac:5.0f}s" if 0 < frac < 1 else " " * 9
        line = (f"[{'#' * fill}{'.' * (self.width - fill)}] {frac * 100:5.1f}% "
                f"{elapsed:6.1f}s {eta} {label:<28.28s}")
        if self.terminal:  # redrawn in place
            self.stream.write("\r" + line)
            self._open = True
        else:
            self.stream.write(line.rstrip() + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (if one is open on a terminal)."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False
