"""What a live capture writes of a sample-indexed stream: a window of samples, each once."""

from __future__ import annotations

from collections import deque

__all__ = ['CaptureWindow', 'RecentIndices']


class CaptureWindow:
    """Sample indices first..last (inclusive); 0 leaves that end open."""

    def __init__(self, first_sample_index: int = 0, last_sample_index: int = 0):
        """Refuse a window that ends before it starts (ValueError naming both)."""
        self.first, self.last = int(first_sample_index), int(last_sample_index)
        if self.last and self.last < self.first:
            raise ValueError(f'last_sample_index {self.last} is before first_sample_index '
                             f'{self.first}')

    def contains(self, index: int) -> bool:
        """Whether sample index is inside the window."""
        return index >= self.first and (not self.last or index <= self.last)

    def __bool__(self) -> bool:
        return bool(self.first or self.last)

    def __str__(self) -> str:
        return f"{self.first or 'first'}..{self.last or 'stop'}"


class RecentIndices:
    """The last few sample indices written on one topic.

    A lockstep plant offers a waiting step again, and the nodes answer it again (the
    scheduler re-sends the references of that step and the next), so a recorder sees some
    samples twice; the bench took the first, and so does the bag. A small window, not a
    high-water mark, so that a plant reset (indices from 0 again) is recorded.
    """

    def __init__(self, size: int = 8):
        """Remember the last size indices."""
        self._order: deque[int] = deque(maxlen=size)
        self._seen: set[int] = set()

    def add(self, index: int) -> bool:
        """True, and remember it, if index was not among the recent ones; False otherwise."""
        if index in self._seen:
            return False
        if len(self._order) == self._order.maxlen:
            self._seen.discard(self._order[0])
        self._order.append(index)
        self._seen.add(index)
        return True
