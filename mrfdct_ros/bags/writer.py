"""Write rosbag2 MCAP bags of our (and standard) types without a ROS install."""

from __future__ import annotations

import time
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys.store import Typestore

from mrfdct_ros.bags.typestore import make_typestore

__all__ = ['BagWriter']


class BagWriter:
    """Context manager: `with BagWriter(path) as bag: bag.write(topic, type, t_ns, msg)`.

    Message definitions are embedded, so any MCAP reader can decode the bag. The bag is
    rosbag2 version 9 (Jazzy) with MCAP storage.
    """

    def __init__(self, path: str | Path, typestore: Typestore | None = None,
                 compression: str = 'none', flush_period_s: float | None = None):
        """Create a new bag directory at path (it must not exist); chunks 'none' or 'zstd'.

        flush_period_s: close the open chunk and hand it to the operating system at least
        this often (live captures: a killed process then loses at most that much, and
        mrfdct-bag-repair recovers the rest); None closes chunks only when they are full.
        """
        self.path = Path(path)
        if compression not in ('none', 'zstd'):
            raise ValueError(f"compression: {compression!r} is not 'none' or 'zstd'")
        if self.path.exists():
            raise FileExistsError(f'{self.path}: already exists; a bag is never overwritten')
        self.typestore = typestore or make_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compression == 'zstd':  # MCAP chunk compression, as ros2 bag's zstd presets
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections = {}
        self.count = 0
        self.flush_period_s = flush_period_s
        self.flushed_at = time.monotonic()

    def __enter__(self) -> BagWriter:
        """Open the bag."""
        self._writer.open()
        return self

    def __exit__(self, *exc) -> None:
        """Close it (also on errors, so what was written stays readable)."""
        self._writer.close()

    def write(self, topic: str, msgtype: str, timestamp_ns: int, message) -> None:
        """Serialise message (a typestore object, or CDR bytes) as topic's next message."""
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._connections[topic] = connection
        elif connection.msgtype != msgtype:
            raise ValueError(f'{topic}: already written as {connection.msgtype}, not {msgtype}')
        data = message if isinstance(message, (bytes, bytearray, memoryview)) else \
            self.typestore.serialize_cdr(message, msgtype)
        self._writer.write(connection, int(timestamp_ns), data)
        self.count += 1
        if self.flush_period_s is not None and \
                time.monotonic() - self.flushed_at >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and write it through to the operating system.

        What is flushed survives a SIGKILL of this process (not a power cut: no fsync).
        """
        self.flushed_at = time.monotonic()
        storage = self._writer.storage  # rosbags' MCAP storage (pinned version)
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
        if storage is not None:
            storage.bio.flush()
