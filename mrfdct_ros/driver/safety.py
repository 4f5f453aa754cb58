"""Safety supervisor of the current driver: limits, slew, watchdog, e-stop, tie-up, plausibility.

Plain logic, no ROS: the driver node feeds it commands, measurements and flags with their
times (seconds on the sample clock) and sends whatever output() returns to the coils.
Latched faults (e-stop, tie-up, implausible sensor, stale feedback) hold the safe state until
reset(); the watchdog releases by itself when fresh commands return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ['SafetyConfig', 'SafetySupervisor', 'Status']


class Status:
    """BenchMeasurement.STATUS_* bit values (kept equal to the message constants)."""

    OK = 0
    WATCHDOG = 1
    EMERGENCY_STOP = 2
    TIE_UP = 4
    SENSOR_FAULT = 8
    CURRENT_LIMITED = 16


@dataclass(frozen=True)
class SafetyConfig:
    """Limits and timeouts, SI units in the names."""

    clutch1_max_current_a: float = 2.0
    clutch2_max_current_a: float = 2.0
    slew_rate_a_s: float = 400.0
    watchdog_timeout_s: float = 0.05
    safe_ramp_time_s: float = 0.1        # from the limit to zero, at most
    tie_up_threshold_a: float = 0.3
    tie_up_time_s: float = 0.01
    torque_limit_nm: float = 199.0       # |reading| beyond this is implausible (sensor range)
    current_plausible_a: float = 3.0     # measured |current| beyond this is implausible
    feedback_timeout_s: float = 0.05
    max_shift_announcement_s: float = 2.0  # a shift announcement ends after this at the latest
    torque_stuck_current_a: float = 0.5  # torque below torque_stuck_nm while a coil carries
    torque_stuck_nm: float = 1.0         # this much current for torque_stuck_time_s: the
    torque_stuck_time_s: float = 0.05    # sensor (or its calibration) is dead
    coil_max_current_a: float = 2.0      # hardware ceiling of both coils (read-only parameter)

    def __post_init__(self):
        """Reject non-positive or non-finite settings and limits above the ceiling, by name."""
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name}: must be positive and finite, got {value}')
        for name in ('clutch1_max_current_a', 'clutch2_max_current_a'):
            if getattr(self, name) > self.coil_max_current_a:
                raise ValueError(f'{name}: {getattr(self, name)} A is above the coil maximum '
                                 f'coil_max_current_a = {self.coil_max_current_a} A')
        if self.current_plausible_a <= self.coil_max_current_a:
            raise ValueError(f'current_plausible_a: {self.current_plausible_a} A must be above '
                             f'the coil maximum {self.coil_max_current_a} A')
        if self.torque_stuck_current_a >= self.coil_max_current_a:
            raise ValueError(f'torque_stuck_current_a: {self.torque_stuck_current_a} A must be '
                             f'below the coil maximum {self.coil_max_current_a} A')


@dataclass
class SafetySupervisor:
    """State of the safety logic; every method takes the current time in seconds."""

    config: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self):
        """Start disarmed with zero output."""
        self.output_a = np.zeros(2)
        self.last_output_s: float | None = None
        self.last_command_s: float | None = None
        self.last_feedback_s: float | None = None
        self.last_check_s: float | None = None       # of check_feedback
        self.listening_since_s = -math.inf           # end of the latest own stall
        self.stalls = 0
        self.longest_stall_s = 0.0
        self.command_a = np.zeros(2)
        self.latched: dict[str, str] = {}
        self.shift_active = False
        self.shift_until_s: float | None = None
        self.shift_expiries = 0
        self.stuck_since_s: float | None = None
        self.estop_asserted = False
        self.estop_unknown = False  # a latched e-stop's state is on its way (not latched)
        self.tie_up_since_s: float | None = None
        self.watchdog_trips = 0
        self.watchdog_active = False
        self.limited = False

    # --- inputs --------------------------------------------------------------------------

    def command(self, now_s: float, clutch1_a: float, clutch2_a: float) -> None:
        """A new current command (the watchdog is armed by the first one)."""
        value = np.array([clutch1_a, clutch2_a], dtype=float)
        if not np.all(np.isfinite(value)):
            self.latch('command', f'non-finite current command {value.tolist()}')
            return
        self.command_a = value
        self.last_command_s = now_s

    def measurement(self, now_s: float, clutch1_a: float, clutch2_a: float,
                    torque_nm: float) -> None:
        """A feedback sample; implausible values latch a sensor fault."""
        self.last_feedback_s = now_s
        values = (clutch1_a, clutch2_a, torque_nm)
        cfg = self.config
        if all(math.isfinite(v) for v in values) and abs(torque_nm) < cfg.torque_stuck_nm and \
                max(clutch1_a, clutch2_a) > cfg.torque_stuck_current_a:
            self.stuck_since_s = now_s if self.stuck_since_s is None else self.stuck_since_s
            if now_s - self.stuck_since_s >= cfg.torque_stuck_time_s:
                self.latch('sensor', f'torque reads {torque_nm:.3f} N*m while a coil carries '
                                     f'{max(clutch1_a, clutch2_a):.3f} A (for '
                                     f'{now_s - self.stuck_since_s:.3f} s): sensor or '
                                     'calibration dead')
        else:
            self.stuck_since_s = None
        if not all(math.isfinite(v) for v in values):
            self.latch('sensor', f'non-finite feedback {values}')
        elif abs(torque_nm) > self.config.torque_limit_nm:
            self.latch('sensor', f'torque {torque_nm:.3f} N*m outside '
                                 f'+-{self.config.torque_limit_nm} N*m')
        elif max(abs(clutch1_a), abs(clutch2_a)) > self.config.current_plausible_a:
            self.latch('sensor', f'current ({clutch1_a:.3f}, {clutch2_a:.3f}) A outside '
                                 f'+-{self.config.current_plausible_a} A')

    def check_feedback(self, now_s: float) -> float | None:
        """Latch a fault if the bench was silent for feedback_timeout_s while the driver listened.

        Called periodically. A gap of more than half the timeout since the previous call is a
        stall of the driver's own process (descheduled, or a DDS write blocked while a new
        reader matched, with the interpreter lock held): the silence is then counted afresh
        from the end of the stall, since a bench that answers commands could not answer those
        the stalled driver never sent. Returns the stall's length, else None.
        """
        timeout = self.config.feedback_timeout_s
        previous, self.last_check_s = self.last_check_s, now_s
        if previous is not None and now_s - previous > timeout / 2:
            stall = now_s - previous
            self.stalls += 1
            self.longest_stall_s = max(self.longest_stall_s, stall)
            self.listening_since_s = now_s
            return stall
        if self.last_feedback_s is not None:
            silent_s = now_s - max(self.last_feedback_s, self.listening_since_s)
            if silent_s > timeout:
                self.latch('feedback', f'no feedback for {silent_s:.3f} s (limit {timeout} s)')
        return None

    def set_emergency_stop(self, asserted: bool) -> None:
        """E-stop input; asserting it latches until reset() with it released."""
        self.estop_asserted = bool(asserted)
        if asserted:
            self.latch('emergency_stop', 'emergency stop asserted')

    def set_estop_unknown(self, unknown: bool) -> None:
        """The e-stop state is not known yet: counted as asserted, without latching."""
        self.estop_unknown = bool(unknown)

    def set_shift_active(self, active: bool, now_s: float, time_left_s: float = 0.0) -> None:
        """A shift announcement: both clutches may carry current, for time_left_s at most.

        Each announcement holds until now_s + time_left_s (the scheduler's remaining
        handover plus its overlap margin), capped at max_shift_announcement_s; 0 (a publisher
        that does not say) takes the cap. A silent or dead scheduler's announcement expires.
        """
        self.shift_active = bool(active)
        if not active:
            self.shift_until_s = None
            return
        cap = self.config.max_shift_announcement_s
        window = min(time_left_s, cap) if math.isfinite(time_left_s) and time_left_s > 0 \
            else cap
        self.shift_until_s = now_s + window

    def end_shift(self) -> None:
        """The scheduler is gone: its announcement no longer counts."""
        if self.shift_active:
            self.shift_expiries += 1
        self.shift_active, self.shift_until_s = False, None

    def latch(self, kind: str, reason: str) -> None:
        """Record a latched fault (first reason of each kind kept)."""
        self.latched.setdefault(kind, reason)

    def reset(self) -> tuple[bool, str]:
        """Clear latched faults and disarm; refused while the e-stop is still asserted."""
        if self.estop_asserted:
            return False, 'emergency stop is still asserted; release it first'
        cleared = sorted(self.latched)
        # inputs, not faults: they survive a reset
        shift = self.shift_active, self.shift_until_s, self.shift_expiries
        stalls = self.stalls, self.longest_stall_s
        unknown = self.estop_unknown
        self.__post_init__()
        self.shift_active, self.shift_until_s, self.shift_expiries = shift
        self.stalls, self.longest_stall_s = stalls
        self.estop_unknown = unknown
        return True, f'cleared {cleared}' if cleared else 'no faults to clear'

    # --- output --------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        """A command has been received since start or reset."""
        return self.last_command_s is not None

    @property
    def safe_state(self) -> bool:
        """Output is being driven to zero (a latched fault, the watchdog, an unknown e-stop)."""
        return bool(self.latched) or self.watchdog_active or self.estop_unknown

    def status(self) -> int:
        """BenchMeasurement status bits."""
        bits = Status.WATCHDOG if self.watchdog_active else 0
        if 'emergency_stop' in self.latched or self.estop_unknown:
            bits |= Status.EMERGENCY_STOP
        if 'tie_up' in self.latched:
            bits |= Status.TIE_UP
        if {'sensor', 'feedback', 'command'} & set(self.latched):
            bits |= Status.SENSOR_FAULT
        if self.limited:
            bits |= Status.CURRENT_LIMITED
        return bits

    def output(self, now_s: float) -> np.ndarray:
        """Coil currents to apply now."""
        cfg = self.config
        limits = np.array([cfg.clutch1_max_current_a, cfg.clutch2_max_current_a])
        dt = 0.0 if self.last_output_s is None else min(max(now_s - self.last_output_s, 0.0),
                                                         cfg.watchdog_timeout_s)
        self.last_output_s = now_s
        watchdog = self.armed and now_s - self.last_command_s > cfg.watchdog_timeout_s
        if watchdog and not self.watchdog_active:
            self.watchdog_trips += 1
        self.watchdog_active = watchdog
        if self.shift_until_s is not None and now_s > self.shift_until_s:
            self.end_shift()
        if self.safe_state or not self.armed:
            ramp = limits.max() / cfg.safe_ramp_time_s * max(dt, 1e-12)
            self.output_a = np.maximum(self.output_a - ramp, 0.0) if self.armed or \
                self.latched else np.zeros(2)
            self.tie_up_since_s = None
            self.limited = False
            return self.output_a.copy()
        target = np.clip(self.command_a, 0.0, limits)
        step = cfg.slew_rate_a_s * dt
        limited = np.clip(target, self.output_a - step, self.output_a + step)
        self.limited = bool(np.any(limited != self.command_a))
        if np.all(limited > cfg.tie_up_threshold_a) and not self.shift_active:
            self.tie_up_since_s = now_s if self.tie_up_since_s is None else self.tie_up_since_s
            if now_s - self.tie_up_since_s >= cfg.tie_up_time_s:
                self.latch('tie_up', f'both clutches above {cfg.tie_up_threshold_a} A outside '
                                     f'a shift ({limited[0]:.3f}, {limited[1]:.3f}) A')
                return self.output(now_s)
        else:
            self.tie_up_since_s = None
        self.output_a = limited
        return self.output_a.copy()
