"""Excitation signals and current programs for open-loop identification experiments."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

__all__ = ['CurrentProgram', 'ProgramError', 'excitation_current', 'load_programs',
           'sine_current']


class ProgramError(ValueError):
    """A current program file or entry that cannot be used (the text names it)."""


def excitation_current(duration_s: float, dt_s: float = 0.001, seed: int = 1,
                       low_a: float = 0.1, high_a: float = 1.8, hold_s: float = 0.15,
                       smoothing_s: float = 0.03, chirp_a: float = 0.4,
                       chirp_hz: tuple[float, float] = (0.2, 4.2),
                       max_a: float = 2.0) -> np.ndarray:
    """Random current levels (held hold_s, smoothed) plus a linear chirp, within 0..max_a.

    Levels cover the operating range and the chirp the frequencies of interest, so a model
    is not fitted to one frequency, amplitude or bias.
    """
    from scipy.signal import lfilter  # here: see simulate_linear in ident/model.py

    rng = np.random.default_rng(seed)
    n = int(round(duration_s / dt_s))
    t = np.arange(n) * dt_s
    hold = max(int(round(hold_s / dt_s)), 1)
    levels = np.repeat(rng.uniform(low_a, high_a, n // hold + 1), hold)[:n]
    alpha = np.exp(-dt_s / smoothing_s)
    smooth = lfilter([1 - alpha], [1, -alpha], levels, zi=[alpha * levels[0]])[0]
    f0, f1 = chirp_hz
    chirp = chirp_a * np.sin(2 * np.pi * (f0 + (f1 - f0) / 2 * t / duration_s) * t)
    return np.clip(smooth + chirp, 0.0, max_a)  # max_a: the coil current limit


def sine_current(duration_s: float, frequency_hz: float, amplitude_a: float, bias_a: float,
                 dt_s: float = 0.001, lead_in_s: float = 0.0) -> np.ndarray:
    """bias_a - amplitude_a cos(2 pi f t) for duration_s, after a lead_in_s rise from zero.

    Held-out validation tests: the lead-in rises from rest to the trough along a half
    cosine and the sine starts there, so the program has no step in it (a step from rest
    is the worst case of the free-run comparison, and not a test of the sine).
    """
    t = np.arange(int(round(duration_s / dt_s))) * dt_s
    sine = bias_a - amplitude_a * np.cos(2 * np.pi * frequency_hz * t)
    n_lead = int(round(lead_in_s / dt_s))
    rise = (bias_a - amplitude_a) * (1 - np.cos(np.pi * np.arange(n_lead) / max(n_lead, 1))) / 2
    return np.clip(np.r_[rise, sine], 0.0, None)


@dataclass
class CurrentProgram:
    """A named open-loop current sequence for one clutch (the other stays at zero)."""

    name: str
    clutch: int
    currents_a: np.ndarray  # (N, 2): both clutch currents per sample, A
    dt_s: float

    @property
    def duration_s(self) -> float:
        """Length of the program, s."""
        return len(self.currents_a) * self.dt_s


def _build_program(name: str, entry: dict, dt_s: float) -> CurrentProgram:
    def number(key, default=None):
        value = entry.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProgramError(f'program {name}: {key} must be a number, got {value!r}')
        return float(value)

    clutch = entry.get('clutch')
    if clutch not in (1, 2):
        raise ProgramError(f'program {name}: clutch must be 1 or 2, got {clutch!r}')
    duration = number('duration_s')
    if not duration > 0:
        raise ProgramError(f'program {name}: duration_s must be positive, got {duration}')
    kind = entry.get('type')
    if kind == 'random_chirp':
        signal = excitation_current(duration, dt_s, seed=int(number('seed', 1)),
                                    low_a=number('low_a', 0.1), high_a=number('high_a', 1.8),
                                    chirp_a=number('chirp_a', 0.4))
    elif kind == 'sine':
        signal = sine_current(duration, number('frequency_hz'), number('amplitude_a'),
                              number('bias_a'), dt_s, number('lead_in_s', 0.0))
    else:
        raise ProgramError(f"program {name}: type {kind!r} is not 'random_chirp' or 'sine'")
    currents = np.zeros((len(signal), 2))
    currents[:, clutch - 1] = signal
    return CurrentProgram(name, clutch, currents, dt_s)


def load_programs(path: str | Path, dt_s: float = 0.001) -> dict[str, CurrentProgram]:
    """Read a programs file (config/data/excitation.yaml): {programs: {name: entry}}."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ProgramError(f'{path}: cannot read ({exc})') from None
    entries = data.get('programs') if isinstance(data, dict) else None
    if not isinstance(entries, dict) or not entries:
        raise ProgramError(f'{path}: no programs')
    try:
        return {name: _build_program(name, entry or {}, dt_s) for name, entry in entries.items()}
    except ProgramError as exc:
        raise ProgramError(f'{path}: {exc}') from None
