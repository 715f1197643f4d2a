"""Reading MCAP bags (ours or rosbag2's) by scanning, so a truncated recording still yields
every complete chunk; repair of a truncated bag; decoding CDR into message objects.

A bag is a ``.mcap`` file or a rosbag2 directory (``metadata.yaml`` naming the files, or the
``*.mcap`` files in it). Records are read in file order with mcap's StreamReader; a file that
ends early (no footer: the recording was killed) stops at the last complete record with a
warning. Only CDR channels with ``ros2msg`` (or ``ros2idl``) schemas are decoded; others are
skipped with a warning naming them. Decoding needs the message package installed
(``rclpy.serialization``; the only ROS import here, loaded lazily).
"""

from __future__ import annotations

import importlib
import os
import stat
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ..paths import open_regular, writer_name, writer_of
from .errors import BagError
from .recovery import MAGIC, Recovered, damage_warning, recover

__all__ = ["BagMessage", "Bag", "open_bag", "bag_files", "message_class", "decode", "repair",
           "repaired_name", "DECODABLE_ENCODINGS"]

DECODABLE_ENCODINGS = ("ros2msg", "ros2idl")


@dataclass(frozen=True)
class BagMessage:
    """One message: topic, type ``pkg/msg/Type``, times (ns), sequence and CDR bytes."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class Bag:
    """What a scan of a bag found: channels (topic → type, encoding, metadata), schemas,
    metadata records (in order), per-topic counts, and the warnings of the scan."""

    path: Path
    files: list[Path]
    topics: dict[str, dict[str, Any]] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    complete: bool = True

    def messages(self, topics: list[str] | None = None) -> Iterator[BagMessage]:
        """Messages of the decodable topics (all, or those listed), in file order."""
        wanted = None if topics is None else set(topics)
        for msg in _scan(self, decodable_only=True):
            if wanted is None or msg.topic in wanted:
                yield msg

    def topic_metadata(self, name: str) -> dict[str, str]:
        """The last metadata record called ``name`` ({} if none)."""
        found = [data for n, data in self.metadata if n == name]
        return found[-1] if found else {}


def bag_files(path: str | os.PathLike) -> list[Path]:
    """The MCAP files of a bag path (a file, or a rosbag2 directory)."""
    if not str(path).strip():
        raise BagError("the bag path is empty: allowed an MCAP file or a rosbag2 directory")
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagError(f"bag {path} is neither a file nor a directory (a device or a pipe): "
                       "allowed an MCAP file or a rosbag2 directory")
    meta = path / "metadata.yaml"
    if meta.is_file():
        info = None
        try:
            info = yaml.safe_load(meta.read_text(errors="replace"))
            names = info["rosbag2_bagfile_information"]["relative_file_paths"]
        except (yaml.YAMLError, KeyError, TypeError, RecursionError) as err:
            if isinstance(err, RecursionError):
                reason = "nested too deeply"
            elif isinstance(err, yaml.YAMLError):
                reason = str(err).splitlines()[0]
            elif info is None:
                reason = "empty"
            elif isinstance(err, KeyError):
                reason = f"missing key {err}"
            else:
                reason = str(err)
            raise BagError(f"malformed {meta} ({reason}): allowed a rosbag2 metadata.yaml "
                           "with rosbag2_bagfile_information.relative_file_paths, a list of "
                           "file names") from None
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise BagError(f"malformed {meta}: relative_file_paths = {names!r}: allowed a list "
                           "of file names")
        files = [path / Path(n).name for n in names]
    else:
        files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"bag directory {path} holds no .mcap file")
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise BagError(f"bag {path} names missing files: {', '.join(missing)}")
    return files


def live_warning(file: Path) -> str | None:
    """The line for a file that its writer still holds (:func:`~superhelix_ros.paths.hold`),
    or None: a live recording ends early because it has not ended yet."""
    pid = writer_of(file)
    if pid is None:
        return None
    return (f"{file.name} is still being written (by {writer_name(pid)}): read what it holds "
            "so far (its last second or so may be missing)")


def _records(bag: Bag, file: Path) -> Iterator[Any]:
    """Records of one file; a truncated or corrupt tail ends the scan with a warning (a file
    still being written says so instead of calling itself damaged)."""
    with open_regular(file) as f:
        head = f.read(8)
        if head != MAGIC:
            raise BagError(f"{file} is not an MCAP file (bad magic {head[:8]!r})")
        f.seek(0)
        reader = StreamReader(f, validate_crcs=True)
        count = 0
        try:
            for record in reader.records:
                count += 1
                yield record
        except Exception as err:  # noqa: BLE001 - any damage ends the scan, reported
            bag.complete = False
            f.seek(-8, os.SEEK_END)
            warning = live_warning(file) or damage_warning(file, count, err,
                                                           f.read(8) == MAGIC)
            if warning not in bag.warnings:
                bag.warnings.append(warning)


def _scan(bag: Bag, decodable_only: bool = False, collect: bool = False) -> Iterator[BagMessage]:
    for file in bag.files:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in _records(bag, file):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                if collect:
                    _note_channel(bag, record, schemas.get(record.schema_id))
            elif isinstance(record, Metadata) and collect:
                bag.metadata.append((record.name, dict(record.metadata)))
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    continue
                info = bag.topics.get(channel.topic, {})
                if decodable_only and info.get("skip"):
                    continue
                if collect:
                    bag.counts[channel.topic] = bag.counts.get(channel.topic, 0) + 1
                schema = schemas.get(channel.schema_id)
                yield BagMessage(channel.topic, schema.name if schema else "", record.log_time,
                                 record.publish_time, record.sequence, record.data)


def _note_channel(bag: Bag, channel: Channel, schema: Schema | None) -> None:
    if channel.topic in bag.topics:  # channels repeat in the summary section
        return
    encoding = schema.encoding if schema else ""
    info = {"type": schema.name if schema else "", "schema_encoding": encoding,
            "message_encoding": channel.message_encoding, "metadata": dict(channel.metadata),
            "schema": schema.data.decode(errors="replace") if schema else "", "skip": ""}
    if channel.message_encoding != "cdr":
        info["skip"] = (f"message encoding {channel.message_encoding!r} (allowed cdr)")
    elif encoding not in DECODABLE_ENCODINGS:
        info["skip"] = (f"schema encoding {encoding!r} (allowed "
                        f"{', '.join(DECODABLE_ENCODINGS)})")
    if info["skip"]:
        bag.warnings.append(f"skipped topic {channel.topic}: {info['skip']}")
    bag.topics[channel.topic] = info


def open_bag(path: str | os.PathLike) -> Bag:
    """Scan a bag once for its topics, metadata and counts (messages are read again lazily
    by :meth:`Bag.messages`). Raises BagError if it is not a readable MCAP at all."""
    bag = Bag(Path(path), bag_files(path))
    for _ in _scan(bag, collect=True):
        pass
    return bag


def message_class(type_name: str) -> type:
    """The installed Python class of ``pkg/msg/Type`` (BagError if not installed)."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise BagError(f"type {type_name!r} is not a message type: allowed pkg/msg/Type")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"type {type_name} cannot be decoded: its message package "
                       f"{parts[0]!r} is not installed") from None


def decode(msg: BagMessage) -> Any:
    """CDR bytes → message object of the installed type."""
    from rclpy.serialization import deserialize_message

    cls = message_class(msg.type_name)
    try:
        return deserialize_message(msg.data, cls)
    except Exception as err:  # noqa: BLE001 - rclpy raises plain exceptions on bad CDR
        raise BagError(f"message {msg.sequence} on {msg.topic} does not decode as "
                       f"{msg.type_name}: {err}") from None


def repaired_name(path: Path) -> Path:
    """Where ``bag repair`` writes by default: ``NAME.repaired.mcap`` beside the input file,
    or beside a bag directory (never inside it, where it would join the bag)."""
    path = Path(path)
    stem = path.name[:-5] if path.name.endswith(".mcap") else path.name
    return path.with_name(stem + ".repaired.mcap")


def repair(path: str | os.PathLike, output: str | os.PathLike | None = None,
           in_place: bool = False) -> tuple[Path, Bag, Recovered]:
    """Rewrite a damaged or truncated bag file with everything :func:`~.recovery.recover`
    finds and a proper summary and footer. The input is never modified unless ``in_place``
    (an MCAP file, not a bag directory; a symbolic link's target is replaced): by default the
    result goes to :func:`repaired_name`, or to ``output``; an existing output is refused. In
    place, the result is written beside the input, read back and checked, and only then moved
    over it. A file in which nothing at all can be recovered is refused and nothing written."""
    files = bag_files(path)
    if len(files) != 1:
        raise BagError(f"repair takes one MCAP file; {path} has {len(files)}")
    if in_place and output is not None:
        raise BagError("repair: give either an output (-o) or --in-place, not both")
    if in_place and Path(path).is_dir():
        raise BagError(f"repair --in-place takes an MCAP file, not the bag directory {path} "
                       "(its metadata.yaml would no longer match): give -o instead")
    source = files[0].resolve() if in_place else files[0]
    if in_place:
        pid = writer_of(source)
        if pid is not None:
            raise BagError(f"{source} is being written by {writer_name(pid)}: repair "
                           "--in-place would replace a live recording (wait until it ends, or "
                           "give -o for a copy of what it holds so far)")
    target = source if in_place else Path(output) if output is not None else repaired_name(
        Path(path))
    if not in_place and (target.exists() or target.is_symlink()):
        raise BagError(f"{target} already exists: repair never overwrites (remove it, give "
                       "another -o, or use --in-place to replace the input)")
    with open_regular(source) as f:
        magic = f.read(8) == MAGIC
    found = recover(source)  # the one read of the input
    if not found.channels and not found.messages:
        what = "not an MCAP file (bad magic)" if not magic else "an MCAP file"
        raise BagError(f"{source} is {what} with no intact record to recover: nothing written")
    bag = Bag(Path(path), files, complete=found.complete)
    if found.scan_warning:  # what a plain read meets (a live file is not damaged)
        bag.warnings.append(live_warning(source) or found.scan_warning)
    for channel in found.channels.values():
        _note_channel(bag, channel, found.schemas.get(channel.schema_id))
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".repair",
                                    dir=target.parent)
    except OSError as err:
        raise BagError(f"cannot write the repaired bag {target}: {err.strerror}") from None
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            writer.start(profile="ros2", library="superhelix_ros repair")
            schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                          for sid, s in found.schemas.items()}
            channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                        schema_ids.get(c.schema_id, 0),
                                                        dict(c.metadata))
                           for cid, c in found.channels.items()}
            for record in found.metadata:
                writer.add_metadata(record.name, dict(record.metadata))
            for msg in found.messages:
                writer.add_message(channel_ids[msg.channel_id], msg.log_time, msg.data,
                                   msg.publish_time, msg.sequence)
                topic = found.channels[msg.channel_id].topic
                bag.counts[topic] = bag.counts.get(topic, 0) + 1
            writer.finish()
        check = open_bag(tmp)
        if not check.complete or sum(check.counts.values()) != len(found.messages):
            raise BagError(f"the repaired copy of {source} did not read back whole; the input "
                           "is left as it was")
        os.chmod(tmp, stat.S_IMODE(source.stat().st_mode))  # the input's (mkstemp's is 0600)
        os.replace(tmp, target)
    except OSError as err:
        raise BagError(f"cannot write the repaired bag {target}: {err.strerror}") from None
    finally:
        tmp.unlink(missing_ok=True)  # a refused or failed repair leaves nothing behind
    return target, bag, found
