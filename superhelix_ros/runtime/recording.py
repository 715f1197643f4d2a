"""Recording a run: the bag's lifecycle (open, declare topics, the run's metadata, write, close)
and its errors, for the node. Messages arrive CDR-serialised; no ROS here.

The bag holds one ``superhelix_ros`` metadata record (the :class:`~..model.record.RunRecord` of
the gait at the start, the parameters, the scales) and one ``superhelix_ros.gait_change`` per
live gait change. A failure to open or to write is kept in :attr:`Recording.error` and reported;
it never stops the caller.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..bag.errors import BagError
from ..bag.writer import METADATA_NAME, BagWriter

__all__ = ["Recording", "BagSession", "TopicSpec"]

#: (topic, ``pkg/msg/Type``, offered QoS as a dict of :func:`superhelix_ros.ros.qos.profile_dict`)
TopicSpec = tuple[str, str, Mapping[str, Any]]


class Recording:
    """One open bag (see the module docstring); ``on_error(text)`` hears of write failures."""

    def __init__(self, path: str, topics: Sequence[TopicSpec], metadata: Mapping[str, str],
                 on_error: Callable[[str], None] | None = None) -> None:
        self.path = path
        self.error = ""
        self._on_error = on_error
        self.bag = BagWriter(path, on_error=self._failed)
        try:
            for topic, type_name, qos in topics:
                self.bag.add_topic(topic, type_name, [qos])
            self.bag.add_metadata(METADATA_NAME, metadata)
        except BagError:
            self.bag.close()
            raise

    @property
    def file_path(self) -> str:
        """The MCAP file written."""
        return str(self.bag.file_path)

    @property
    def messages(self) -> int:
        """Messages written so far."""
        return sum(self.bag.counts.values())

    def _failed(self, message: str) -> None:
        self.error = message
        if self._on_error is not None:
            self._on_error(message)

    def write(self, topic: str, data: bytes, log_time: int) -> None:
        """Queue one CDR message (log time in ns)."""
        self.bag.write(topic, data, log_time)

    def gait_change(self, metadata: Mapping[str, str]) -> None:
        """Record a live gait change."""
        self.bag.add_metadata(f"{METADATA_NAME}.gait_change", metadata)

    def close(self, wait: bool = True) -> None:
        """Finish the bag (summary, footer); with ``wait=False`` on a thread of its own."""
        if wait:
            self.bag.close()
        else:
            threading.Thread(target=self.bag.close, name="bag-close", daemon=False).start()


class BagSession:
    """At most one open :class:`Recording`, switched live (``bag_path``): the old bag is
    finished on a thread of its own, the new one opened; a failure is kept in :attr:`error`
    and logged (``log(level, text)``), and never raises."""

    def __init__(self, log: Callable[[str, str], None]) -> None:
        self._log = log
        self.recording: Recording | None = None
        self.error = ""
        #: every failure of the session (a bag that could not open or stopped early), and a
        #: bag that closed with no message in it: the process's exit status tells of them
        self.failures: list[str] = []

    def switch(self, path: str, topics: Sequence[TopicSpec],
               metadata: Mapping[str, str]) -> None:
        """Close the open bag and, unless ``path`` is '', record to ``path``."""
        old, self.recording, self.error = self.recording, None, ""
        if old is not None:
            old.close(wait=False)
        if not path:
            return
        try:
            self.recording = Recording(path, topics, metadata, on_error=self._failed)
        except BagError as err:
            self._failed(str(err))
            return
        self._log("info", f"recording to {self.recording.file_path}")

    def _failed(self, message: str) -> None:
        self.error = message
        self.failures.append(message)
        self._log("error", f"{message}; recording stopped, publishing continues")

    def write(self, topic: str, data: bytes, log_time: int) -> None:
        """Record one message if a bag is open."""
        recording = self.recording
        if recording is not None:
            recording.write(topic, data, log_time)

    def gait_change(self, metadata: Mapping[str, str]) -> None:
        """Record a live gait change if a bag is open."""
        recording = self.recording
        if recording is not None:
            recording.gait_change(metadata)

    def status(self) -> tuple[str, int]:
        """(file being written or '', messages written)."""
        recording = self.recording
        return (recording.file_path, recording.messages) if recording else ("", 0)

    def close(self) -> None:
        """Finish the open bag and say so."""
        recording, self.recording = self.recording, None
        if recording is not None:
            recording.close()
            if recording.error:
                return  # said when it happened, and kept in failures
            self._log("info", f"bag closed: {recording.file_path} ({recording.messages} "
                              "messages)")
            if not recording.messages:
                self.failures.append(f"{recording.file_path} was closed with no message in it")
