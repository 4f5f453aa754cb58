"""Segments kept in files instead of memory, for identifying from bags of any length.

A SegmentStore owns a temporary folder; each StoredSegment is one file of float64 rows (one
column per channel) written as the bag is resampled and read back a slice at a time. The
folder is removed when the store is closed, whatever happened.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from mrfdct_ros.ident.signals import Segment
from mrfdct_ros.paths import owner_tag, remove_abandoned

__all__ = ['STORE_PREFIX', 'SegmentStore', 'StoredSegment']

STORE_PREFIX = 'mrfdct-segments-'


class StoredSegment:
    """A uniformly sampled segment on disk; slice() reads a part of it as a Segment."""

    def __init__(self, path: Path, name: str, dt_s: float, t0_s: float, channels: list[str],
                 length: int, meta: dict | None = None):
        """Describe rows already written to path (use SegmentStore.writer to make one)."""
        self.path, self.name, self.dt_s, self.t0_s = path, name, dt_s, t0_s
        self.channel_names, self.length = list(channels), length
        self.held_out = False
        self.meta = dict(meta or {})

    def __len__(self) -> int:
        return self.length

    def slice(self, start: int, stop: int, name: str | None = None) -> Segment:
        """Samples [start, stop) as an in-memory Segment."""
        start, stop, _ = slice(start, stop).indices(self.length)
        width = len(self.channel_names)
        rows = np.fromfile(self.path, dtype='<f8', count=max(stop - start, 0) * width,
                           offset=start * width * 8).reshape(-1, width)
        return Segment(name or self.name, self.dt_s,
                       {c: rows[:, j] for j, c in enumerate(self.channel_names)},
                       self.t0_s + start * self.dt_s, self.held_out, dict(self.meta), start)

    def load(self) -> Segment:
        """The whole segment in memory."""
        return self.slice(0, self.length)


class _Writer:
    def __init__(self, store: SegmentStore, path: Path, name, dt_s, t0_s, channels, meta):
        self.file = path.open('wb')
        self.segment = StoredSegment(path, name, dt_s, t0_s, channels, 0, meta)
        store.files.append(self.file)

    def append(self, values: dict[str, np.ndarray]) -> None:
        """Write the next rows (channel -> equal-length columns)."""
        rows = np.column_stack([values[c] for c in self.segment.channel_names]).astype('<f8')
        self.file.write(rows.tobytes())
        self.segment.length += rows.shape[0]

    def close(self) -> StoredSegment:
        self.file.close()
        return self.segment


class SegmentStore:
    """A temporary folder of StoredSegments; use as a context manager."""

    def __init__(self, directory: str | Path | None = None):
        """Make the folder under directory (default: the system's temporary folder)."""
        # a store left by a killed run (this host, its process gone) is removed first
        remove_abandoned(directory if directory is not None else tempfile.gettempdir(),
                         STORE_PREFIX)
        self.root = Path(tempfile.mkdtemp(prefix=STORE_PREFIX + owner_tag(), dir=directory))
        self.files: list = []
        self.count = 0

    def writer(self, name: str, dt_s: float, t0_s: float, channels: list[str],
               meta: dict | None = None) -> _Writer:
        """A writer for a new segment: append(values) as often as needed, then close()."""
        self.count += 1
        return _Writer(self, self.root / f'{self.count:05d}.f8', name, dt_s, t0_s, channels,
                       meta)

    @property
    def size_bytes(self) -> int:
        """Bytes on disk so far."""
        return sum(p.stat().st_size for p in self.root.glob('*.f8'))

    def close(self) -> None:
        """Close any open file and remove the folder."""
        for file in self.files:
            file.close()
        shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> SegmentStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
