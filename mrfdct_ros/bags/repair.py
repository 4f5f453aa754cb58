"""Repair rosbag2 MCAP bags a crash left without footer, index or metadata.yaml.

A killed recorder leaves an MCAP file whose closed chunks are intact but which has no summary
and no footer, and a bag folder without metadata.yaml. The records are streamed with the MCAP
project's own reader (`mcap.stream_reader`) up to the first damaged record; what was read is
written as a new, fully indexed bag (rosbags' writer, so metadata.yaml is made too). This is
what `ros2 bag reindex` does for a bag whose files are whole, and more.
"""

from __future__ import annotations

import shutil
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from mrfdct_ros.bags.errors import BagError

__all__ = ['RepairReport', 'bag_files', 'needs_repair', 'repair_bag']


@dataclass
class RepairReport:
    """What a repair kept and lost."""

    source: Path
    output: Path
    messages: int = 0
    topics: Counter = field(default_factory=Counter)
    complete: bool = True       # the file ended in a valid footer
    damage: str = ''            # why reading stopped early, if it did
    bytes_lost: int = 0         # bytes after the last intact record
    metadata_missing: bool = False

    def summary(self) -> str:
        """One line for a person."""
        what = ', '.join(f'{t} {n}' for t, n in sorted(self.topics.items())) or 'no messages'
        lost = '' if self.complete else \
            f'; the file ended early ({self.damage}): {self.bytes_lost} bytes after the last ' \
            'intact record are lost'
        return f'{self.source}: kept {self.messages} messages ({what}){lost}'


def bag_files(bag: Path) -> list[Path]:
    """The MCAP files of a bag folder (all *.mcap in it), or the bare .mcap file itself."""
    if bag.is_file():
        return [bag]
    return sorted(bag.glob('*.mcap'))


def _has_footer(path: Path) -> bool:
    size = path.stat().st_size
    if size < 8 + 29:
        return False
    with path.open('rb') as stream:
        stream.seek(size - 8)
        return stream.read(8) == b'\x89MCAP0\r\n'


def needs_repair(bag: str | Path) -> bool:
    """True for an MCAP bag with a file that lacks its footer, or a folder without metadata."""
    bag = Path(bag)
    files = bag_files(bag)
    if not files:
        return False
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        return True
    return not all(_has_footer(f) for f in files)


def _connection(writer: Writer, channel: Channel, schema: Schema):
    """A connection with the schema's own definition (any type, ours or not)."""
    msgdef = schema.data.decode()
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, schema.name))
    return writer.add_connection(channel.topic, schema.name, msgdef=msgdef,
                                 rihs01=store.hash_rihs01(schema.name),
                                 serialization_format=channel.message_encoding)


def _salvage(path: Path, writer: Writer, report: RepairReport) -> None:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    connections = {}
    good_offset, size = 0, path.stat().st_size
    with path.open('rb') as stream:
        records = StreamReader(stream, record_size_limit=size + 1).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                report.complete, report.damage = False, 'no footer'
                break
            except Exception as exc:  # noqa: BLE001  (a damaged file breaks the parser anyhow)
                report.complete = False
                report.damage = f'a damaged or incomplete record after byte {good_offset}'
                del exc
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                schema = schemas.get(channel.schema_id) if channel else None
                if channel is None or schema is None:
                    continue  # no definition survived for it: it cannot be written
                if channel.id not in connections:
                    connections[channel.id] = _connection(writer, channel, schema)
                writer.write(connections[channel.id], record.log_time, record.data)
                report.messages += 1
                report.topics[channel.topic] += 1
            elif isinstance(record, Footer):
                return
            # inside a chunk the stream is past the whole chunk already
            good_offset = stream.tell()
    report.bytes_lost += max(size - good_offset, 0)


def repair_bag(bag: str | Path, output: str | Path | None = None) -> RepairReport:
    """Write the intact records of bag as a new indexed bag; report what was kept and lost.

    output None: repair in place; the damaged files are kept beside it as <name>.damaged.
    A bag with nothing left to salvage is refused with a BagError and left as it was.
    """
    bag = Path(bag)
    files = bag_files(bag)
    if not bag.exists():
        raise BagError(f'{bag}: no such bag')
    if not files:
        raise BagError(f'{bag}: no MCAP file to repair (sqlite3 bags are not repaired)')
    in_place = output is None
    target = Path(output) if output is not None else bag
    if not in_place and target.exists():
        raise BagError(f'{target}: already exists; a repair never overwrites a bag')
    parent = (bag if bag.is_dir() else bag.parent).resolve().parent
    work = Path(tempfile.mkdtemp(prefix=f'.{bag.name}.repair-', dir=parent))
    staged = work / (bag.stem if bag.is_file() else bag.name)
    report = RepairReport(bag, target, metadata_missing=bag.is_dir() and
                          not (bag / 'metadata.yaml').exists())
    try:
        writer = Writer(staged, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        try:
            for path in files:
                _salvage(path, writer, report)
        finally:
            writer.close()
        if report.messages == 0:
            raise BagError(f'{bag}: nothing to salvage: no intact message with its definition '
                           f'({report.damage or "empty"})')
        if in_place:
            bare = bag.is_file()
            home = bag.parent if bare else bag
            if bare and (home / bag.stem).exists():
                raise BagError(f'{home / bag.stem}: already exists; a repair never overwrites '
                               'a bag')
            for path in files:
                path.rename(path.with_name(path.name + '.damaged'))
            if not bare and (bag / 'metadata.yaml').exists():
                (bag / 'metadata.yaml').rename(bag / 'metadata.yaml.damaged')
            if bare:  # a bare file becomes a bag folder of the same stem
                report.output = home / bag.stem
                shutil.move(str(staged), report.output)
            else:
                for item in staged.iterdir():
                    shutil.move(str(item), home / item.name)
        else:
            shutil.move(str(staged), target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return report
