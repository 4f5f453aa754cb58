"""Torque reference trajectories with analytic first and second derivatives.

Each trajectory maps times (s, relative to its own start) to (T, dT/dt, d2T/dt2) in N*m,
N*m/s, N*m/s^2, vectorised over numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['Constant', 'RaisedCosine', 'Ramp', 'Sine', 'SmoothStep', 'Trajectory',
           'sine_group']


class Trajectory:
    """Base: sample(t) -> (value, rate, accel); duration_s (inf if open-ended)."""

    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        raise NotImplementedError


@dataclass
class Constant(Trajectory):
    """T = value."""

    value_nm: float
    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        t = np.asarray(t_s, dtype=float)
        return np.full_like(t, self.value_nm), np.zeros_like(t), np.zeros_like(t)


@dataclass
class RaisedCosine(Trajectory):
    """bias + amplitude (1 - cos 2 pi f t) / 2: from bias up to bias + amplitude and back."""

    bias_nm: float
    amplitude_nm: float
    frequency_hz: float
    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        w = 2 * np.pi * self.frequency_hz
        t = np.asarray(t_s, dtype=float)
        half = self.amplitude_nm / 2
        return (self.bias_nm + half * (1 - np.cos(w * t)), half * w * np.sin(w * t),
                half * w**2 * np.cos(w * t))


@dataclass
class Sine(Trajectory):
    """bias + amplitude sin 2 pi f t (the literal reading of 'amplitude, bias')."""

    bias_nm: float
    amplitude_nm: float
    frequency_hz: float
    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        w = 2 * np.pi * self.frequency_hz
        t = np.asarray(t_s, dtype=float)
        a = self.amplitude_nm
        return self.bias_nm + a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t)


@dataclass
class SmoothStep(Trajectory):
    """From start to end over rise_s with a quintic (zero rate and accel at both ends)."""

    start_nm: float
    end_nm: float
    rise_s: float
    delay_s: float = 0.0
    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        t = np.asarray(t_s, dtype=float)
        s = np.clip((t - self.delay_s) / self.rise_s, 0.0, 1.0)
        inside = (t > self.delay_s) & (t < self.delay_s + self.rise_s)
        span = self.end_nm - self.start_nm
        value = self.start_nm + span * (10 * s**3 - 15 * s**4 + 6 * s**5)
        rate = np.where(inside, span * (30 * s**2 - 60 * s**3 + 30 * s**4) / self.rise_s, 0.0)
        accel = np.where(inside, span * (60 * s - 180 * s**2 + 120 * s**3) / self.rise_s**2, 0.0)
        return value, rate, accel


@dataclass
class Ramp(Trajectory):
    """Linear from start to end at rate_nm_s, after delay_s (corners are not smoothed)."""

    start_nm: float
    end_nm: float
    rate_nm_s: float
    delay_s: float = 0.0
    duration_s: float = np.inf

    def sample(self, t_s):
        """Values and derivatives at times t_s."""
        t = np.asarray(t_s, dtype=float)
        span = self.end_nm - self.start_nm
        ramp_s = abs(span) / self.rate_nm_s
        s = np.clip((t - self.delay_s) / ramp_s, 0.0, 1.0)
        inside = (t > self.delay_s) & (t < self.delay_s + ramp_s)
        return (self.start_nm + span * s, np.where(inside, np.sign(span) * self.rate_nm_s, 0.0),
                np.zeros_like(t))


def sine_group(reading: str, bias_nm: float, amplitude_nm: float, frequency_hz: float,
               duration_s: float) -> Trajectory:
    """A paper sine group under the configured reading of 'amplitude, bias'.

    'raised_cosine' (default in config/data/scenarios.yaml): bias up to bias + amplitude, because
    the locked bench cannot make negative torque; 'sine': bias + amplitude sin.
    """
    if reading == 'raised_cosine':
        return RaisedCosine(bias_nm, amplitude_nm, frequency_hz, duration_s)
    if reading == 'sine':
        return Sine(bias_nm, amplitude_nm, frequency_hz, duration_s)
    raise ValueError(f"sine_reading: {reading!r} is not 'raised_cosine' or 'sine'")
