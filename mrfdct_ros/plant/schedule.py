"""The realtime plant's sample schedule: which samples a tick of its timer makes due (no ROS)."""

from __future__ import annotations

import math

__all__ = ['SampleSchedule']


class SampleSchedule:
    """Sample k of a realtime plant falls due at origin_s + k * sample_time_s (monotonic s).

    The origin is the time the timer's first tick was scheduled for, not the time it ran. Taken
    from the run time, a first tick that ran late by e made every later tick that ran less than
    e late find its own sample not yet due: each sample then went out one tick late (a 500 Hz
    sim graph published samples a median 1.9 ms after their stamps, most of a period).
    """

    def __init__(self, sample_time_s: float) -> None:
        """A schedule of sample_time_s periods, started by the timer's first tick."""
        if not sample_time_s > 0.0:
            raise ValueError(f'sample_time_s: {sample_time_s} is not a positive period')
        self.sample_time_s = float(sample_time_s)
        self.origin_s: float | None = None

    @property
    def started(self) -> bool:
        """Whether the first tick has fixed the origin."""
        return self.origin_s is not None

    def start(self, now_s: float, until_next_tick_s: float) -> float:
        """Start at the first tick, run at now_s; returns how late that tick ran (s).

        until_next_tick_s is the timer's own time to its next call, read in the tick: the
        scheduled time of this tick is one period before that one.
        """
        late = min(max(self.sample_time_s - until_next_tick_s, 0.0), self.sample_time_s)
        self.origin_s = now_s - late
        return late

    def due(self, now_s: float, step_index: int) -> int:
        """How many steps past step_index are due at now_s (0 when none, or before start)."""
        if self.origin_s is None:
            return 0
        return int((now_s - self.origin_s) / self.sample_time_s) - step_index

    def steps_before(self, wall_s: float, step_index: int) -> int:
        """How many steps past step_index fall due before wall_s (at least 0)."""
        if self.origin_s is None:
            return 0
        return max(0, math.ceil((wall_s - self.origin_s) / self.sample_time_s) - step_index)

    def wall_time(self, since_origin_s: float) -> float:
        """The monotonic time since_origin_s after sample 0 was due."""
        if self.origin_s is None:
            raise RuntimeError('the schedule has not started')
        return self.origin_s + since_origin_s
