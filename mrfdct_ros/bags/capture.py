"""What a live capture writes of a sample-indexed stream: a window of samples, each once.

And what it could not write: the samples missing from a stream of one message per sample.
"""

from __future__ import annotations

from collections import deque

__all__ = ['CaptureWindow', 'RecentIndices', 'SampleHoles']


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


class SampleHoles:
    """The samples missing from a stream of one message per sample, as they arrive.

    A recorder that falls more than the publishers' history behind loses samples for good,
    and the bag then has a hole that identification splits at. Fed the new indices of one
    topic in arrival order (RecentIndices has dropped the repeats). A stream with fewer than
    PER_SAMPLE steps of one per jump (a state every 50 samples, gear changes) is not one
    message per sample and has no holes to report; nor has one that went back (a reset).
    """

    PER_SAMPLE = 10

    def __init__(self):
        """An empty stream."""
        self._previous: int | None = None
        self.latest = -1   # the highest index so far
        self.unit_steps = 0
        self.holes: list[tuple[int, int]] = []   # (the sample before the hole, samples missing)
        self.went_back = False

    def add(self, index: int) -> None:
        """The next new index of the stream."""
        if self._previous is not None:
            step = index - self._previous
            if step == 1:
                self.unit_steps += 1
            elif step > 1:
                self.holes.append((self._previous, step - 1))
            else:
                self.went_back = True
        self._previous = index
        self.latest = max(self.latest, index)

    def missing(self) -> int:
        """Samples missing so far; 0 for a stream that is not one message per sample."""
        if self.went_back or self.unit_steps < self.PER_SAMPLE * max(len(self.holes), 1):
            return 0
        return sum(count for _, count in self.holes)

    def describe(self) -> str:
        """'N samples missing in M holes, the first after sample K'; '' for none."""
        missing = self.missing()
        if not missing:
            return ''
        return (f"{missing} sample{'s' if missing > 1 else ''} missing in {len(self.holes)} "
                f"hole{'s' if len(self.holes) > 1 else ''}, the first after sample "
                f'{self.holes[0][0]}')
