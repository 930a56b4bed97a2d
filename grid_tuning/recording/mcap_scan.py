"""The record-by-record scan of an MCAP file, which works on files without summary or
footer (a recorder that was killed) and stops at the first damaged record: what it read,
and what is wrong after it."""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import get_chunk_data_stream

from grid_tuning.recording.bag_info import BagError

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LENGTH = 20  # summary_start, summary_offset_start (u64 each), summary_crc (u32)
_MAX_RECORD = 4 * 2**30


@dataclass
class Scan:
    path: str
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    messages: list[Message] = field(default_factory=list)
    channel_counts: dict[int, int] = field(default_factory=dict)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    chunk_count: int = 0
    compressions: set[str] = field(default_factory=set)
    footer: bool = False
    problem: str = ""
    valid_bytes: int = 0

    def error(self, problem: str | None = None) -> BagError:
        return BagError(self.path, problem or self.problem, messages_recovered=self.message_count,
                        recovered_until_ns=self.end_ns, valid_bytes=self.valid_bytes,
                        size=self.size)


def _parse(opcode: int, body: bytes):
    stream = ReadDataStream(io.BytesIO(body))
    readers = {Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read,
               Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
               Opcode.METADATA: Metadata.read, Opcode.FOOTER: Footer.read,
               Opcode.DATA_END: DataEnd.read, Opcode.STATISTICS: Statistics.read}
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    reader = readers.get(opcode)
    return reader(stream) if reader else None


def _records(data: bytes) -> Iterator[tuple[int, int, bytes]]:
    """(offset, opcode, body) of each record in ``data``; raises ValueError when cut short."""
    offset = 0
    while offset < len(data):
        if len(data) - offset < 9:
            raise ValueError(f"{len(data) - offset} stray byte(s) at the end")
        opcode, length = struct.unpack_from("<BQ", data, offset)
        if offset + 9 + length > len(data):
            raise ValueError(f"record at byte {offset} (opcode 0x{opcode:02x}) claims "
                             f"{length} bytes, only {len(data) - offset - 9} left")
        yield offset, opcode, data[offset + 9: offset + 9 + length]
        offset += 9 + length


def scan_file(path: Path, *, keep_messages: bool) -> Scan:
    size = path.stat().st_size
    scan = Scan(str(path), size)
    with open(path, "rb") as f:
        magic = f.read(8)
        if magic != MAGIC:
            what = "is empty" if not magic else f"does not start with the MCAP magic ({magic!r})"
            scan.problem = f"not an MCAP file: it {what}"
            return scan
        offset = 8
        scan.valid_bytes = 8
        while True:
            head = f.read(9)
            if not head:
                scan.problem = ("truncated: the file ends without summary and footer "
                                "(the recorder did not finish it, e.g. it was killed)")
                return scan
            if len(head) < 9:
                scan.problem = f"truncated: cut off inside the record starting at byte {offset}"
                return scan
            opcode, length = struct.unpack("<BQ", head)
            if opcode == 0 or length > _MAX_RECORD:
                scan.problem = (f"corrupt: garbage at byte {offset} (opcode 0x{opcode:02x}, "
                                f"length {length})")
                return scan
            if offset + 9 + length > size:
                scan.problem = (f"truncated: the record at byte {offset} (opcode "
                                f"0x{opcode:02x}) needs {length} bytes, the file has "
                                f"{size - offset - 9} more")
                return scan
            body = f.read(length)
            try:
                _absorb(scan, opcode, body, keep_messages)
            except Exception as exc:  # noqa: BLE001 - any decoding failure means damage
                scan.problem = (f"corrupt: the record at byte {offset} (opcode 0x{opcode:02x},"
                                f" {length} bytes) cannot be read ({type(exc).__name__}: {exc})")
                return scan
            offset += 9 + length
            scan.valid_bytes = offset
            if opcode == Opcode.FOOTER:
                scan.footer = True
                if f.read(8) != MAGIC:
                    scan.problem = "truncated: the closing magic after the footer is missing"
                return scan


def _absorb(scan: Scan, opcode: int, body: bytes, keep_messages: bool) -> None:
    record = _parse(opcode, body)
    if isinstance(record, Chunk):
        stream, length = get_chunk_data_stream(record, validate_crc=True)
        inner = stream.read(length) if length else b""
        parsed = [_parse(op, sub) for _, op, sub in _records(inner)]
        # Only a chunk read in full counts (a chunk is written at once, so it is all or nothing).
        known = set(scan.channels) | {r.id for r in parsed if isinstance(r, Channel)}
        for item in parsed:
            if isinstance(item, Message) and item.channel_id not in known:
                raise ValueError(f"message on unknown channel {item.channel_id}")
        scan.chunk_count += 1
        scan.compressions.add(record.compression or "none")
        for item in parsed:
            _add(scan, item, keep_messages)
    else:
        _add(scan, record, keep_messages)


def _add(scan: Scan, record, keep_messages: bool) -> None:
    if isinstance(record, Header):
        scan.header = record
    elif isinstance(record, Schema):
        scan.schemas[record.id] = record
    elif isinstance(record, Channel):
        scan.channels[record.id] = record
    elif isinstance(record, Metadata):
        scan.metadata.append((record.name, dict(record.metadata)))
    elif isinstance(record, Message):
        if record.channel_id not in scan.channels:
            raise ValueError(f"message on unknown channel {record.channel_id}")
        scan.message_count += 1
        scan.channel_counts[record.channel_id] = scan.channel_counts.get(record.channel_id, 0) + 1
        t = record.log_time
        scan.start_ns = t if scan.start_ns is None else min(scan.start_ns, t)
        scan.end_ns = t if scan.end_ns is None else max(scan.end_ns, t)
        if keep_messages:
            scan.messages.append(record)


def footer_ok(path: Path) -> bool:
    size = path.stat().st_size
    if size < 8 + 9 + _FOOTER_LENGTH + 8:
        return False
    with open(path, "rb") as f:
        if f.read(8) != MAGIC:
            return False
        f.seek(-(9 + _FOOTER_LENGTH + 8), os.SEEK_END)
        tail = f.read()
    return tail[-8:] == MAGIC and tail[0] == Opcode.FOOTER and struct.unpack_from(
        "<Q", tail, 1)[0] == _FOOTER_LENGTH
