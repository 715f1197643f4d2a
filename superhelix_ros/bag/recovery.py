"""Everything a damaged MCAP file still holds, for ``superhelix bag repair``.

Three passes, each keeping what the previous ones missed. A message is identified by its
channel, times and sequence, counted with multiplicity: a file may hold equal messages (a writer
that leaves the sequence 0), and a later pass keeps a message only beyond the copies already
kept, so nothing whole is ever thinned out.

1. **scan**: the records in file order up to the first damage (what a plain read gives);
2. **index**: if the footer and summary are intact, every chunk the summary's chunk index names
   whose CRC checks, with the schemas and channels of the summary and each metadata record its
   metadata index names (a damaged record in the data section no longer hides the rest);
3. **resync**: without a usable summary, every chunk found by searching the bytes for a chunk
   record whose length, compression and uncompressed CRC check; channels and schemas are taken
   from the chunks themselves.

A chunk whose CRC fails is skipped and counted; its messages are lost. Messages on a channel
no surviving record defines cannot be placed and are counted as lost too.
"""

from __future__ import annotations

import io
import mmap
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.reader import Summary
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader, breakup_chunk

from ..paths import open_regular

__all__ = ["MAGIC", "Recovered", "recover", "damage_warning"]

#: The 8 bytes an MCAP file starts and ends with.
MAGIC = b"\x89MCAP0\r\n"
_CHUNK_OPCODE = 0x06
_FOOTER_OPCODE = 0x02
#: Compression names a chunk may carry (anything else is not a chunk).
_COMPRESSIONS = (b"", b"zstd", b"lz4")


@dataclass
class Recovered:
    """What survives: schemas and channels by id, metadata records, messages (in the order
    found), and the report: messages per pass, chunks skipped, messages the summary says the
    file had (None if unknown) and the passes that ran."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    messages: list[Message] = field(default_factory=list)
    found: dict[str, int] = field(default_factory=dict)
    damaged_chunks: int = 0
    orphans: int = 0
    expected: int | None = None
    complete: bool = True
    #: bytes of the file in no intact chunk, after a byte resynchronisation (None: not run)
    unchunked: int | None = None
    #: what a plain read of the file meets (:func:`damage_warning`; None: it reads whole)
    scan_warning: str | None = None
    #: messages of a plain read beyond the summary's count, dropped (copies outside the index)
    extra: int = 0
    #: the summary section: None (none found), "checked" (its CRC checks) or "damaged"
    summary: str | None = None
    #: where the plain read met the summary section (after the DataEnd record)
    summary_start: int | None = None
    _kept: Counter = field(default_factory=Counter, repr=False)
    _pass: Counter = field(default_factory=Counter, repr=False)
    _source: str = field(default="", repr=False)
    _meta_seen: set = field(default_factory=set, repr=False)

    def add(self, record, source: str) -> None:
        """Keep one record (schemas, channels and metadata once; a message when this pass has
        seen more copies of it than were already kept)."""
        if source != self._source:  # a new pass, matched against the copies kept so far
            self._source, self._pass = source, Counter()
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            key = (record.name, tuple(sorted(record.metadata.items())))
            if key not in self._meta_seen:
                self._meta_seen.add(key)
                self.metadata.append(record)
        elif isinstance(record, Message):
            key = (record.channel_id, record.log_time, record.publish_time, record.sequence)
            self._pass[key] += 1
            if self._pass[key] > self._kept[key]:
                self._kept[key] += 1
                self.messages.append(record)
                self.found[source] = self.found.get(source, 0) + 1


def damage_warning(path: Path, records: int, error: Exception | None, footer: bool) -> str:
    """The one line a plain read of a damaged file gives: where it stopped and why (no footer:
    an interrupted recording; bad magic: not MCAP), and what to run."""
    if error is None:
        return (f"{path.name} is not an MCAP file (bad magic): a plain read gets nothing "
                "(`superhelix bag repair` recovers what the file still holds)")
    if footer:
        what = f"is damaged after record {records} ({type(error).__name__})"
    else:
        what = "ends early (no footer: the recording was interrupted)"
    return (f"{path.name} {what}; read the {records} records before it "
            "(`superhelix bag repair` recovers what the file still holds)")


def _footer(f) -> bool:
    """True when the file ends with the MCAP magic."""
    size = f.seek(0, io.SEEK_END)
    if size < len(MAGIC):
        return False
    f.seek(size - len(MAGIC))
    return f.read(len(MAGIC)) == MAGIC


def _scan(path: Path, out: Recovered) -> None:
    with open_regular(path) as f:
        if f.read(len(MAGIC)) != MAGIC:
            out.complete, out.scan_warning = False, damage_warning(path, 0, None, False)
            return
        f.seek(0)
        count = 0
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                count += 1
                if isinstance(record, DataEnd):  # the summary section starts here
                    out.summary_start = f.tell()
                out.add(record, "scan")
        except Exception as err:  # noqa: BLE001 - any damage ends the plain read
            out.complete = False
            out.scan_warning = damage_warning(path, count, err, _footer(f))


def _chunk_records(chunk: Chunk) -> list:
    return breakup_chunk(chunk, validate_crc=True)


def _summary(path: Path, seen: int | None = None) -> tuple[Summary | None, bool]:
    """The file's summary section and whether its CRC checks (a summary without a CRC counts
    as checked): found where the footer says, whatever the rest (a damaged leading magic
    included), or else where the plain read saw it begin (``seen``: after a chunk cut out the
    footer's offset is stale). (None, False) without a readable footer and summary."""
    foot = 1 + 8 + 20 + len(MAGIC)  # footer record (opcode, length, 20 bytes) and magic
    with open_regular(path) as f:
        size = f.seek(0, io.SEEK_END)
        if size < len(MAGIC) + foot:
            return None, False
        f.seek(size - foot)
        tail = f.read(foot)
        opcode, length, start, _, crc = struct.unpack_from("<BQQQI", tail)
        footer_at = size - foot
        if tail[-len(MAGIC):] != MAGIC or opcode != _FOOTER_OPCODE or length != 20:
            return None, False
        found = None
        for begin in dict.fromkeys(b for b in (start, seen) if b is not None):
            if not len(MAGIC) <= begin < footer_at:
                continue
            f.seek(begin)
            section = f.read(footer_at - begin)
            checked = crc == 0 or zlib.crc32(section + tail[:25]) == crc
            summary = _summary_records(section + tail)
            if summary is not None and (checked or found is None):
                found = (summary, checked)
            if found is not None and found[1]:
                break
    return found if found is not None else (None, False)


def _summary_records(data: bytes) -> Summary | None:
    """The summary records of a summary section followed by the footer (None if damaged)."""
    summary = Summary()
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=True).records:
            if isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
            elif isinstance(record, MetadataIndex):
                summary.metadata_indexes.append(record)
    except Exception:  # noqa: BLE001 - a damaged summary section: no index
        return None
    return summary


def _index(path: Path, out: Recovered, summary: Summary) -> None:
    """Pass 2, on the file's intact ``summary``."""
    with open_regular(path) as f:
        for schema in summary.schemas.values():
            out.add(schema, "index")
        for channel in summary.channels.values():
            out.add(channel, "index")
        for index in summary.metadata_indexes:
            try:
                f.seek(index.offset)
                record = next(StreamReader(f, skip_magic=True).records)
                if isinstance(record, Metadata):
                    out.add(record, "index")
            except Exception:  # noqa: BLE001 - this metadata record is damaged
                pass
        for index in summary.chunk_indexes:
            try:
                records = _indexed_chunk(f, index)
            except Exception:  # noqa: BLE001 - a damaged chunk is skipped
                out.damaged_chunks += 1
                continue
            for record in records:
                out.add(record, "index")


def _indexed_chunk(f, index: ChunkIndex) -> list:
    """The records of the chunk ``index`` names, ValueError unless the bytes there are that
    chunk: its opcode, length, times and sizes as indexed (zeroed or overwritten bytes read as
    an empty chunk with no CRC otherwise) and its CRC."""
    f.seek(index.chunk_start_offset)
    opcode, length = struct.unpack("<BQ", f.read(9))
    if opcode != _CHUNK_OPCODE or length + 9 != index.chunk_length:
        raise ValueError("no chunk record where the index points")
    chunk = Chunk.read(ReadDataStream(f))
    if ((chunk.message_start_time, chunk.message_end_time, chunk.uncompressed_size,
         chunk.compression, len(chunk.data)) != (index.message_start_time,
                                                 index.message_end_time,
                                                 index.uncompressed_size, index.compression,
                                                 index.compressed_size)):
        raise ValueError("the chunk differs from its index entry")
    return _chunk_records(chunk)


def _resync(path: Path, out: Recovered) -> None:
    """Pass 3: every chunk record in the bytes whose framing and CRC check."""
    with open_regular(path) as f:
        size = f.seek(0, io.SEEK_END)
        if size < 9:
            return
        data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        covered = 0
        try:
            pos = data.find(bytes([_CHUNK_OPCODE]), len(MAGIC))
            while 0 <= pos < size - 9:
                end = _chunk_at(data, pos, size, out)
                if end:
                    covered += end - pos
                pos = data.find(bytes([_CHUNK_OPCODE]), end if end else pos + 1)
        finally:
            data.close()
        out.unchunked = max(0, size - len(MAGIC) - covered)


def _chunk_at(data: mmap.mmap, pos: int, size: int, out: Recovered) -> int | None:
    """If a valid chunk record starts at ``pos``, keep its records and return its end."""
    (length,) = struct.unpack_from("<Q", data, pos + 1)
    body = pos + 9
    if length < 40 or body + length > size:
        return None
    (comp_len,) = struct.unpack_from("<I", data, body + 28)
    if comp_len > 4 or bytes(data[body + 32:body + 32 + comp_len]) not in _COMPRESSIONS:
        return None
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[body:body + length])))
        records = _chunk_records(chunk)
    except Exception:  # noqa: BLE001 - not a chunk, or a damaged one
        return None
    for record in records:
        out.add(record, "resync")
    return body + length


def _drop_copies(out: Recovered) -> None:
    """A plain read with more messages than the (checked) count: when the distinct messages
    are exactly the count, the rest are copies (a chunk written twice): keep one of each."""
    seen, kept = set(), []
    for m in out.messages:
        key = (m.channel_id, m.log_time, m.publish_time, m.sequence)
        if key not in seen:
            seen.add(key)
            kept.append(m)
    if len(kept) == out.expected:
        out.extra = len(out.messages) - len(kept)
        out.messages = kept


def recover(path: Path) -> Recovered:
    """Run the passes of the module docstring on one MCAP file. A plain read that ends
    cleanly but holds another number of messages than the summary states (a chunk cut out, or
    copied twice) counts as damaged too; the summary's count is trusted only when its CRC
    checks. When the plain read holds more than the count, the copies beyond it are dropped
    (:func:`_drop_copies`, counted in ``extra``)."""
    out = Recovered()
    _scan(path, out)
    summary, checked = _summary(path, out.summary_start)
    out.summary = None if summary is None else ("checked" if checked else "damaged")
    out.expected = None
    if summary is not None and summary.statistics is not None and checked:
        out.expected = summary.statistics.message_count
    if out.complete and out.summary != "damaged" and (
            out.expected is None or len(out.messages) == out.expected):
        return out
    out.complete = False
    if out.expected is not None and len(out.messages) > out.expected:
        _drop_copies(out)
    elif summary is not None:
        _index(path, out, summary)
    else:
        _resync(path, out)
    known = set(out.channels)
    kept = [m for m in out.messages if m.channel_id in known]
    out.orphans = len(out.messages) - len(kept)
    out.messages = sorted(kept, key=lambda m: m.log_time)
    return out
