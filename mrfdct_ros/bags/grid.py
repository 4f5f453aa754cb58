"""Put samples of several channels on one uniform grid as they arrive, split at gaps.

Channels come in chunks, each chunk in time order, channels interleaved in any way (the
topics of a bag). A grid point is emitted once every channel has data past it, so only the
samples between the slowest channel and the fastest are held, however long the bag. The
result is the same as resampling the whole series at once: grid points start at the first
time every channel covers, step dt_s, and stop where any channel has a gap longer than
max_gap_factor * dt_s (nothing is interpolated across it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrfdct_ros.bags.errors import BagError

__all__ = ['GridBlock', 'UniformGrid']


@dataclass
class GridBlock:
    """Consecutive grid points of one covered interval."""

    interval: int                  # covered intervals are numbered in time order from 0
    t0_s: float                    # time of the interval's first grid point
    first: int                     # grid index (in its interval) of the block's first point
    values: dict[str, np.ndarray]  # channel -> values at the block's grid points
    last: bool                     # the interval ends with this block


@dataclass
class _Channel:
    label: str                       # names the channel in errors (bag, channel, field path)
    t: np.ndarray = field(default_factory=lambda: np.empty(0))  # samples still needed
    v: np.ndarray = field(default_factory=lambda: np.empty(0))
    runs: list[list[float]] = field(default_factory=list)  # [start, end] without a gap
    raw_count: int = 0               # messages seen, repeated stamps included
    last_raw_t: float | None = None


class UniformGrid:
    """Streaming resampler for one bag; add() and finish() return the blocks now known."""

    def __init__(self, labels: dict[str, str], dt_s: float, max_gap_factor: float = 3.0,
                 min_duration_s: float = 0.0):
        """labels: channel -> text naming it in errors (e.g. 'run.mcap: channel i (/m:x)')."""
        if dt_s <= 0:
            raise BagError(f'sample time must be positive, got {dt_s}')
        self.channels = {name: _Channel(label) for name, label in labels.items()}
        self.dt_s, self.limit, self.min_duration_s = dt_s, max_gap_factor * dt_s, min_duration_s
        self.intervals = 0           # covered intervals finished so far (kept or too short)
        self.done_until = -np.inf    # end of the last finished interval
        self.next_point = 0          # next grid index of the open interval
        self.open_start: float | None = None

    def add(self, channel: str, t_s: np.ndarray, values: np.ndarray) -> list[GridBlock]:
        """Take the next chunk of one channel (time order); return the grid points it frees."""
        state = self.channels[channel]
        t_s, values = np.asarray(t_s, dtype=float), np.asarray(values, dtype=float)
        if not len(t_s):
            return []
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise BagError(f'{state.label}: non-finite value at t = {t_s[bad[0]]:.6f} s '
                           f'(message {state.raw_count + bad[0]})')
        resumed = state.last_raw_t is not None
        raw = np.r_[state.last_raw_t, t_s] if resumed else t_s
        steps = np.diff(raw)
        if np.any(steps < 0):
            k = int(np.flatnonzero(steps < 0)[0])
            index = k + 1 + (state.raw_count - 1 if resumed else 0)
            raise BagError(f'{state.label}: timestamps go backwards at message {index} '
                           f'({raw[k]:.9f} s, then {raw[k + 1]:.9f} s)')
        # A repeated stamp is the same sample offered again (a lockstep bench waiting for its
        # command): the first copy is kept.
        keep = steps > 0 if resumed else np.r_[True, steps > 0]
        state.raw_count += len(t_s)
        state.last_raw_t = float(t_s[-1])
        t_s, values = t_s[keep], values[keep]
        if not len(t_s):
            return []
        self._extend_runs(state, t_s)
        state.t, state.v = np.r_[state.t, t_s], np.r_[state.v, values]
        return self._emit(final=False)

    def finish(self) -> list[GridBlock]:
        """The bag has ended: return the rest."""
        return self._emit(final=True)

    def _extend_runs(self, state: _Channel, t_s: np.ndarray) -> None:
        if state.runs and t_s[0] - state.runs[-1][1] <= self.limit:
            state.runs[-1][1] = float(t_s[0])
        else:
            state.runs.append([float(t_s[0]), float(t_s[0])])
        breaks = np.flatnonzero(np.diff(t_s) > self.limit)
        state.runs[-1][1] = float(t_s[breaks[0]] if breaks.size else t_s[-1])
        if not breaks.size:
            return
        starts, ends = t_s[breaks + 1], np.r_[t_s[breaks[1:]], t_s[-1]]
        state.runs.extend([float(a), float(b)] for a, b in zip(starts, ends, strict=True))

    def _covered(self) -> list[tuple[float, float]]:
        """Intervals every channel covers, after the last finished one."""
        covered = None
        for state in self.channels.values():
            mine = [(a, b) for a, b in state.runs if b > a and b > self.done_until]
            covered = mine if covered is None else [
                (max(a0, b0), min(a1, b1)) for a0, a1 in covered for b0, b1 in mine
                if max(a0, b0) < min(a1, b1)]
        return [(a, b) for a, b in covered or [] if a > self.done_until]

    def _emit(self, final: bool) -> list[GridBlock]:
        if any(not len(s.t) for s in self.channels.values()):
            return []
        known_until = np.inf if final else min(s.t[-1] for s in self.channels.values())
        blocks = []
        for start, stop in self._covered():
            if start != self.open_start:
                self.open_start, self.next_point = start, 0
            if final or stop < known_until:
                n = int(np.floor((stop - start) / self.dt_s + 1e-9)) + 1
                if n >= 2 and (n - 1) * self.dt_s >= self.min_duration_s:
                    blocks.append(self._block(start, n - 1, last=True))
                self.intervals += 1
                self.done_until, self.open_start = stop, None
                continue
            # Open interval: emit the points every channel is known past, once the interval
            # is certain to be long enough to keep.
            top = int(np.floor((known_until - start) / self.dt_s))
            while top > 0 and start + self.dt_s * top > known_until:
                top -= 1
            if top >= 1 and top * self.dt_s >= self.min_duration_s and top >= self.next_point:
                blocks.append(self._block(start, top, last=False))
            break
        self._prune()
        return blocks

    def _block(self, start: float, top: int, last: bool) -> GridBlock:
        """Grid points next_point..top of the interval starting at start."""
        first = self.next_point
        grid = start + self.dt_s * np.arange(first, top + 1)
        values = {name: np.interp(grid, s.t, s.v) for name, s in self.channels.items()}
        self.next_point = top + 1
        return GridBlock(self.intervals, start, first, values, last)

    def _prune(self) -> None:
        """Drop samples and runs no grid point can need again (keep one sample before)."""
        needed = self.done_until if self.open_start is None else \
            self.open_start + self.dt_s * self.next_point
        if not np.isfinite(needed):
            return
        for state in self.channels.values():
            keep_from = max(int(np.searchsorted(state.t, needed, 'right')) - 1, 0)
            if keep_from:
                state.t, state.v = state.t[keep_from:], state.v[keep_from:]
            while len(state.runs) > 1 and state.runs[0][1] <= self.done_until:
                state.runs.pop(0)
