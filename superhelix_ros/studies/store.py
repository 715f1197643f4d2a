"""The results file of a sweep: CSV, one row per point, appended and synced as each point
finishes, so an interrupted sweep (Ctrl-C, SIGKILL, a crash) keeps every finished row.

Reading skips a torn last line (a kill in the middle of a write). When a sweep completes, the
file is rewritten (atomically) in grid order, so its content does not depend on scheduling.
One process at a time writes a results file: a store holds an exclusive lock on the hidden
``.NAME.lock`` beside it for its life (POSIX ``flock``), and a second store of the same file
is refused while the first is open (two sweeps into one file lost each other's rows).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import math
import numbers
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..model.errors import SuperhelixError
from ..model.gait import GAIT_FIELDS
from ..paths import refuse_special
from .evaluate import COLUMNS, STATUSES

__all__ = ["ResultStore", "read_rows"]

#: The columns that are a point's gait inputs.
INPUTS = (*GAIT_FIELDS, "eps")

_TEXT = {"key", "species", "chirality", "model", "status", "error"}
_INT = {"modes", "panels", "time_samples"}
_BOOL = {"converged": {"True": True, "False": False}}


def _parse(name: str, text: str) -> Any:
    if text == "":
        return None
    if name in _TEXT:
        return text
    if name in _BOOL:
        if text not in _BOOL[name]:
            raise ValueError(f"{name} = {text!r}: allowed True or False")
        return _BOOL[name][text]
    if name in _INT:
        return int(text)
    return float(text)


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = float(value)
        return repr(value) if math.isfinite(value) else str(value)
    return " ".join(str(value).split("\n"))


def read_rows(path: str | os.PathLike) -> tuple[list[dict[str, Any]], int]:
    """Rows of a results file (typed) and the number of torn or malformed lines skipped."""
    path = Path(path)
    if not path.exists():
        return [], 0
    text = path.read_text(errors="replace")  # a line of undecodable bytes is skipped below
    lines = text.splitlines(keepends=True)
    if not lines:
        return [], 0
    header = next(csv.reader([lines[0]]))
    if header != list(COLUMNS):
        raise SuperhelixError(f"{path} is not a results file of this version: expected the "
                              f"columns {', '.join(COLUMNS)}")
    rows, skipped = [], 0
    for line in lines[1:]:
        if not line.endswith("\n"):
            skipped += 1  # torn by a kill mid-write
            continue
        fields = next(csv.reader([line]), [])
        if len(fields) != len(COLUMNS):
            skipped += 1
            continue
        try:
            row = {c: _parse(c, v) for c, v in zip(COLUMNS, fields, strict=True)}
        except ValueError:
            skipped += 1
            continue
        if not row["key"] or row["status"] not in STATUSES:
            skipped += 1  # a blank key or an unknown status is not trusted
            continue
        if any(isinstance(row.get(k), float) and not math.isfinite(row[k]) for k in INPUTS):
            skipped += 1  # a gait input that is no number describes no point
            continue
        rows.append(row)
    return rows, skipped


def better_row(earlier: Mapping[str, Any], later: Mapping[str, Any]) -> Mapping[str, Any]:
    """Of two rows with one key: a result over a failure, then the one asked for the tighter
    tolerance (a rerun at a tighter ``--tol`` appends it, certified or not), then the
    certified over the unconverged, then the later."""
    def rank(row: Mapping[str, Any]) -> tuple[bool, float, bool]:
        tol = row.get("tolerance")
        return (row.get("status") != "error", -tol if isinstance(tol, float) else -math.inf,
                row.get("status") == "ok")

    return earlier if rank(earlier) > rank(later) else later


class ResultStore:
    """Append-only results file; ``done`` holds the keys already in it."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        refuse_special(self.path, "the results file")  # before any lock file beside it
        if self.path.is_dir():
            raise SuperhelixError(f"the results file {self.path} is a directory: allowed a "
                                  "file path (new or a results file to resume)")
        blocking = next((p for p in self.path.parents if p.exists() and not p.is_dir()), None)
        if blocking is not None:
            raise SuperhelixError(f"cannot write the results file {self.path}: {blocking} is "
                                  "a file, not a directory")
        self._lock = _lock(self.path)
        try:
            rows, self.skipped = read_rows(self.path)
        except OSError as err:
            raise SuperhelixError(f"cannot read the results file {self.path}: "
                                  f"{err.strerror or err}") from None
        self.rows: dict[str, dict[str, Any]] = {}
        #: rows dropped because a better row has the same key (see :func:`better_row`)
        self.duplicates = 0
        for row in rows:
            kept = self.rows.get(row["key"])
            if kept is not None:
                self.duplicates += 1
                row = better_row(kept, row)
            self.rows[row["key"]] = row
        if self.skipped or self.duplicates or not self.path.exists():
            self._rewrite(self.rows.values())

    @property
    def done(self) -> set[str]:
        """Keys of the finished points (ok or error)."""
        return set(self.rows)

    def forget_failed(self) -> int:
        """Drop the error rows (to retry them); returns how many."""
        failed = [k for k, r in self.rows.items() if r["status"] == "error"]
        for key in failed:
            del self.rows[key]
        self._rewrite(self.rows.values())
        return len(failed)

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one finished row and sync it to disk."""
        self.rows[row["key"]] = dict(row)
        with open(self.path, "a", newline="") as f:
            csv.writer(f, lineterminator="\n").writerow([_format(row.get(c)) for c in COLUMNS])
            f.flush()
            os.fsync(f.fileno())

    def finalize(self, order: Iterable[str]) -> list[dict[str, Any]]:
        """Rewrite in the given key order (then any others); returns those rows."""
        order = [k for k in order if k in self.rows]
        rest = [k for k in self.rows if k not in set(order)]
        rows = [self.rows[k] for k in order + rest]
        self._rewrite(rows)
        return [self.rows[k] for k in order]

    def close(self) -> None:
        """Release the file for another process (the store is not used after this)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()

    def _rewrite(self, rows: Iterable[Mapping[str, Any]]) -> None:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([_format(row.get(c)) for c in COLUMNS])
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(buf.getvalue())
            os.replace(tmp, self.path)
        except OSError as err:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            raise SuperhelixError(f"cannot write the results file {self.path}: "
                                  f"{err.strerror or err}") from None


def _lock(path: Path) -> int | None:
    """An exclusive ``flock`` on ``.NAME.lock`` beside ``path`` (its file descriptor), or
    SuperhelixError when another store holds it; None where there is no ``flock``."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        return None
    path = path.resolve()  # one lock whatever link or relative name reaches the file
    lock = path.with_name(f".{path.name}.lock")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise SuperhelixError(f"cannot write the results file {path}: {err.strerror or err}"
                              ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        os.close(fd)
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise SuperhelixError(f"the results file {path} is being written by another sweep "
                                  "(its lock file is held): allowed one sweep per results file "
                                  "at a time (wait for it, or give another --out)") from None
        raise SuperhelixError(f"cannot lock the results file {path}: {err.strerror or err}"
                              ) from None
    return fd
