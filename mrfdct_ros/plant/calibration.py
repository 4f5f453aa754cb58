"""The calibration targets of a plant profile, measured on the batch simulation (no ROS).

Each target comes from the paper (docs/plant_calibration.md gives the source of each):

* idle: with both coils at zero the steady output torque is at most 4 N*m after any
  history (rest, a 2 A hold on either clutch, the test sines, shifts of every profile);
* reach: at i_max gear 1 gives at least 80 N*m and gear 2 at least 70 N*m;
* paper_prediction: the paper's forward structure (T <- I, I', I''; no bias), identified
  from one excitation run, predicts each of the paper's test sines in free run with a
  maximum |error| of at most 6 N*m and a fit of at least 80 %;
* hysteresis: at 1 Hz over 10-60 N*m the falling branch lies at least 3 N*m above the
  rising one, and the loop widens from 0.5 to 1 to 2 Hz;
* best_beats_paper: the best forward structure's mean held-out fit beats the paper's by
  at least 5 points.

The experiments use the package's own programs (config/data/excitation.yaml) and model specs
(config/data/model_specs.yaml), sensors included, as the demo does over DDS.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrfdct_ros.control.shift import PROFILES as SHIFT_PROFILES
from mrfdct_ros.control.shift import profile as shift_profile
from mrfdct_ros.ident import Segment, fit_model
from mrfdct_ros.ident.excitation import load_programs, sine_current
from mrfdct_ros.ident.spec import load_specs
from mrfdct_ros.paths import find_data
from mrfdct_ros.plant.params import PlantParams
from mrfdct_ros.plant.physics import BenchPlant

__all__ = ['CalibrationReport', 'Target', 'measure']

IDLE_MAX_NM = 4.0
REACH_MIN_NM = {1: 80.0, 2: 70.0}
PAPER_MAX_ERROR_NM = 6.0
PAPER_MIN_FIT_PERCENT = 80.0
LOOP_MIN_NM = 3.0
LOOP_RANGE_NM = (10.0, 60.0)
LOOP_FREQUENCIES_HZ = (0.5, 1.0, 2.0)
BEST_MARGIN_POINTS = 5.0
# Both coils at zero for this long before the idle torque is read (its lags are < 10 ms).
_SETTLE_STEPS = 1500
_HANDOVER_S = 0.3   # the scenarios' upshift handover time (config/data/scenarios.yaml)


@dataclass
class Target:
    """One calibration target: what was measured against what is required."""

    name: str
    measured: float
    required: str          # e.g. '<= 4.0'
    passed: bool
    detail: str = ''

    def line(self) -> str:
        """One printable line: name, measured, required, verdict."""
        verdict = 'ok' if self.passed else 'MISSED'
        detail = f'  ({self.detail})' if self.detail else ''
        return f'{self.name:<56} {self.measured:8.2f}   {self.required:<10} {verdict}{detail}'


@dataclass
class CalibrationReport:
    """Every target of one profile."""

    targets: list[Target] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when every target is met."""
        return all(t.passed for t in self.targets)

    def by_name(self) -> dict[str, Target]:
        """Targets keyed by name."""
        return {t.name: t for t in self.targets}


def _simulate(params: PlantParams, commands_a: np.ndarray, seed: int = 0):
    return BenchPlant(params, seed=seed).simulate(commands_a)


def _on_clutch(clutch: int, current_a: np.ndarray) -> np.ndarray:
    commands = np.zeros((len(current_a), 2))
    commands[:, clutch - 1] = current_a
    return commands


def _shift_history(name: str, level_a: float, dt_s: float) -> np.ndarray:
    """Gear 1 held, upshift, gear 2 held, downshift: the currents follow the profile."""
    hold = int(round(1.0 / dt_s))
    phi = shift_profile(name, np.arange(int(round(_HANDOVER_S / dt_s)) + 1)
                        * dt_s / _HANDOVER_S)[0]
    up = np.c_[level_a * (1 - phi), level_a * phi]
    return np.vstack([np.tile([level_a, 0.0], (hold, 1)), up, np.tile([0.0, level_a], (hold, 1)),
                      up[::-1]])


def _idle_histories(params: PlantParams, programs: dict) -> dict[str, np.ndarray]:
    dt = params.sample_time_s
    hold = int(round(1.0 / dt))
    histories = {'at rest': np.zeros((1, 2))}
    for clutch in (1, 2):
        histories[f'after a {params.i_max_a:g} A hold on clutch {clutch}'] = _on_clutch(
            clutch, np.full(hold, params.i_max_a))
        sines = [p.currents_a for n, p in programs.items() if n.startswith(f'gear{clutch}_sine')]
        histories[f'after the gear {clutch} test sines'] = np.vstack(sines)
    for name in SHIFT_PROFILES:
        histories[f'after {name} up- and downshifts'] = _shift_history(name, 1.5, dt)
    return histories


def _idle_targets(params: PlantParams, programs: dict) -> list[Target]:
    targets = []
    for label, history in _idle_histories(params, programs).items():
        commands = np.vstack([history, np.zeros((_SETTLE_STEPS, 2))])
        torque = _simulate(params, commands).truth['output_torque_nm'][-200:].mean()
        targets.append(Target(f'idle torque {label}, N*m', float(torque), f'<= {IDLE_MAX_NM:g}',
                              bool(torque <= IDLE_MAX_NM)))
    return targets


def _reach_targets(params: PlantParams) -> list[Target]:
    targets = []
    for gear in (1, 2):
        commands = _on_clutch(gear, np.full(int(round(1.5 / params.sample_time_s)),
                                            params.i_max_a))
        torque = float(_simulate(params, commands).truth['output_torque_nm'][-100:].mean())
        required = REACH_MIN_NM[gear]
        targets.append(Target(f'gear {gear} torque at i_max, N*m', torque, f'>= {required:g}',
                              torque >= required))
    return targets


def _segment(params: PlantParams, program, held_out: bool, seed: int) -> Segment:
    trace = _simulate(params, program.currents_a, seed)
    channel = f'clutch{program.clutch}_current_a'
    return Segment(program.name, params.sample_time_s,
                   {channel: trace.measured_current_a[:, program.clutch - 1],
                    'output_torque_nm': trace.measured_torque_nm}, held_out=held_out)


def _held_out(model) -> list[dict]:
    return [f for f in model.fits if f['held_out']]


def _prediction_targets(params: PlantParams, programs: dict, specs: dict) -> list[Target]:
    targets = []
    for gear in (1, 2):
        train = _segment(params, programs[f'gear{gear}_excitation'], False, seed=10 + gear)
        tests = [_segment(params, p, True, seed=20 + 10 * gear + i)
                 for i, (n, p) in enumerate(programs.items())
                 if n.startswith(f'gear{gear}_sine')]
        paper = fit_model(specs[f'gear{gear}_forward_paper'], [train], tests)
        best = fit_model(specs[f'gear{gear}_forward_best'], [train], tests)
        for fit in _held_out(paper):
            targets.append(Target(f'paper structure {fit["segment"]} max |error|, N*m',
                                  fit['max_abs_error'], f'<= {PAPER_MAX_ERROR_NM:g}',
                                  fit['max_abs_error'] <= PAPER_MAX_ERROR_NM))
            targets.append(Target(f'paper structure {fit["segment"]} fit, %',
                                  fit['fit_percent'], f'>= {PAPER_MIN_FIT_PERCENT:g}',
                                  fit['fit_percent'] >= PAPER_MIN_FIT_PERCENT))
        paper_mean = float(np.mean([f['fit_percent'] for f in _held_out(paper)]))
        best_mean = float(np.mean([f['fit_percent'] for f in _held_out(best)]))
        margin = best_mean - paper_mean
        targets.append(Target(
            f"gear {gear} best structure over the paper's, fit points", margin,
            f'>= {BEST_MARGIN_POINTS:g}', margin >= BEST_MARGIN_POINTS,
            f'{best.spec.structure} {best_mean:.1f} % against '
            f'{paper_mean:.1f} %'))
    return targets


def _static_curve(params: PlantParams, gear: int) -> tuple[np.ndarray, np.ndarray]:
    levels = np.linspace(0.0, params.i_max_a, 41)
    steps = int(round(0.4 / params.sample_time_s))
    commands = _on_clutch(gear, np.repeat(levels, steps))
    torque = _simulate(params, commands).truth['output_torque_nm'].reshape(len(levels), steps)
    return levels, torque[:, -1]


def loop_width_nm(params: PlantParams, gear: int, frequency_hz: float,
                  torque_range_nm: tuple[float, float] = LOOP_RANGE_NM) -> float:
    """Largest falling-minus-rising torque gap at equal coil current, middle 60 % of a cycle.

    The current sine spans the currents that give torque_range_nm in steady state; the last
    of three cycles is measured on the true coil current and output torque.
    """
    levels, static = _static_curve(params, gear)
    low_a, high_a = np.interp(torque_range_nm, static, levels)
    dt = params.sample_time_s
    current = sine_current(3.0 / frequency_hz, frequency_hz, (high_a - low_a) / 2,
                           (high_a + low_a) / 2, dt, lead_in_s=0.5)
    trace = _simulate(params, _on_clutch(gear, current))
    n = int(round(1.0 / frequency_hz / dt))
    coil = trace.truth[f'clutch{gear}_coil_current_a'][-n:]
    torque = trace.truth['output_torque_nm'][-n:]
    rate = np.gradient(coil)
    probe = np.linspace(low_a + 0.2 * (high_a - low_a), high_a - 0.2 * (high_a - low_a), 25)

    def branch(mask):
        order = np.argsort(coil[mask])
        return np.interp(probe, coil[mask][order], torque[mask][order])

    return float(np.max(branch(rate < 0) - branch(rate > 0)))


def _hysteresis_targets(params: PlantParams) -> list[Target]:
    targets = []
    low, high = LOOP_RANGE_NM
    for gear in (1, 2):
        widths = [loop_width_nm(params, gear, f) for f in LOOP_FREQUENCIES_HZ]
        at_1hz = widths[LOOP_FREQUENCIES_HZ.index(1.0)]
        targets.append(Target(f'gear {gear} loop width at 1 Hz over {low:g}-{high:g} N*m, N*m',
                              at_1hz, f'>= {LOOP_MIN_NM:g}', at_1hz >= LOOP_MIN_NM))
        growth = float(np.min(np.diff(widths)))
        shown = ', '.join(f'{f:g} Hz {w:.2f}' for f, w in zip(LOOP_FREQUENCIES_HZ, widths,
                                                              strict=True))
        targets.append(Target(f'gear {gear} loop widening per frequency step, N*m', growth,
                              '> 0', growth > 0, shown))
    return targets


def measure(params: PlantParams | None = None, programs_path=None,
            specs_path=None) -> CalibrationReport:
    """Measure every calibration target of params (default: the paper_bench profile)."""
    params = params or PlantParams()
    programs = load_programs(programs_path or find_data('config/data/excitation.yaml'),
                             params.sample_time_s)
    specs = load_specs(specs_path or find_data('config/data/model_specs.yaml'))
    report = CalibrationReport()
    report.targets += _idle_targets(params, programs)
    report.targets += _reach_targets(params)
    report.targets += _prediction_targets(params, programs, specs)
    report.targets += _hysteresis_targets(params)
    return report
