"""PID on the torque error with the features bench users ask for.

* derivative on error or on measurement, through a first-order filter (time constant tf);
* anti-windup by back-calculation driven by the total clamped command
  (feedforward + PID, then the clamp): the integrator is bled by kt (u_clamped - u) so that it
  stops winding while the actuator saturates;
* output clamp, dt from stamps bounded to [dt_min, dt_max];
* bumpless gain changes (the integrator absorbs the jump) and enable (reset, or track the
  command already applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ['PidGains', 'PidController', 'PidOutput']


@dataclass(frozen=True)
class PidGains:
    """Gains in A per N*m (kp), A per N*m*s (ki), A*s per N*m (kd)."""

    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    derivative_filter_s: float = 0.002
    tracking_gain: float | None = None  # back-calculation gain kt, 1/s; None: ki / kp or 1/tf

    def __post_init__(self):
        """Refuse negative or non-finite gains, naming them."""
        for name in ('kp', 'ki', 'kd', 'derivative_filter_s'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f'{name}: must be >= 0 and finite, got {value}')
        if self.tracking_gain is not None and not self.tracking_gain > 0:
            raise ValueError(f'tracking_gain: must be positive, got {self.tracking_gain}')

    @property
    def kt(self) -> float:
        """Back-calculation gain, 1/s."""
        if self.tracking_gain is not None:
            return self.tracking_gain
        if self.kp > 0 and self.ki > 0:
            return self.ki / self.kp
        return 1.0 / max(self.derivative_filter_s, 1e-3)


@dataclass
class PidOutput:
    """One update's terms (A) and the clamped total command."""

    p: float
    i: float
    d: float
    command: float
    saturated: bool


class PidController:
    """Discrete PID: backward Euler integrator, filtered derivative."""

    def __init__(self, gains: PidGains, output_min: float = 0.0, output_max: float = 2.0,
                 derivative_on: str = 'measurement', dt_nominal: float = 0.001,
                 dt_min: float = 1e-5, dt_max: float = 0.05):
        """Configure; derivative_on is 'error' or 'measurement'."""
        if derivative_on not in ('error', 'measurement'):
            raise ValueError(f"derivative_on: {derivative_on!r} is not 'error' or 'measurement'")
        if not output_min < output_max:
            raise ValueError(f'output clamp [{output_min}, {output_max}] is empty')
        self.gains = gains
        self.output_min, self.output_max = output_min, output_max
        self.derivative_on = derivative_on
        self.dt_nominal, self.dt_min, self.dt_max = dt_nominal, dt_min, dt_max
        self.reset()

    def reset(self) -> None:
        """Zero the integrator and the derivative filter."""
        self.integral = 0.0
        self.derivative = 0.0
        self._previous = None   # (signal the derivative acts on)
        self._last_time = None
        self._last_error = 0.0
        self._last_feedforward = 0.0

    def enable(self, applied_command: float | None = None, feedforward: float = 0.0,
               error: float = 0.0) -> None:
        """Start (again). None: reset; else track applied_command, so output does not jump."""
        self.reset()
        if applied_command is not None:
            self.integral = applied_command - feedforward - self.gains.kp * error

    def restart_clock(self, time_s: float | None) -> None:
        """The next step is one nominal period after time_s (a gap is not integrated)."""
        self._last_time = None if time_s is None else time_s - self.dt_nominal

    def set_gains(self, gains: PidGains) -> None:
        """Change gains without a bump: the integrator takes up the proportional difference."""
        self.integral += (self.gains.kp - gains.kp) * self._last_error
        self.gains = gains

    def _dt(self, time_s: float | None) -> float:
        if time_s is None or self._last_time is None:
            dt = self.dt_nominal
        else:
            dt = time_s - self._last_time
            if not self.dt_min <= dt <= self.dt_max:
                dt = min(max(dt, self.dt_min), self.dt_max) if dt > 0 else self.dt_nominal
        self._last_time = time_s
        return dt

    def update(self, reference: float, measurement: float, time_s: float | None = None,
               feedforward: float = 0.0) -> PidOutput:
        """One step: PID terms for the error, then the clamp of feedforward + PID."""
        g = self.gains
        dt = self._dt(time_s)
        error = reference - measurement
        signal = error if self.derivative_on == 'error' else -measurement
        if self._previous is None:
            self._previous = signal
        raw_rate = (signal - self._previous) / dt
        self._previous = signal
        alpha = dt / (g.derivative_filter_s + dt)
        self.derivative += alpha * (raw_rate - self.derivative)
        p = g.kp * error
        d = g.kd * self.derivative
        i = self.integral
        unclamped = feedforward + p + i + d
        command = min(max(unclamped, self.output_min), self.output_max)
        # back-calculation on the total command; integrate with the current error
        self.integral += (g.ki * error + g.kt * (command - unclamped)) * dt
        self._last_error = error
        self._last_feedforward = feedforward
        return PidOutput(p=p, i=i, d=d, command=command, saturated=command != unclamped)
