"""Shift scheduling and scenarios (no ROS): gear state, references, clutch-to-clutch shifts.

The scheduler is a clock-driven state machine: reference(t) gives the torque reference for
time t (total, per-clutch shares, derivatives) and advances shifts; observe() feeds the
measured output torque to the running shift's monitor. Scenarios come from a YAML file:
the paper's sine groups, steps, ramps and upshift series.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from mrfdct_ros.control import references as refs
from mrfdct_ros.control.shift import PROFILES, ShiftMonitor, split
from mrfdct_ros.control.torque_control import Reference

__all__ = ['ActiveShift', 'Scenario', 'ShiftScheduler', 'ScenarioError', 'load_scenarios']

STATE_GEAR_1, STATE_GEAR_2, STATE_UPSHIFTING, STATE_DOWNSHIFTING, STATE_FAULT = 1, 2, 3, 4, 5


class ScenarioError(ValueError):
    """A scenario file or entry that cannot be used; the message names it."""


@dataclass
class Segment:
    """Part of a scenario: a trajectory in one gear, or a shift at a held torque."""

    duration_s: float
    gear: int
    trajectory: refs.Trajectory | None = None
    shift_to: int | None = None
    handover_s: float = 0.3
    profile: str = 'cosine'
    label: str = ''


@dataclass
class Scenario:
    """Named sequence of segments, with what to compare it with."""

    name: str
    segments: list[Segment]
    paper_rmse_nm: float | None = None
    evaluate_from_s: float = 0.0   # start of the part scored (after the settling hold)

    @property
    def duration_s(self) -> float:
        """Total length, s."""
        return float(sum(s.duration_s for s in self.segments))

    def sample(self, t_s):
        """Total reference (T, dT/dt, d2T/dt2) at times t_s from the start, vectorised.

        Shift segments contribute their held demand; the split between the clutches is the
        scheduler's (ShiftScheduler.reference).
        """
        t = np.asarray(t_s, dtype=float)
        parts = [np.full_like(t, np.nan) for _ in range(3)]
        offset = 0.0
        for segment in self.segments:
            inside = (t >= offset) & (t < offset + segment.duration_s)
            for part, values in zip(parts, segment.trajectory.sample(t[inside] - offset),
                                    strict=True):
                part[inside] = values
            offset += segment.duration_s
        return tuple(parts)


def _number(entry: dict, key: str, where: str, default=None) -> float:
    value = entry.get(key, default)
    if value is None:
        raise ScenarioError(f'{where}: missing {key}')
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f'{where}: {key} is not a number ({value!r})') from None


def _build(name: str, entry: dict, reading: str, settle_s: float) -> Scenario:
    where = f'scenario {name}'
    kind = entry.get('type')
    gear = int(entry.get('gear', 1))
    if gear not in (1, 2):
        raise ScenarioError(f'{where}: gear {gear} is not 1 or 2')
    if kind == 'sine':
        traj = refs.sine_group(reading, _number(entry, 'bias_nm', where),
                               _number(entry, 'amplitude_nm', where),
                               _number(entry, 'frequency_hz', where),
                               _number(entry, 'duration_s', where))
        start = float(traj.sample(0.0)[0])
        return Scenario(name, [Segment(settle_s, gear, refs.Constant(start), label='settle'),
                               Segment(traj.duration_s, gear, traj, label='sine')],
                        entry.get('paper_rmse_nm'), settle_s)
    if kind == 'step':
        start, end = _number(entry, 'start_nm', where), _number(entry, 'end_nm', where)
        traj = refs.SmoothStep(start, end, _number(entry, 'rise_s', where, 0.02),
                               delay_s=_number(entry, 'delay_s', where, 0.5))
        return Scenario(name, [Segment(settle_s, gear, refs.Constant(start), label='settle'),
                               Segment(_number(entry, 'duration_s', where), gear, traj,
                                       label='step')], None, settle_s)
    if kind == 'ramp':
        start, end = _number(entry, 'start_nm', where), _number(entry, 'end_nm', where)
        traj = refs.Ramp(start, end, _number(entry, 'rate_nm_s', where),
                         delay_s=_number(entry, 'delay_s', where, 0.5))
        return Scenario(name, [Segment(settle_s, gear, refs.Constant(start), label='settle'),
                               Segment(_number(entry, 'duration_s', where), gear, traj,
                                       label='ramp')], None, settle_s)
    if kind == 'upshift_series':
        torques = entry.get('torques_nm')
        if not isinstance(torques, list) or not torques:
            raise ScenarioError(f'{where}: torques_nm must be a non-empty list')
        handover = _number(entry, 'handover_time_s', where, 0.3)
        hold = _number(entry, 'hold_s', where, 1.0)
        profile = entry.get('profile', 'cosine')
        if profile not in PROFILES:
            raise ScenarioError(f'{where}: profile {profile!r} is not one of {PROFILES}')
        segments = []
        for index, torque in enumerate(float(t) for t in torques):
            hold_1 = refs.Constant(torque)
            segments += [
                Segment(hold, 1, hold_1, label=f'group{index + 1}:gear1'),
                Segment(handover, 1, hold_1, shift_to=2, handover_s=handover, profile=profile,
                        label=f'group{index + 1}:upshift'),
                Segment(hold, 2, hold_1, label=f'group{index + 1}:gear2'),
                Segment(handover, 2, hold_1, shift_to=1, handover_s=handover, profile=profile,
                        label=f'group{index + 1}:downshift')]
        return Scenario(name, segments)
    raise ScenarioError(f"{where}: type {kind!r} is not 'sine', 'step', 'ramp' or "
                        "'upshift_series'")


def load_scenarios(path: str | Path) -> dict[str, Scenario]:
    """Read config/data/scenarios.yaml: sine_reading, settle_s and the named scenarios."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f'{path}: cannot read ({exc})') from None
    reading = data.get('sine_reading', 'raised_cosine')
    settle_s = float(data.get('settle_s', 1.0))
    entries = data.get('scenarios')
    if not isinstance(entries, dict) or not entries:
        raise ScenarioError(f'{path}: no scenarios')
    try:
        return {name: _build(name, entry or {}, reading, settle_s)
                for name, entry in entries.items()}
    except ValueError as exc:
        raise ScenarioError(f'{path}: {exc}') from None


@dataclass
class ActiveShift:
    """A shift under way."""

    start_s: float
    handover_s: float
    profile: str
    upshift: bool
    monitor: ShiftMonitor
    cancelled_at_s: float | None = None
    origin_progress: float = 0.0

    def progress(self, t_s: float) -> float:
        """0..1 through the handover (backwards after a cancel)."""
        if self.cancelled_at_s is None:
            return float(np.clip((t_s - self.start_s) / self.handover_s, 0.0, 1.0))
        back = (t_s - self.cancelled_at_s) / self.handover_s
        return float(np.clip(self.origin_progress - back, 0.0, 1.0))

    def time_left_s(self, t_s: float) -> float:
        """Handover time still to run (back to the start after a cancel), s."""
        progress = self.progress(t_s)
        return (progress if self.cancelled_at_s is not None else 1.0 - progress) * \
            self.handover_s


@dataclass
class ShiftScheduler:
    """Gear state, scenario playback and shifts on a sample clock."""

    dt_s: float = 0.001
    gear: int = 1
    idle_torque_nm: float = 20.0
    monitor_settings: dict = field(default_factory=dict)

    def __post_init__(self):
        """Start in gear with no scenario and no shift."""
        self.scenario: Scenario | None = None
        self.scenario_start_s = 0.0
        self.shift: ActiveShift | None = None
        self.finished_shifts: list[dict] = []
        self.hold = refs.Constant(self.idle_torque_nm)
        self.hold_start_s = 0.0
        self._last_total = (self.idle_torque_nm, 0.0, 0.0)
        self.fault = False

    # --- state ---------------------------------------------------------------------------

    @property
    def state(self) -> int:
        """GearState.STATE_* value."""
        if self.fault:
            return STATE_FAULT
        if self.shift is not None:
            return STATE_UPSHIFTING if self.shift.upshift else STATE_DOWNSHIFTING
        return STATE_GEAR_1 if self.gear == 1 else STATE_GEAR_2

    @property
    def target_gear(self) -> int:
        """Gear being shifted to (the engaged gear when not shifting)."""
        if self.shift is None:
            return self.gear
        return 2 if self.shift.upshift else 1

    # --- commands ------------------------------------------------------------------------

    def start_scenario(self, scenario: Scenario, t_s: float) -> None:
        """Play a scenario from t_s; the first segment's gear must be engaged."""
        if self.shift is not None:
            raise ScenarioError('a shift is under way')
        first = scenario.segments[0].gear
        if first != self.gear:
            raise ScenarioError(f'scenario {scenario.name} starts in gear {first}; '
                                f'gear {self.gear} is engaged (shift first)')
        self.scenario, self.scenario_start_s = scenario, t_s

    def stop_scenario(self, t_s: float) -> None:
        """Hold the present torque from t_s."""
        self.scenario = None
        self.hold = refs.Constant(self._last_total[0])
        self.hold_start_s = t_s

    def start_shift(self, target_gear: int, handover_s: float, profile: str, t_s: float):
        """Begin a clutch-to-clutch shift to target_gear at the present demand."""
        if target_gear not in (1, 2):
            raise ScenarioError(f'target gear {target_gear} is not 1 or 2')
        if profile not in PROFILES:
            raise ScenarioError(f'profile {profile!r} is not one of {PROFILES}')
        if not handover_s > 0:
            raise ScenarioError(f'handover time {handover_s} s must be positive')
        if self.shift is not None:
            raise ScenarioError('a shift is already under way')
        if target_gear == self.gear:
            raise ScenarioError(f'gear {target_gear} is already engaged')
        monitor = ShiftMonitor(self.dt_s, **self.monitor_settings)
        self.shift = ActiveShift(t_s, handover_s, profile, target_gear == 2, monitor)
        return self.shift

    def cancel_shift(self, t_s: float) -> None:
        """Hand the torque back to the original clutch, at the same pace."""
        if self.shift is not None and self.shift.cancelled_at_s is None:
            self.shift.origin_progress = self.shift.progress(t_s)
            self.shift.cancelled_at_s = t_s

    # --- the clock -----------------------------------------------------------------------

    def _scenario_segment(self, t_s: float):
        local = t_s - self.scenario_start_s
        start = 0.0
        for segment in self.scenario.segments:
            if local < start + segment.duration_s:
                return segment, local - start
            start += segment.duration_s
        return None, local

    def reference(self, t_s: float) -> tuple[Reference, dict]:
        """Reference for time t_s, and events ({'shift_done': figures, 'scenario_done': name})."""
        events: dict = {}
        if self.scenario is not None:
            segment, local = self._scenario_segment(t_s)
            if segment is None:
                events['scenario_done'] = self.scenario.name
                self.stop_scenario(t_s)
            else:
                if segment.shift_to is not None and self.shift is None and \
                        segment.shift_to != self.gear:
                    self.start_shift(segment.shift_to, segment.handover_s, segment.profile,
                                     t_s - local)
                traj = segment.trajectory
                total = tuple(float(v) for v in traj.sample(local))
                return self._with_shift(t_s, total, events)
        total = tuple(float(v) for v in self.hold.sample(t_s - self.hold_start_s))
        return self._with_shift(t_s, total, events)

    def _with_shift(self, t_s, total, events):
        self._last_total = total
        shift = self.shift
        if shift is None:
            zero = (0.0, 0.0, 0.0)
            shares = (total, zero) if self.gear == 1 else (zero, total)
            return Reference(self.gear, total, *shares), events
        s = shift.progress(t_s)
        # after a cancel the handover runs backwards: ds/dt = -1 / handover
        pace = shift.handover_s if shift.cancelled_at_s is None else -shift.handover_s
        off, on = split(shift.profile, s, pace, *total, upshift=True)
        off, on = (tuple(float(v) for v in off), tuple(float(v) for v in on))
        shares = (off, on) if shift.upshift else (on, off)
        reference = Reference(self.gear, total, *shares)
        done = (shift.cancelled_at_s is None and s >= 1.0) or \
            (shift.cancelled_at_s is not None and s <= 0.0)
        if done:
            figures = shift.monitor.figures()
            figures['shift_time_s'] = float(t_s - shift.start_s)
            figures['cancelled'] = shift.cancelled_at_s is not None
            if shift.cancelled_at_s is None:
                self.gear = 2 if shift.upshift else 1
            figures['final_gear'] = self.gear
            self.finished_shifts.append(figures)
            self.shift = None
            events['shift_done'] = figures
        return reference, events

    def observe(self, reference: Reference, measured_nm: float) -> None:
        """Feed the measured output torque of the step the reference was for."""
        if self.shift is not None:
            share1, share2 = reference.clutch1[0], reference.clutch2[0]
            self.shift.monitor.add(reference.torque[0], measured_nm, share1, share2,
                                   share1 + share2, self.shift.upshift)

    def progress(self, t_s: float) -> float:
        """Progress of the running shift (0 when none)."""
        return self.shift.progress(t_s) if self.shift is not None else 0.0

    def shift_time_left_s(self, t_s: float) -> float:
        """Handover time the running shift still needs, s (0 when none)."""
        return self.shift.time_left_s(t_s) if self.shift is not None else 0.0
