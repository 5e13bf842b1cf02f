# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
r"""
Read MCAP records without trusting one length in the file.

An MCAP file is the magic ``\x89MCAP0\r\n``, then records ``opcode (u8) length (u64)
content``, then the magic again. Every length, count and offset in it (of a record, a
string, a chunk's compressed and uncompressed sizes, the summary's offsets) may be wrong
in a cut, damaged or crafted file, and the ``mcap`` library allocates what they claim
(``stream.read(length)``). :func:`scan` instead walks the data section record by record:

- a length is checked against the bytes left before anything is read; a record that runs
  past the end stops the walk there (:attr:`Scan.damage` says where and why): after it
  nothing can be found again, as MCAP has no sync marks;
- a chunk is decompressed in pieces of at most :data:`PIECE_BYTES`, never more than it
  claims, and refused past :data:`MAX_CHUNK_BYTES`; a chunk that fails (CRC, compression,
  a record inside it) is skipped and counted, the walk goes on after it;
- a message on a channel no record defines is skipped and counted;
- the summary section (indexes, statistics) is not used: counts, times and channels come
  from the records themselves, so a summary that lies changes nothing.

Each loop advances by at least one record header (9 bytes) per turn, so a walk takes time
linear in the file. Reads are bounded by the file's size and decompression by what the
bytes really expand to (at most :data:`MAX_CHUNK_BYTES` per chunk); no claimed size
sizes an allocation.
"""

from collections import Counter
import dataclasses
import io
import os
from pathlib import Path
import struct
import zlib

import lz4.frame
import zstandard

MAGIC = b'\x89MCAP0\r\n'
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, DATA_END = 0x01, 0x02, 0x03, 0x04, 0x05, \
    0x06, 0x0F
RECORD_HEADER = struct.Struct('<BQ')
MESSAGE_HEADER = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
CHUNK_HEADER = struct.Struct('<QQQI')  # start, end, uncompressed size, uncompressed crc
MAX_CHUNK_BYTES = 128 << 20
"""The largest uncompressed chunk accepted (rosbag2 writes 768 KiB, the mcap library 1 MiB)."""
PIECE_BYTES = 1 << 20
"""Decompression output per step: memory follows the real output, not the claimed size."""


class RecordError(ValueError):
    """One record cannot be read (the message says which field and why)."""


@dataclasses.dataclass
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclasses.dataclass
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclasses.dataclass
class Segment:
    """Messages stored together: one chunk, or one message outside chunks."""

    offset: int  # of its record in the file
    length: int  # of the record, header included
    start_ns: int
    end_ns: int
    channels: frozenset[int]


@dataclasses.dataclass
class Scan:
    """What a walk over an MCAP file found."""

    size: int
    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    counts: Counter = dataclasses.field(default_factory=Counter)  # channel id -> messages
    segments: list[Segment] = dataclasses.field(default_factory=list)
    skipped: Counter = dataclasses.field(default_factory=Counter)  # reason -> records
    good_end: int = len(MAGIC)  # where the last complete record ends
    damage: str | None = None  # why the walk stopped before the data section's end
    messages: list[tuple[int, int, bytes]] | None = None  # when kept: (channel, time, data)

    def skip(self, reason: str) -> None:
        self.skipped[reason] += 1


class _Fields:
    """Fields of one record's content, each read only if it fits."""

    def __init__(self, data: bytes | memoryview, what: str) -> None:
        self.data, self.what, self.offset = memoryview(data), what, 0

    def _take(self, size: int, field: str) -> memoryview:
        if size > len(self.data) - self.offset:
            raise RecordError(f'{self.what}: {field} needs {size} bytes, '
                              f'{len(self.data) - self.offset} are left')
        view = self.data[self.offset:self.offset + size]
        self.offset += size
        return view

    def unpack(self, layout: struct.Struct, field: str) -> tuple:
        return layout.unpack(self._take(layout.size, field))

    def integer(self, size: int, field: str) -> int:
        return int.from_bytes(self._take(size, field), 'little')

    def string(self, field: str) -> str:
        try:
            return str(self._take(self.integer(4, field), field), 'utf-8')
        except UnicodeDecodeError as error:
            raise RecordError(f'{self.what}: {field} is not UTF-8 ({error})') from None

    def blob(self, prefix: int, field: str) -> memoryview:
        return self._take(self.integer(prefix, field), field)

    def rest(self) -> memoryview:
        return self._take(len(self.data) - self.offset, 'data')

    def string_map(self, field: str) -> dict[str, str]:
        inner = _Fields(self.blob(4, field), f'{self.what} {field}')
        pairs = {}
        while inner.offset < len(inner.data):  # each pair takes at least 8 bytes
            key = inner.string('key')
            pairs[key] = inner.string('value')
        return pairs


def records(data: memoryview, what: str):
    """
    Yield ``(opcode, content)`` of the records packed in ``data`` (a chunk's content).

    :raises RecordError: for a record that runs past the end
    """
    offset = 0
    while offset < len(data):
        if len(data) - offset < RECORD_HEADER.size:
            raise RecordError(f'{what}: {len(data) - offset} stray bytes at its end')
        opcode, length = RECORD_HEADER.unpack_from(data, offset)
        offset += RECORD_HEADER.size
        if length > len(data) - offset:
            raise RecordError(f'{what}: a record (opcode {opcode:#04x}) claims {length} '
                              f'bytes, {len(data) - offset} are left')
        yield opcode, data[offset:offset + length]
        offset += length


def parse_schema(content: memoryview) -> Schema:
    fields = _Fields(content, 'schema record')
    schema_id = fields.integer(2, 'id')
    return Schema(schema_id, fields.string('name'), fields.string('encoding'),
                  bytes(fields.blob(4, 'data')))


def parse_channel(content: memoryview) -> Channel:
    fields = _Fields(content, 'channel record')
    channel_id, schema_id = fields.integer(2, 'id'), fields.integer(2, 'schema id')
    return Channel(channel_id, schema_id, fields.string('topic'),
                   fields.string('message encoding'), fields.string_map('metadata'))


def parse_message(content: memoryview) -> tuple[int, int, memoryview]:
    """Return ``(channel id, log time, data)`` of a message record."""
    fields = _Fields(content, 'message record')
    channel_id, _, log_time, _ = fields.unpack(MESSAGE_HEADER, 'header')
    return channel_id, log_time, fields.rest()


def _decompress(compression: str, data: memoryview, size: int) -> bytes:
    """Return a chunk's records: ``data`` expanded to exactly ``size`` bytes, or raise."""
    if size > MAX_CHUNK_BYTES:
        raise RecordError(f'chunk claims {size} bytes uncompressed, more than the '
                          f'{MAX_CHUNK_BYTES >> 20} MiB accepted')
    if compression == '':
        pieces = [bytes(data)]
    elif compression == 'zstd':
        stream = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data),
                                                             read_across_frames=True)
        pieces = _pieces(lambda count: stream.read(count), size)
    elif compression == 'lz4':
        decompressor = lz4.frame.LZ4FrameDecompressor()
        first = [bytes(data)]

        def read(count: int) -> bytes:
            if decompressor.eof:
                return b''
            return decompressor.decompress(first.pop() if first else b'', max_length=count)

        pieces = _pieces(read, size)
    else:
        raise RecordError(f'chunk compression {compression!r} is not one of none, zstd, lz4')
    total = sum(len(piece) for piece in pieces)
    if total != size:
        raise RecordError(f'chunk expands to {total} bytes, not the {size} it claims')
    return b''.join(pieces)


def _pieces(read, size: int) -> list[bytes]:
    """Read at most ``size + 1`` bytes in pieces (one more shows that it claims too few)."""
    pieces, total = [], 0
    try:
        while total <= size:
            piece = read(min(PIECE_BYTES, size + 1 - total))
            if not piece:
                break
            pieces.append(piece)
            total += len(piece)
    except (zstandard.ZstdError, RuntimeError, OSError, ValueError) as error:
        raise RecordError(f'chunk does not decompress ({error})') from None
    return pieces


def parse_chunk(content: memoryview) -> tuple[int, bytes]:
    """Return ``(message start time, its records)``, checked and decompressed."""
    fields = _Fields(content, 'chunk record')
    start, _, size, crc = fields.unpack(CHUNK_HEADER, 'header')
    compression = fields.string('compression')
    inner = _decompress(compression, fields.blob(8, 'records'), size)
    if crc and zlib.crc32(inner) != crc:
        raise RecordError(f'chunk fails its CRC ({zlib.crc32(inner):#010x}, expected '
                          f'{crc:#010x})')
    return start, inner


def _define(scan: Scan, opcode: int, content: memoryview) -> None:
    """Add a schema or channel record; a conflicting redefinition is skipped."""
    record = parse_schema(content) if opcode == SCHEMA else parse_channel(content)
    table = scan.schemas if opcode == SCHEMA else scan.channels
    if record.id == 0 and opcode == SCHEMA:
        scan.skip('schema records with the reserved id 0')
    elif table.setdefault(record.id, record) != record:
        scan.skip(f'{type(record).__name__.lower()} records redefining an id')


def _chunk_segment(scan: Scan, offset: int, content: memoryview, keep: bool) -> None:
    """Add one chunk: all of it, or (damaged) nothing and one count in ``skipped``."""
    definitions, found = [], []
    try:
        _, inner = parse_chunk(content)
        for opcode, record in records(memoryview(inner), 'chunk'):
            if opcode in (SCHEMA, CHANNEL):
                definitions.append((opcode, record))
                parse_schema(record) if opcode == SCHEMA else parse_channel(record)
            elif opcode == MESSAGE:
                channel_id, log_time, data = parse_message(record)
                found.append((channel_id, log_time, bytes(data) if keep else b''))
    except RecordError:
        scan.skip('damaged chunks')
        return
    for opcode, record in definitions:
        _define(scan, opcode, record)
    _add_messages(scan, offset, RECORD_HEADER.size + len(content), found, keep)


def _add_messages(scan: Scan, offset: int, length: int, found: list, keep: bool) -> None:
    if not found:
        return
    times = [log_time for _, log_time, _ in found]
    scan.segments.append(Segment(offset, length, min(times), max(times),
                                 frozenset(channel for channel, _, _ in found)))
    scan.counts.update(channel for channel, _, _ in found)
    if keep:
        scan.messages.extend(found)


def _record(scan: Scan, opcode: int, offset: int, content: memoryview, keep: bool) -> None:
    """Take one top-level record of the data section into the scan."""
    try:
        if opcode in (SCHEMA, CHANNEL):
            _define(scan, opcode, content)
        elif opcode == MESSAGE:
            channel_id, log_time, data = parse_message(content)
            _add_messages(scan, offset, RECORD_HEADER.size + len(content),
                          [(channel_id, log_time, bytes(data) if keep else b'')], keep)
        elif opcode == CHUNK:
            _chunk_segment(scan, offset, content, keep)
    except RecordError:
        scan.skip(f'damaged {"schema" if opcode == SCHEMA else "channel"} records'
                  if opcode in (SCHEMA, CHANNEL) else 'damaged messages')


NEEDED = (SCHEMA, CHANNEL, MESSAGE, CHUNK)


def scan(path: str | os.PathLike, keep_messages: bool = False) -> Scan:
    """
    Walk an MCAP file's data section (the whole file when it has no footer).

    :param path: the ``.mcap`` file
    :param keep_messages: also keep every message, as ``(channel id, log time, data)``
        in file order (bag recovery rewrites them)
    :return: what was found; :attr:`Scan.damage` is None when the walk reached the data
        section's end (``DataEnd`` or the footer)
    :raises RecordError: for a file that does not start with the MCAP magic
    """
    with open(path, 'rb') as stream:
        size = os.fstat(stream.fileno()).st_size
        result = Scan(size=size, messages=[] if keep_messages else None)
        if stream.read(len(MAGIC)) != MAGIC:
            raise RecordError(f'{Path(path).name}: not an MCAP file (no magic at its start)')
        offset = len(MAGIC)
        while offset < size:
            header = stream.read(RECORD_HEADER.size)
            if len(header) < RECORD_HEADER.size:
                result.damage = f'{size - offset} stray bytes at byte {offset}'
                break
            opcode, length = RECORD_HEADER.unpack(header)
            left = size - offset - RECORD_HEADER.size
            if length > left:
                result.damage = (f'the record at byte {offset} (opcode {opcode:#04x}) claims '
                                 f'{length} bytes, {left} are left')
                break
            if opcode in NEEDED:
                _record(result, opcode, offset, memoryview(stream.read(length)), keep_messages)
            else:
                stream.seek(length, os.SEEK_CUR)
            offset += RECORD_HEADER.size + length
            result.good_end = offset
            if opcode in (DATA_END, FOOTER):
                break
    return result


def segment_messages(path: str | os.PathLike, segment: Segment,
                     wanted: set[int]) -> list[tuple[int, int, bytes]]:
    """
    Return ``(channel id, log time, data)`` of a segment's messages on ``wanted`` channels.

    :raises RecordError: when the file changed since it was scanned
    """
    with open(path, 'rb') as stream:
        stream.seek(segment.offset)
        record = stream.read(segment.length)
    if len(record) != segment.length:
        raise RecordError(f'the record at byte {segment.offset} is gone (the file changed)')
    opcode, _ = RECORD_HEADER.unpack_from(record)
    content = memoryview(record)[RECORD_HEADER.size:]
    if opcode == MESSAGE:
        found = [parse_message(content)]
    else:
        found = [parse_message(inner) for code, inner in
                 records(memoryview(parse_chunk(content)[1]), 'chunk') if code == MESSAGE]
    return [(channel, log_time, bytes(data)) for channel, log_time, data in found
            if channel in wanted]
