"""Signals for identification: segments on a uniform grid, gap splitting, SG derivatives."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrfdct_ros.ident.errors import IdentificationError

__all__ = ['Segment', 'check_finite', 'derivative', 'resample_uniform', 'savgol_window']


@dataclass
class Segment:
    """A run of uniformly sampled data: channel name -> 1-D array, all the same length."""

    name: str
    dt_s: float
    channels: dict[str, np.ndarray]
    t0_s: float = 0.0
    held_out: bool = False
    meta: dict = field(default_factory=dict)
    first_index: int = 0   # index of sample 0 in the segment this one was sliced from

    def __post_init__(self):
        lengths = {k: len(v) for k, v in self.channels.items()}
        if len(set(lengths.values())) > 1:
            raise IdentificationError(f'segment {self.name}: channels differ in length {lengths}')
        self.channels = {k: np.asarray(v, dtype=float) for k, v in self.channels.items()}

    def __len__(self) -> int:
        return len(next(iter(self.channels.values()))) if self.channels else 0

    def channel(self, name: str) -> np.ndarray:
        """Return one channel, or raise naming the segment and the channels it has."""
        try:
            return self.channels[name]
        except KeyError:
            raise IdentificationError(
                f'segment {self.name}: no channel {name!r} (has {sorted(self.channels)})'
            ) from None

    def slice(self, start: int, stop: int, name: str | None = None) -> Segment:
        """Return samples [start, stop) as a new segment."""
        start, stop, _ = slice(start, stop).indices(len(self))
        return Segment(name or self.name, self.dt_s,
                       {k: v[start:stop] for k, v in self.channels.items()},
                       self.t0_s + start * self.dt_s, self.held_out, dict(self.meta),
                       self.first_index + start)


def check_finite(segment: Segment, names) -> None:
    """Raise naming the segment, channel and first index of any NaN or inf sample."""
    for name in names:
        values = segment.channel(name)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            t_bad = segment.t0_s + bad[0] * segment.dt_s
            raise IdentificationError(
                f'segment {segment.name}: channel {name!r} has a non-finite sample at index '
                f'{segment.first_index + bad[0]} (t = {t_bad:.6g} s)')


def resample_uniform(name: str, t_s: np.ndarray, channels: dict[str, np.ndarray], dt_s: float,
                     max_gap_factor: float = 3.0, min_samples: int = 2) -> list[Segment]:
    """Put irregular samples on a uniform grid of step dt_s, split at gaps.

    A gap longer than max_gap_factor * dt_s ends one segment and starts the next; nothing is
    interpolated across it. Pieces shorter than min_samples are dropped. Timestamps must be
    strictly increasing.
    """
    t_s = np.asarray(t_s, dtype=float)
    if not np.all(np.isfinite(t_s)):
        raise IdentificationError(f'{name}: non-finite timestamps')
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise IdentificationError(
            f'{name}: timestamps are not strictly increasing at sample {k + 1} '
            f'({t_s[k]:.9f} s then {t_s[k + 1]:.9f} s)')
    if dt_s <= 0:
        raise IdentificationError(f'{name}: sample time must be positive, got {dt_s}')
    breaks = np.flatnonzero(steps > max_gap_factor * dt_s) + 1
    segments = []
    for index, (lo, hi) in enumerate(zip(np.r_[0, breaks], np.r_[breaks, len(t_s)], strict=True)):
        t_piece = t_s[lo:hi]
        n = int(np.floor((t_piece[-1] - t_piece[0]) / dt_s + 1e-9)) + 1
        if n < min_samples:
            continue
        grid = t_piece[0] + dt_s * np.arange(n)
        values = {k: np.interp(grid, t_piece, np.asarray(v, dtype=float)[lo:hi])
                  for k, v in channels.items()}
        label = name if len(breaks) == 0 else f'{name}#{index}'
        segments.append(Segment(label, dt_s, values, t0_s=float(grid[0])))
    return segments


def savgol_window(window_s: float, dt_s: float, polyorder: int) -> int:
    """Odd window length in samples for a window of window_s seconds."""
    n = max(int(round(window_s / dt_s)), polyorder + 1)
    return n + 1 if n % 2 == 0 else n


def derivative(values: np.ndarray, order: int, dt_s: float, window: int, polyorder: int,
               causal: bool = False) -> np.ndarray:
    """Savitzky-Golay estimate of the order-th time derivative (order 0 smooths nothing).

    Centred: scipy's savgol_filter with polynomial fits at the ends. Causal: the fit's value
    at the newest sample of each window, so the estimate uses past samples only; the first
    window - 1 samples have no estimate and are NaN (callers drop them).
    """
    from scipy.signal import savgol_coeffs, savgol_filter  # see simulate_linear (model.py)

    values = np.asarray(values, dtype=float)
    if order == 0:
        return values.copy()
    if order > polyorder:
        raise IdentificationError(
            f'derivative order {order} needs a polynomial order >= {order}, got {polyorder}')
    if len(values) < window:
        raise IdentificationError(
            f'{len(values)} samples are fewer than the derivative window of {window}')
    if not causal:
        return savgol_filter(values, window, polyorder, deriv=order, delta=dt_s, mode='interp')
    coeffs = savgol_coeffs(window, polyorder, deriv=order, delta=dt_s, pos=window - 1, use='conv')
    out = np.full(len(values), np.nan)
    out[window - 1:] = np.convolve(values, coeffs, mode='valid')
    return out
