"""Read numeric series from rosbag2 bags by field path, and make identification segments.

A field path names a topic and a numeric field of its messages, nested fields and array
elements included: '/cmd:data', '/wrench:wrench.torque.z', '/joint_states:effort[1]'.
Samples are timed by the message header stamp or by the bag's log time. Any type whose
definition is embedded in the bag (MCAP) is read; otherwise the standard Jazzy types and
mrfdct_interfaces from msg_defs are used.
"""

from __future__ import annotations

import re
import tempfile
import warnings
import weakref
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from mrfdct_ros.bags import mcap_chunks
from mrfdct_ros.bags.errors import BagError
from mrfdct_ros.bags.fast import decode_fields, dotted
from mrfdct_ros.bags.grid import UniformGrid
from mrfdct_ros.bags.repair import needs_repair, repair_bag
from mrfdct_ros.bags.typestore import make_typestore
from mrfdct_ros.ident.signals import Segment
from mrfdct_ros.ident.store import SegmentStore

__all__ = ['CHUNK_MESSAGES', 'BagError', 'BagSalvageWarning', 'FieldPath', 'bag_topic',
           'iter_series', 'read_series', 'sample_spacing', 'segments_from_bags']

_STEP = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$')


@dataclass(frozen=True)
class FieldPath:
    """topic + a path of (field, optional index) steps into its messages."""

    topic: str
    steps: tuple[tuple[str, int | None], ...]
    text: str

    @classmethod
    def parse(cls, text: str) -> FieldPath:
        """Parse '/topic:field.sub[2]' (the topic's leading slash may be left out)."""
        topic, sep, path = text.partition(':')
        if not sep or topic.strip('/') == '' or not path:
            raise BagError(f'field path {text!r}: expected /topic:field[.field][index]')
        steps = []
        for part in path.split('.'):
            match = _STEP.match(part)
            if not match:
                raise BagError(f'field path {text!r}: {part!r} is not a field name[index]')
            steps.append((match.group(1), int(match.group(2)) if match.group(2) else None))
        return cls(topic, tuple(steps), text)

    def extract(self, message, where: str) -> float:
        """The numeric value this path names in one message."""
        value = message
        for name, index in self.steps:
            if not hasattr(value, name):
                known = [f for f in getattr(value, '__dataclass_fields__', {})
                         if not f.isupper() and not f.startswith('__')]
                raise BagError(f'{where}: {self.text}: no field {name!r} in '
                               f'{type(value).__name__} (fields: {known})')
            value = getattr(value, name)
            if index is not None:
                try:
                    value = value[index]
                except (IndexError, TypeError):
                    raise BagError(f'{where}: {self.text}: no element [{index}] in {name!r} '
                                   f'(length {len(value) if hasattr(value, "__len__") else 0})'
                                   ) from None
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise BagError(f'{where}: {self.text}: {type(value).__name__} is not a number')
        return float(value)


def _open(paths: list[Path]) -> AnyReader:
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise BagError(f'bag not found: {", ".join(missing)}')
    try:
        reader = AnyReader(paths, default_typestore=make_typestore())
        reader.open()
    except Exception as exc:  # noqa: BLE001  (rosbags raises many kinds; name file and reason)
        if all(needs_repair(p) for p in paths):
            return _salvaged(paths)
        raise BagError(f'{", ".join(map(str, paths))}: cannot read bag '
                       f'({_reason(exc)})') from None
    return reader


class BagSalvageWarning(UserWarning):
    """A bag was read from its intact records only; the text says what was lost."""


def _salvaged(paths: list[Path]) -> AnyReader:
    """Read crashed or truncated MCAP bags through a repaired copy (the bags stay as they are).

    The copy lives in a temporary folder for as long as the reader does.
    """
    work = tempfile.TemporaryDirectory(prefix='mrfdct-salvage-')
    repaired = []
    try:
        for index, path in enumerate(paths):
            report = repair_bag(path, Path(work.name) / f'{index}_{path.stem}')
            warnings.warn(BagSalvageWarning(f'{report.summary()} (read from its intact '
                                            'records; mrfdct-bag-repair fixes the bag)'),
                          stacklevel=3)
            repaired.append(report.output)
        reader = AnyReader(repaired, default_typestore=make_typestore())
        reader.open()
    except BagError as exc:
        work.cleanup()
        reason = str(exc).split(': ', 1)[-1]
        raise BagError(f'{", ".join(map(str, paths))}: cannot read bag, and {reason}') from None
    except Exception as exc:  # noqa: BLE001
        work.cleanup()
        raise BagError(f'{", ".join(map(str, paths))}: cannot read bag even from its intact '
                       f'records ({_reason(exc)})') from None
    weakref.finalize(reader, work.cleanup)
    return reader


def _reason(exc: BaseException) -> str:
    """One line that says what is wrong with a bag, in rosbag2's terms, not Python's."""
    chain, link = [], exc
    while link is not None and len(chain) < 10:  # rosbags wraps its readers' errors
        chain.append(link)
        link = link.__cause__ or link.__context__
    cause = next((c for c in chain if getattr(c, 'problem', None) is not None or
                  isinstance(c, (KeyError, TypeError, AttributeError))), None)
    problem = getattr(cause, 'problem', None)
    mark = getattr(cause, 'problem_mark', None)
    if problem is not None:  # a YAML syntax error in metadata.yaml
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        return f'metadata.yaml is not valid YAML{where}: {problem}'
    if isinstance(cause, KeyError):
        return f'metadata.yaml lacks the key {cause.args[0]!r}'
    if isinstance(cause, (TypeError, AttributeError)) and \
            any('metadata' in str(c) for c in chain):
        return 'metadata.yaml does not have the rosbag2 layout (a field has the wrong type)'
    return ' '.join(str(exc).split())


def bag_topic(topic: str, topics) -> str | None:
    """The bag's own name for topic: as given, else with or without its leading slash.

    rosbag2_cpp's Writer records a topic named without a slash as it was given ('synthetic'),
    and converted bags carry names like 'AAA': '/synthetic' and 'synthetic' both find it.
    """
    other = topic[1:] if topic.startswith('/') else '/' + topic
    return topic if topic in topics else other if other in topics else None


CHUNK_MESSAGES = 65536  # raw messages buffered per topic before they are decoded


def iter_series(bag: str | Path, fields: dict[str, str], time_source: str = 'header',
                fast: bool = True, progress: Callable[[int, int], None] | None = None
                ) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """(channel, t_s, values) chunks of each channel's field path, each chunk in bag order.

    Messages are decoded a chunk of CHUNK_MESSAGES per topic at a time, vectorised where the
    layout allows (fast=False forces rosbags' per-message decoding; the numbers are the
    same), so memory holds one chunk, not the bag. progress(read, total) is called after
    every chunk. A channel without messages raises BagError at the end.
    """
    if time_source not in ('header', 'log'):
        raise BagError(f"time_source: {time_source!r} is not 'header' or 'log'")
    path = Path(bag)
    parsed = {channel: FieldPath.parse(text) for channel, text in fields.items()}
    reader = _open([path])
    try:
        topics = {c.topic: c for c in reader.connections}
        for channel, field in parsed.items():
            name = bag_topic(field.topic, topics)
            if name is None:
                raise BagError(f'{path}: no topic {field.topic} (channel {channel}); topics: '
                               f'{sorted(topics)}')
            parsed[channel] = replace(field, topic=name)
        wanted = {f.topic for f in parsed.values()}
        connections = [topics[t] for t in wanted]
        total = sum(c.msgcount for c in connections)
        decoder = _TopicDecoder(path, reader, parsed, time_source, fast)
        read = 0
        chunks = mcap_chunks.plan(mcap_chunks.mcap_files(path) or [], wanted) if fast else None
        if chunks is not None:
            # Indexed MCAP: whole chunks at a time (see mcap_chunks), same order as rosbags.
            for batch in _guarded(path, chunks.batches()):
                connection = topics[batch.topic]
                if decoder.add_batch(connection, batch.log_time_ns, batch.raws):
                    yield from _decoded(path, decoder, connection)
                before, read = read, read + len(batch.raws)
                if progress is not None and read // CHUNK_MESSAGES > before // CHUNK_MESSAGES:
                    progress(read, total)
        else:
            messages = reader.messages(connections=connections)
            for connection, timestamp, raw in _guarded(path, messages):
                if decoder.add(connection, timestamp, raw):
                    yield from _decoded(path, decoder, connection)
                read += 1
                if progress is not None and read % CHUNK_MESSAGES == 0:
                    progress(read, total)
        for connection in connections:
            yield from _decoded(path, decoder, connection)
        if progress is not None:
            progress(read, total)
    finally:
        reader.close()
    for channel, count in decoder.counts.items():
        if not count:
            raise BagError(f'{path}: {parsed[channel].topic} has no messages '
                           f'(channel {channel})')


def _guarded(path, items):
    """The items of a bag reading iterator; its read errors become BagErrors naming the bag."""
    while True:
        try:
            yield next(items)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001  (truncated or corrupt data)
            raise BagError(f'{path}: cannot read messages ({exc})') from None


def _decoded(path, decoder, connection) -> list[tuple[str, np.ndarray, np.ndarray]]:
    try:
        return decoder.flush(connection)
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001  (corrupt message data)
        raise BagError(f'{path}: cannot decode {connection.topic} ({exc})') from None


def read_series(bag: str | Path, fields: dict[str, str], time_source: str = 'header',
                fast: bool = True, progress: Callable[[int, int], None] | None = None
                ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{channel: (t_s, values)} for each channel's field path, in bag order (see iter_series).

    Memory grows with the values kept, 8 bytes each, not with message objects.
    """
    parts: dict[str, tuple[list, list]] = {channel: ([], []) for channel in fields}
    for channel, t, values in iter_series(bag, fields, time_source, fast, progress):
        parts[channel][0].append(t)
        parts[channel][1].append(values)
    return {channel: (np.concatenate(times), np.concatenate(values))
            for channel, (times, values) in parts.items()}


class _TopicDecoder:
    """Buffers raw messages per topic and decodes them a chunk at a time."""

    def __init__(self, path, reader, parsed, time_source, fast):
        self.path, self.reader, self.time_source, self.fast = path, reader, time_source, fast
        self.by_topic: dict[str, list[tuple[str, FieldPath]]] = {}
        for channel, field in parsed.items():
            self.by_topic.setdefault(field.topic, []).append((channel, field))
        self.buffers = {topic: ([], []) for topic in self.by_topic}
        self.counts = {channel: 0 for channel in parsed}
        self.checked: set[str] = set()

    def add(self, connection, timestamp: int, raw) -> bool:
        """Buffer one message; True when the topic's buffer is full."""
        raws, stamps = self.buffers[connection.topic]
        raws.append(raw)
        stamps.append(timestamp)
        return len(raws) >= CHUNK_MESSAGES

    def add_batch(self, connection, timestamps: np.ndarray, raws: list[bytes]) -> bool:
        """Buffer messages of one topic; True when the topic's buffer is full."""
        buffered, stamps = self.buffers[connection.topic]
        buffered.extend(raws)
        stamps.extend(timestamps.tolist())
        return len(buffered) >= CHUNK_MESSAGES

    def flush(self, connection) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Decode the buffered messages of connection's topic: (channel, t_s, values)."""
        raws, stamps = self.buffers[connection.topic]
        if not raws:
            return []
        channels = self.by_topic[connection.topic]
        where = f'{self.path}: {connection.topic} ({connection.msgtype})'
        header = self.time_source == 'header'
        if connection.topic not in self.checked:
            # The first message goes through the object path: every error names the field.
            message = self.reader.deserialize(raws[0], connection.msgtype)
            for _, field in channels:
                field.extract(message, where)
            if header and getattr(message, 'header', None) is None:
                raise BagError(f'{where}: no header stamp; use time_source: log')
            self.checked.add(connection.topic)
        paths = {channel: dotted(field.steps) for channel, field in channels}
        if header:
            paths.update({' sec': 'header.stamp.sec', ' nanosec': 'header.stamp.nanosec'})
        decoded = decode_fields(raws, connection.msgtype, self.reader.typestore, paths) \
            if self.fast else None
        if decoded is None:
            decoded = self._objects(raws, connection, channels, where, header)
        t = decoded[' sec'] + decoded[' nanosec'] * 1e-9 if header else \
            np.asarray(stamps, dtype=np.int64) * 1e-9
        raws.clear()
        stamps.clear()
        for channel, _ in channels:
            self.counts[channel] += len(t)
        return [(channel, t, decoded[channel]) for channel, _ in channels]

    def _objects(self, raws, connection, channels, where, header) -> dict[str, np.ndarray]:
        columns = {channel: [] for channel, _ in channels}
        sec, nanosec = [], []
        for raw in raws:
            message = self.reader.deserialize(raw, connection.msgtype)
            for channel, field in channels:
                columns[channel].append(field.extract(message, where))
            if header:
                stamp = message.header.stamp
                sec.append(stamp.sec)
                nanosec.append(stamp.nanosec)
        decoded = {channel: np.asarray(values, dtype=np.float64)
                   for channel, values in columns.items()}
        decoded[' sec'] = np.asarray(sec, dtype=np.float64)
        decoded[' nanosec'] = np.asarray(nanosec, dtype=np.float64)
        return decoded


def segments_from_bags(bags, fields: dict[str, str], dt_s: float, time_source: str = 'header',
                       max_gap_factor: float = 3.0, min_duration_s: float = 0.0,
                       fast: bool = True, progress: Callable[[int, int], None] | None = None,
                       store: SegmentStore | None = None) -> list:
    """Uniformly sampled segments where every channel has data, split at any channel's gap.

    Channels from different topics are interpolated onto one grid of step dt_s inside the
    intervals they all cover; nothing is interpolated across a gap longer than
    max_gap_factor * dt_s. Timestamps of a channel must not go backwards; repeated stamps
    (a sample offered again) keep their first message. fast and progress: see iter_series.

    The bag is read once, a chunk at a time. Without a store the segments are Segments in
    memory; with one they are written to its files as they are resampled (StoredSegment),
    so memory stays flat however long the bags are.
    """
    segments = []
    bags = [bags] if isinstance(bags, (str, Path)) else list(bags)
    spacing: dict[str, float] = {}  # channel -> largest mean sample spacing over the bags
    for bag in bags:
        labels = {c: f'{bag}: channel {c} ({fields[c]})' for c in fields}
        grid = UniformGrid(labels, dt_s, max_gap_factor, min_duration_s)
        sinks = _Sinks(Path(bag), list(fields), dt_s, store)
        timing: dict[str, list] = {}  # channel -> [samples, first t, last t]
        for channel, t, values in iter_series(bag, fields, time_source, fast, progress):
            if len(t):
                entry = timing.setdefault(channel, [0, t[0], t[0]])
                entry[0], entry[2] = entry[0] + len(t), t[-1]
            sinks.take(grid.add(channel, t, values))
        for channel, (count, first, last) in timing.items():
            if count > 1:
                spacing[channel] = max(spacing.get(channel, 0.0), (last - first) / (count - 1))
        sinks.take(grid.finish())
        for index, segment in sinks.done:
            segment.name = Path(bag).name if grid.intervals == 1 else \
                f'{Path(bag).name}#{index}'
            segments.append(segment)
    if not segments:
        raise BagError(_no_interval(bags, fields, spacing, dt_s, max_gap_factor))
    return segments


def _no_interval(bags, fields, spacing, dt_s, max_gap_factor) -> str:
    """Why no grid interval has every channel: a channel sampled slower than the grid allows."""
    names = ', '.join(str(b) for b in bags)
    limit = max_gap_factor * dt_s
    slow = {c: step for c, step in spacing.items() if step > limit}
    if not slow:
        return f'{names}: no interval where every channel has data'
    channel, step = max(slow.items(), key=lambda item: item[1])
    return (f'{names}: no interval where every channel has data on the {dt_s:g} s grid: '
            f'channel {channel} ({fields[channel]}) has a sample every {step:.4g} s '
            f'({1 / step:.4g} Hz), more than max_gap_factor {max_gap_factor:g} x dt_s apart; '
            f'use a sample time of at least {step:.4g} s (mrfdct-identify --dt {step:.4g}, or '
            '--dt auto)')


def sample_spacing(bag: str | Path, fields: dict[str, str], time_source: str = 'header',
                   samples: int = 1000) -> dict[str, float]:
    """Median spacing, s, of each channel's first samples (reads only as far as needed)."""
    stamps: dict[str, list[np.ndarray]] = {c: [] for c in fields}
    seen = dict.fromkeys(fields, 0)
    for channel, t, _ in iter_series(bag, fields, time_source):
        stamps[channel].append(t)
        seen[channel] += len(t)
        if min(seen.values()) >= samples:
            break
    spacing = {}
    for channel, parts in stamps.items():
        t = np.concatenate(parts)[:samples] if parts else np.empty(0)
        steps = np.diff(t)
        steps = steps[steps > 0]
        if not len(steps):
            raise BagError(f'{bag}: channel {channel} ({fields[channel]}): fewer than two '
                           'distinct time stamps, no sample time can be derived')
        spacing[channel] = float(np.median(steps))
    return spacing


class _Sinks:
    """Grid blocks of one bag into one segment per covered interval (store or memory)."""

    def __init__(self, bag: Path, channels: list[str], dt_s: float, store):
        self.bag, self.channels, self.dt_s = bag, channels, dt_s
        self.new = store.writer if store is not None else _MemorySink
        self.open: dict[int, object] = {}
        self.done: list[tuple[int, object]] = []

    def take(self, blocks) -> None:
        for block in blocks:
            if block.interval not in self.open:
                self.open[block.interval] = self.new(self.bag.name, self.dt_s, block.t0_s,
                                                     self.channels, {'bag': str(self.bag)})
            self.open[block.interval].append(block.values)
            if block.last:
                self.done.append((block.interval, self.open.pop(block.interval).close()))


class _MemorySink:
    """Collects grid blocks of one interval into an in-memory Segment."""

    def __init__(self, name, dt_s, t0_s, channels, meta):
        self.segment = (name, dt_s, t0_s, meta)
        self.parts = {c: [] for c in channels}

    def append(self, values: dict[str, np.ndarray]) -> None:
        for channel, column in values.items():
            self.parts[channel].append(column)

    def close(self) -> Segment:
        name, dt_s, t0_s, meta = self.segment
        return Segment(name, dt_s, {c: np.concatenate(p) for c, p in self.parts.items()},
                       t0_s=t0_s, meta=meta)
