"""Excitation signals for identification experiments."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

__all__ = ['excitation_current']


def excitation_current(duration_s: float, dt_s: float = 0.001, seed: int = 1,
                       low_a: float = 0.1, high_a: float = 1.8, hold_s: float = 0.15,
                       smoothing_s: float = 0.03, chirp_a: float = 0.4,
                       chirp_hz: tuple[float, float] = (0.2, 4.2)) -> np.ndarray:
    """Random current levels (held hold_s, smoothed) plus a linear chirp, clipped to >= 0.

    Levels cover the operating range and the chirp the frequencies of interest, so a model
    is not fitted to one frequency, amplitude or bias.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / dt_s))
    t = np.arange(n) * dt_s
    hold = max(int(round(hold_s / dt_s)), 1)
    levels = np.repeat(rng.uniform(low_a, high_a, n // hold + 1), hold)[:n]
    alpha = np.exp(-dt_s / smoothing_s)
    smooth = lfilter([1 - alpha], [1, -alpha], levels, zi=[alpha * levels[0]])[0]
    f0, f1 = chirp_hz
    chirp = chirp_a * np.sin(2 * np.pi * (f0 + (f1 - f0) / 2 * t / duration_s) * t)
    return np.clip(smooth + chirp, 0.0, None)
