"""MCAP writer in the ROS 2 profile (docs/ros.md "Bags"), on its own thread, durable against
SIGKILL.

Schemas ``pkg/msg/Type`` (encoding ``ros2msg``, full definition), channels with ``cdr`` encoding
and ``offered_qos_profiles`` / ``topic_type_hash`` metadata, zstd chunks, a summary with
statistics. Messages arrive already CDR-serialised (``rclpy.serialization`` in the caller), so
this module imports no ROS. The file is flushed (the open chunk closed) at least every
``flush_interval`` seconds: a killed process loses at most that much, and what it wrote reads
back by scanning (:func:`superhelix_ros.bag.reader.repair`). A path ending in ``.mcap`` (or an
existing file) is a bare MCAP; any other path is a rosbag2 bag directory with ``metadata.yaml``.
An existing file or a non-empty bag directory is refused (:func:`check_new_bag`): a recording
never replaces another. A FIFO, socket or device is refused too (it would block or lose the
recording), except ``/dev/null``. The file is held with an advisory lock while it is written
(:func:`superhelix_ros.paths.hold`), so ``repair --in-place``, a second writer and ``analyze``
know it is live.
Write errors (full disk, unwritable path) stop the recording, are kept in :attr:`error` and
reported through ``on_error``; the caller keeps running.
"""

from __future__ import annotations

import os
import queue
import stat
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.writer import CompressionType, Writer

from ..paths import hold, is_null_device, special_kind, writer_name, writer_of
from .errors import BagError
from .schema import message_definition, type_hash

__all__ = ["INFINITE", "qos_yaml", "bag_file_path", "check_new_bag", "BagWriter",
           "METADATA_NAME"]

#: rosbag2's spelling of an infinite duration in offered_qos_profiles.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: Name of the MCAP metadata record describing a superhelix run.
METADATA_NAME = "superhelix_ros"


def qos_yaml(profiles: list[Mapping[str, Any]]) -> str:
    """``offered_qos_profiles`` YAML (Jazzy+ string enums) from dicts with ``history``,
    ``depth``, ``reliability``, ``durability`` (strings such as ``keep_last``, ``reliable``,
    ``volatile``); the other policies are the defaults (infinite, automatic)."""
    items = []
    for p in profiles:
        items.append({
            "history": str(p.get("history", "keep_last")),
            "depth": int(p.get("depth", 10)),
            "reliability": str(p.get("reliability", "reliable")),
            "durability": str(p.get("durability", "volatile")),
            "deadline": dict(INFINITE),
            "lifespan": dict(INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(INFINITE),
            "avoid_ros_namespace_conventions": False,
        })
    return yaml.safe_dump(items, default_flow_style=False, sort_keys=False)


def bag_file_path(path: str | os.PathLike) -> tuple[Path, Path | None]:
    """(MCAP file, bag directory or None) for a recording path (see the module docstring)."""
    path = Path(path)
    if path.suffix == ".mcap" or (path.exists() and not path.is_dir()):
        return path, None
    return path / f"{path.name}_0.mcap", path


def check_new_bag(path: str | os.PathLike) -> None:
    """Refuse (BagError) a recording path that would overwrite something: an existing regular
    file, or a bag directory that exists and is not empty; or one the system refuses to look
    at (a name too long, a parent without permission). Nothing recorded is ever replaced."""
    try:
        _check_new_bag(path)
    except OSError as err:
        shown = str(path) if len(str(path)) <= 80 else f"{str(path)[:40]}…{str(path)[-30:]}"
        raise BagError(f"cannot record to {shown} ({len(str(path))} characters): "
                       f"{err.strerror or err}: allowed a new file or an empty directory whose "
                       "path the system accepts") from None


def _check_new_bag(path: str | os.PathLike) -> None:
    file_path, directory = bag_file_path(path)
    target = file_path if directory is None else directory
    blocking = next((p for p in target.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise BagError(f"cannot record to {path}: {blocking} is a file, not a directory")
    if directory is not None and directory.exists() and any(directory.iterdir()):
        raise BagError(f"bag directory {directory} exists and is not empty: allowed a new or "
                       "empty directory (nothing is overwritten)")
    if directory is None and file_path.is_dir():
        raise BagError(f"cannot record to {file_path}: it is a directory whose name ends in "
                       ".mcap: allowed a new .mcap file, or a bag directory without .mcap")
    kind = special_kind(file_path) if directory is None else None
    if kind is not None and not is_null_device(file_path):
        raise BagError(f"cannot record to {file_path}: it is {kind}: allowed a new file, an "
                       "empty directory or /dev/null (a pipe would block, a device lose the "
                       "recording)")
    if directory is None and file_path.is_file():  # /dev/null is no recording
        pid = writer_of(file_path)
        live = "" if pid is None else \
            f" and is being written by {writer_name(pid)}"
        raise BagError(f"{file_path} exists{live}: allowed a path that does not exist yet "
                       "(remove it or choose another name; nothing is overwritten)")
    if directory is None and file_path.is_symlink() and not file_path.exists():
        raise BagError(f"{file_path} is a symbolic link to {os.readlink(file_path)}, which does "
                       "not exist: allowed a path that does not exist yet")


def _create(path: Path) -> BinaryIO:
    """A new file opened for writing, created exclusively: another writer that passed
    :func:`check_new_bag` at the same instant gets BagError instead of truncating this one. A
    device that exists (``/dev/null``) is opened as it is."""
    try:
        stream = open(path, "xb")  # noqa: SIM115 - closed in BagWriter.close()
    except FileExistsError:
        if is_null_device(path):
            return open(path, "wb")  # noqa: SIM115 - nothing recorded to replace
        raise BagError(f"{path} was created by another writer just now: allowed a path that "
                       "does not exist yet (nothing is overwritten)") from None
    hold(stream.fileno())  # "being written", until the file is closed
    return stream


class BagWriter:
    """Thread-backed MCAP writer: :meth:`add_topic`, :meth:`write`, :meth:`add_metadata` are
    cheap and thread-safe (they queue); :meth:`close` finishes the file (summary, footer)."""

    def __init__(self, path: str | os.PathLike, flush_interval: float = 1.0,
                 chunk_size: int = 1 << 20,
                 on_error: Callable[[str], None] | None = None) -> None:
        check_new_bag(path)  # first: it turns what the system refuses into one BagError line
        self.path = Path(path)
        self.file_path, self.directory = bag_file_path(path)
        self.flush_interval = flush_interval
        self.on_error = on_error
        self.error = ""
        self.counts: Counter[str] = Counter()
        self.topics: dict[str, tuple[str, str]] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._times: list[int] = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        try:
            if self.directory is not None:
                self.directory.mkdir(parents=True, exist_ok=True)
            self._stream = _create(self.file_path)
            self._writer = Writer(self._stream, chunk_size=chunk_size,
                                  compression=CompressionType.ZSTD)
            self._writer.start(profile="ros2", library="superhelix_ros")
            self._stream.flush()
        except OSError as err:
            raise BagError(f"cannot record to {self.file_path}: {err.strerror or err}") from None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    # --------------------------------------------------------------- caller side (any thread)
    def add_topic(self, topic: str, type_name: str, qos: list[Mapping[str, Any]]) -> None:
        """Declare a topic of ``pkg/msg/Type`` with the publishers' offered QoS profiles."""
        if topic in self.topics:
            return
        definition = message_definition(type_name)  # fails early on an unknown type
        self.topics[topic] = (type_name, qos_yaml(qos))
        self._queue.put(("topic", topic, type_name, definition))

    def write(self, topic: str, data: bytes, log_time: int | None = None,
              publish_time: int | None = None) -> None:
        """Queue one CDR message; times in ns since the epoch (default: now)."""
        if self.error or self._closed:
            return
        if topic not in self.topics:
            raise BagError(f"topic {topic!r} was not added to the bag: call add_topic first")
        log_time = time.time_ns() if log_time is None else log_time
        self._queue.put(("msg", topic, data, log_time,
                         log_time if publish_time is None else publish_time))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Queue an MCAP metadata record (string → string)."""
        self._queue.put(("meta", name, {str(k): str(v) for k, v in data.items()}))

    def close(self) -> None:
        """Write everything queued, then the summary and footer (and ``metadata.yaml``)."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(("close",))
        self._thread.join()

    # --------------------------------------------------------------- writer thread
    def _run(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                op = self._queue.get(timeout=0.1)
            except queue.Empty:
                op = None
            try:
                if op is not None and op[0] == "close":
                    self._finish()
                    return
                if op is not None and not self.error:
                    self._apply(op)
                if not self.error and time.monotonic() - last_flush >= self.flush_interval:
                    self._writer.flush()
                    last_flush = time.monotonic()
            except Exception as err:  # noqa: BLE001 - any failure ends the recording, reported
                self._fail(err)

    def _apply(self, op: tuple) -> None:
        kind = op[0]
        if kind == "msg":
            _, topic, data, log_time, publish_time = op
            channel = self._channels[topic]
            self._writer.add_message(channel, log_time=log_time, data=data,
                                     publish_time=publish_time, sequence=self.counts[topic])
            self.counts[topic] += 1
            if not self._times:
                self._times = [log_time, log_time]
            self._times[0] = min(self._times[0], log_time)
            self._times[1] = max(self._times[1], log_time)
        elif kind == "topic":
            _, topic, type_name, definition = op
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    type_name, "ros2msg", definition.encode())
            self._channels[topic] = self._writer.register_channel(
                topic, "cdr", self._schemas[type_name],
                {"offered_qos_profiles": self.topics[topic][1],
                 "topic_type_hash": type_hash(type_name)})
        elif kind == "meta":
            self._writer.add_metadata(op[1], op[2])

    def _fail(self, err: Exception) -> None:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        self.error = f"recording to {self.file_path} failed: {reason}"
        try:
            self._stream.close()
        except OSError:
            pass
        if self.on_error is not None:
            self.on_error(self.error)

    def _finish(self) -> None:
        if self.error:
            return
        try:
            self._writer.finish()
            self._stream.flush()
            moved = self._replaced()
            self._stream.close()
            if moved:
                self._fail(OSError(0, f"the file was {moved} while it was being written: "
                                      "what it holds now is not this recording"))
                return
            if self.directory is not None:
                self._write_metadata_yaml()
        except OSError as err:
            self._fail(err)

    def _replaced(self) -> str:
        """'removed' or 'replaced' when the path no longer names the file written, else ''
        (a device is never replaced)."""
        mine = os.fstat(self._stream.fileno())
        if not stat.S_ISREG(mine.st_mode):
            return ""
        try:
            now = os.stat(self.file_path)
        except FileNotFoundError:
            return "removed"
        return "" if (now.st_dev, now.st_ino) == (mine.st_dev, mine.st_ino) else "replaced"

    def _write_metadata_yaml(self) -> None:
        """rosbag2_bagfile_information version 9 beside the MCAP file."""
        start, end = self._times or [0, 0]
        total = sum(self.counts.values())
        topics = [{
            "topic_metadata": {
                "name": topic, "type": type_name, "serialization_format": "cdr",
                "offered_qos_profiles": yaml.safe_load(qos),
                "type_description_hash": type_hash(type_name),
            },
            "message_count": self.counts[topic],
        } for topic, (type_name, qos) in self.topics.items()]
        info = {"rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "relative_file_paths": [self.file_path.name],
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "files": [{"path": self.file_path.name,
                       "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": end - start}, "message_count": total}],
            "custom_data": {},
            "ros_distro": os.environ.get("ROS_DISTRO", "kilted"),
        }}
        (self.directory / "metadata.yaml").write_text(
            yaml.safe_dump(info, default_flow_style=False, sort_keys=False))
