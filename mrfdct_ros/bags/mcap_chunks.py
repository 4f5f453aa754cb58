"""Messages of chosen topics from indexed MCAP files, read a whole chunk at a time.

rosbags reads MCAP one record at a time through BytesIO (about 3 us per message); here each
chunk is decompressed once and its records located with numpy when they share one size (a
bag of one topic), or with a struct walk otherwise. The order is rosbags' order: chunks by
time, messages of a chunk stably sorted by log time. Only indexed files whose chunks do not
overlap in time are read this way; plan() returns None for anything else (the caller then
reads with rosbags), so a truncated or unindexed file gets rosbags' own error.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from zlib import crc32

import lz4.frame
import numpy as np
import yaml

try:
    from compression import zstd
except ImportError:  # Python < 3.14: the backport rosbags also uses
    from backports import zstd

__all__ = ['ChunkBatch', 'McapPlan', 'mcap_files', 'plan']

MAGIC = b'\x89MCAP0\r\n'
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
_OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_CHUNK_INDEX, _OP_FOOTER = 0x04, 0x05, 0x06, 0x08, 0x02
_MESSAGE_HEADER = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_DECOMPRESS = {'': lambda data: data, 'zstd': zstd.decompress, 'lz4': lz4.frame.decompress}


@dataclass(frozen=True)
class _Chunk:
    path: Path
    start_ns: int
    end_ns: int
    offset: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    channels: dict[int, str]  # MCAP channel id -> topic, of the chunk's file


@dataclass
class ChunkBatch:
    """The messages of one topic in one chunk, in log-time order."""

    topic: str
    log_time_ns: np.ndarray
    raws: list[bytes]


@dataclass
class McapPlan:
    """Chunks holding the wanted topics, in time order."""

    chunks: list[_Chunk]
    topics: set[str]

    def batches(self) -> Iterator[ChunkBatch]:
        """Each chunk's messages of the wanted topics, chunk by chunk."""
        handles: dict[Path, object] = {}
        try:
            for chunk in self.chunks:
                if chunk.path not in handles:
                    handles[chunk.path] = chunk.path.open('rb')
                yield from _read_chunk(handles[chunk.path], chunk, self.topics)
        finally:
            for handle in handles.values():
                handle.close()


def mcap_files(bag: Path) -> list[Path] | None:
    """The MCAP files of a bag (a rosbag2 folder or a bare .mcap file), or None."""
    if bag.is_file():
        return [bag] if bag.suffix == '.mcap' else None
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        if info.get('storage_identifier') != 'mcap':
            return None
        return [bag / name for name in info['relative_file_paths']]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def plan(files: list[Path], topics: set[str]) -> McapPlan | None:
    """The chunk plan for these topics, or None if the files are not for this reader."""
    if not files:
        return None
    chunks = []
    for path in files:
        file_chunks = _read_index(path)
        if file_chunks is None:
            return None
        chunks += [c for c in file_chunks if set(c.channels.values()) & topics]
    chunks.sort(key=lambda c: c.start_ns)
    if any(b.start_ns < a.end_ns for a, b in zip(chunks, chunks[1:], strict=False)):
        return None  # overlapping chunks need rosbags' merge
    return McapPlan(chunks, topics)


def _read_index(path: Path) -> list[_Chunk] | None:
    """The chunks listed in the summary section, or None (no summary, not MCAP)."""
    try:
        with path.open('rb') as handle:
            size = handle.seek(0, 2)
            if size < 2 * len(MAGIC) + _FOOTER_SIZE:
                return None
            handle.seek(size - len(MAGIC) - _FOOTER_SIZE)
            footer = handle.read(_FOOTER_SIZE + len(MAGIC))
            if footer[-len(MAGIC):] != MAGIC or footer[0] != _OP_FOOTER:
                return None
            summary_start = struct.unpack_from('<Q', footer, 9)[0]
            summary_end = size - len(MAGIC) - _FOOTER_SIZE
            if not 0 < summary_start < summary_end:
                return None
            handle.seek(summary_start)
            summary = handle.read(summary_end - summary_start)
    except OSError:
        return None
    channels, chunks, pos = {}, [], 0
    try:
        while pos < len(summary):
            op, length = summary[pos], struct.unpack_from('<Q', summary, pos + 1)[0]
            body = pos + 9
            if op == _OP_CHANNEL:
                key = struct.unpack_from('<H', summary, body)[0]
                size = struct.unpack_from('<I', summary, body + 4)[0]
                topic = summary[body + 8:body + 8 + size].decode()
                encoding_size = struct.unpack_from('<I', summary, body + 8 + size)[0]
                encoding = summary[body + 12 + size:body + 12 + size + encoding_size].decode()
                if encoding != 'cdr':
                    return None
                channels[key] = topic
            elif op == _OP_CHUNK_INDEX:
                start, end, offset, _ = struct.unpack_from('<QQQQ', summary, body)
                index_size = struct.unpack_from('<I', summary, body + 32)[0]
                ids = [k for k, _ in struct.iter_unpack(
                    '<HQ', summary[body + 36:body + 36 + index_size])]
                at = body + 36 + index_size + 8
                name_size = struct.unpack_from('<I', summary, at)[0]
                compression = summary[at + 4:at + 4 + name_size].decode()
                compressed, uncompressed = struct.unpack_from('<QQ', summary, at + 4 + name_size)
                if compression not in _DECOMPRESS:
                    return None
                chunks.append((start, end, offset, compression, compressed, uncompressed, ids))
            pos = body + length
    except (struct.error, UnicodeDecodeError):
        return None
    if not chunks or not channels or any(k not in channels for *_, ids in chunks for k in ids):
        return None
    # A chunk without a message index may hold any channel.
    return [
        _Chunk(path, s, e, o, c, cs, us, {k: channels[k] for k in ids} if ids else channels)
        for s, e, o, c, cs, us, ids in chunks]


def _read_chunk(handle, chunk: _Chunk, topics: set[str]) -> Iterator[ChunkBatch]:
    handle.seek(chunk.offset)
    head = handle.read(9 + 8 + 8 + 8 + 4 + 4)
    if len(head) < 41 or head[0] != _OP_CHUNK:
        raise ValueError(f'no chunk record at offset {chunk.offset}')
    crc = struct.unpack_from('<I', head, 33)[0]
    name_size = struct.unpack_from('<I', head, 37)[0]
    handle.seek(chunk.offset + 41 + name_size + 8)
    data = handle.read(chunk.compressed_size)
    if len(data) != chunk.compressed_size:
        raise ValueError(f'chunk at offset {chunk.offset} is truncated')
    records = _DECOMPRESS[chunk.compression](data)
    if len(records) != chunk.uncompressed_size or (crc and crc32(records) != crc):
        raise ValueError(f'chunk at offset {chunk.offset} fails its size or checksum')
    wanted = {k: t for k, t in chunk.channels.items() if t in topics}
    starts, lengths, ids, times = _message_records(records)
    for key, topic in wanted.items():
        mine = np.flatnonzero(ids == key)
        if not mine.size:
            continue
        order = mine[np.argsort(times[mine], kind='stable')]
        begin = (starts[order] + _MESSAGE_HEADER).tolist()
        end = (starts[order] + lengths[order]).tolist()
        yield ChunkBatch(topic, times[order],
                         [records[a:b] for a, b in zip(begin, end, strict=True)])


def _message_records(records: bytes):
    """(body start, body length, channel id, log time) of every message record of a chunk."""
    pos, size = 0, len(records)
    while pos < size and records[pos] != _OP_MESSAGE:  # schema and channel records first
        pos += 9 + struct.unpack_from('<Q', records, pos + 1)[0]
    if pos < size:
        length = struct.unpack_from('<Q', records, pos + 1)[0]
        if length < _MESSAGE_HEADER:
            raise ValueError(f'message record at {pos} of a chunk is too short ({length})')
        stride = 9 + length
        count = (size - pos) // stride
        if (size - pos) % stride == 0 and count:
            array = np.frombuffer(records, np.uint8, offset=pos).reshape(count, stride)
            heads = np.ascontiguousarray(array[:, :9 + 16])
            if (heads[:, 0] == _OP_MESSAGE).all() and \
                    (heads[:, 1:9].copy().view('<u8').ravel() == length).all():
                # One record size throughout (one topic): located without a loop.
                return (pos + 9 + stride * np.arange(count), np.full(count, length),
                        heads[:, 9:11].copy().view('<u2').ravel(),
                        heads[:, 15:23].copy().view('<u8').ravel().astype(np.int64))
    starts, lengths, ids, times = [], [], [], []
    record, message = struct.Struct('<BQ').unpack_from, struct.Struct('<HIQ').unpack_from
    while pos < size:
        op, length = record(records, pos)
        if pos + 9 + length > size or (op == _OP_MESSAGE and length < _MESSAGE_HEADER):
            raise ValueError(f'record at {pos} of a chunk overruns it (length {length})')
        if op == _OP_MESSAGE:
            key, _, log_time = message(records, pos + 9)
            starts.append(pos + 9)
            lengths.append(length)
            ids.append(key)
            times.append(log_time)
        pos += 9 + length
    return (np.array(starts, np.int64), np.array(lengths, np.int64), np.array(ids, np.int64),
            np.array(times, np.int64))
