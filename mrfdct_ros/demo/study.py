"""The paper's study on the simulated bench over DDS, phase by phase.

Experiments, identification, tracking, upshifts; run by `mrfdct-demo`, reported by
demo/report.py.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from mrfdct_interfaces.msg import BenchMeasurement

from mrfdct_ros.control.scheduler import load_scenarios
from mrfdct_ros.demo.client import BenchClient, DemoError
from mrfdct_ros.demo.setups import NodeLaunch, sim_setup
from mrfdct_ros.ident.model import LinearModel
from mrfdct_ros.paths import find_data

__all__ = ['HELD_OUT_HZ', 'MODES', 'Plan', 'Study', 'hz_label']

MODES = ('feedforward_pid', 'pid', 'feedforward')
HELD_OUT_HZ = {1: (0.5, 1.0, 2.0), 2: (1.0, 1.5, 2.0, 2.5)}  # the paper's test frequencies
IDENTIFIED = ('forward_paper', 'forward_best', 'inverse_paper', 'inverse_best')
CAPTURED = ['/bench/measurement', '/bench/current_command']
CONTROL_CAPTURED = ['/bench/measurement', '/bench/torque_reference', '/bench/gear_state']
DT_S = 0.001
# lockstep: the plant starts held here, and is held between runs from then on
# (BenchClient.hold_at), so every run of the study starts on a planned sample index
START_HOLD_INDEX = 500


@dataclass
class Plan:
    """How long each experiment runs; quick() is the shortened version for tests."""

    excitation_s: float = 15.0
    sine_cycles: float = 2.0        # held-out sines: this many periods, at least sine_min_s
    sine_min_s: float = 2.0
    sine_lead_in_s: float = 0.5     # held at the sine's start value first
    group_s: float | None = None    # tracking: None keeps the paper's 4 s per group
    settle_s: float = 1.0
    upshift_hold_s: float = 1.0
    clock_mode: str = 'lockstep'
    quick: bool = False
    plant_profile: str = 'paper_bench'   # mrfdct_ros.plant.profiles

    @classmethod
    def quick_plan(cls, clock_mode: str = 'lockstep', plant_profile: str = 'paper_bench') -> Plan:
        """Shortened experiments: the same steps, a fraction of the samples."""
        return cls(excitation_s=6.0, sine_cycles=1.5, sine_min_s=1.0, sine_lead_in_s=0.3,
                   group_s=0.4, settle_s=0.15, upshift_hold_s=0.3, clock_mode=clock_mode,
                   quick=True, plant_profile=plant_profile)


def hz_label(hz: float) -> str:
    """0.5 -> '0p5hz' (for experiment names)."""
    return f'{hz:g}'.replace('.', 'p') + 'hz'


@dataclass
class Study:
    """One run of the study; results fill in as the phases go."""

    out: Path
    plan: Plan = field(default_factory=Plan)
    log: Callable[[str], None] | None = None  # where progress lines go (default: stdout)
    results: dict = field(default_factory=dict)
    traces: dict = field(default_factory=dict)

    def __post_init__(self):
        self.out = Path(self.out)
        self.bags = self.out / 'bags'
        self.models = self.out / 'models'
        self.config = self.out / 'config'
        self._t0 = time.monotonic()
        self._controller_on = False
        self.log = self.log or (lambda line: print(line, flush=True))

    # --- progress ------------------------------------------------------------------------

    def say(self, line: str) -> None:
        """One progress line, with the elapsed wall time."""
        self.log(f'[{time.monotonic() - self._t0:6.1f} s] {line}')

    def _progress(self, label: str):
        """A progress callback drawing a bar on a terminal, or nothing in a log."""
        if not sys.stdout.isatty():
            return None

        def draw(fraction):
            bar = '#' * int(fraction * 30)
            sys.stdout.write(f'\r    {label:<28} [{bar:<30}] {fraction * 100:3.0f} %')
            if fraction >= 1.0:
                sys.stdout.write('\n')
            sys.stdout.flush()
        return draw

    # --- set-up --------------------------------------------------------------------------

    def prepare(self) -> None:
        """Fresh output folders and the experiment files this plan needs."""
        for folder in (self.bags, self.models, self.config, self.out / 'logs'):
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
        for stale in self.out.glob('*.png'):
            stale.unlink()
        programs = {}
        for gear in (1, 2):
            programs[f'gear{gear}_excitation'] = {
                'type': 'random_chirp', 'clutch': gear, 'seed': gear,
                'duration_s': self.plan.excitation_s}
            for hz in HELD_OUT_HZ[gear]:
                programs[f'gear{gear}_sine_{hz_label(hz)}'] = {  # duration without lead-in
                    'type': 'sine', 'clutch': gear, 'frequency_hz': hz, 'amplitude_a': 0.6,
                    'bias_a': 0.9, 'lead_in_s': self.plan.sine_lead_in_s,
                    'duration_s': max(self.plan.sine_cycles / hz, self.plan.sine_min_s)}
        (self.config / 'excitation.yaml').write_text(yaml.safe_dump({'programs': programs}))
        self.programs = programs
        source = yaml.safe_load(find_data('config/data/scenarios.yaml').read_text())
        scenarios = {}
        for name, entry in source['scenarios'].items():
            if name.startswith(('gear1_group', 'gear2_group')):
                scenarios[name] = dict(entry, **(
                    {'duration_s': self.plan.group_s} if self.plan.group_s else {}))
        scenarios['upshift_series'] = dict(source['scenarios']['upshift_series'],
                                           hold_s=self.plan.upshift_hold_s)
        (self.config / 'scenarios.yaml').write_text(yaml.safe_dump({
            'sine_reading': source.get('sine_reading', 'raised_cosine'),
            'settle_s': self.plan.settle_s, 'scenarios': scenarios}))
        self.scenarios = load_scenarios(self.config / 'scenarios.yaml')

    def node_setup(self) -> list[NodeLaunch]:
        """sim_setup() with the demo's files and the demo's start state."""
        # Lockstep: the wall-clock fallbacks (the controller going on without its reference,
        # the driver answering a step itself, the plant advancing with zero coils) change a
        # figure when they fire, and with the config files' 1 s, 2 s and 5 s a loaded machine's
        # stall fired one (two quick demos beside the other test sessions differed in one
        # RMSE, 1.3614 against 1.3639). Here they wait 10-20 s: a node that dies is seen by the
        # demo's own health check (every 0.1 s), not by them.
        patient = self.plan.clock_mode == 'lockstep'
        overrides = {
            'plant': {'clock_mode': self.plan.clock_mode, 'publish_truth': False,
                      'profile': self.plan.plant_profile,
                      'lockstep_hold_at_index': self.start_hold_index,
                      **({'lockstep_timeout_s': 20.0} if patient else {})},
            'driver': {'lockstep_command_timeout_s': 10.0} if patient else {},
            'shift_scheduler': {'scenario_file': str(self.config / 'scenarios.yaml')},
            # the excitation node has the currents first; the controller is enabled later
            'torque_controller': {'enabled': False, 'state_every_n': 50,
                                  **({'reference_wait_s': 10.0} if patient else {})},
            'excitation': {'enabled': True,
                           'program_file': str(self.config / 'excitation.yaml')},
            # every stable model is kept so that each structure's fit can be reported
            'dmdc_identifier': {'model_directory': str(self.models),
                                'min_fit_percent': 0.0},
        }
        return [NodeLaunch(n.executable, n.config_files,
                           dict(n.params, **overrides.get(n.executable, {})))
                for n in sim_setup()]

    @property
    def start_hold_index(self) -> int:
        """Where the plant starts held (lockstep), -1 for none (realtime)."""
        return START_HOLD_INDEX if self.plan.clock_mode == 'lockstep' else -1

    # --- phases --------------------------------------------------------------------------

    def _timeout(self, samples: int) -> float:
        # lockstep runs at ~0.4x real time on 2 cores; allow for a loaded machine
        return 60.0 + samples * DT_S * 10.0

    def experiments(self, bench: BenchClient) -> None:
        """Step 1: an excitation run per gear and the held-out sines, each to an MCAP bag."""
        self.say('1/5 identification experiments (open-loop current, recorded to MCAP)')
        recorded = {}
        for name, entry in self.programs.items():
            path = self.bags / name
            bench.start_capture(path, CAPTURED)
            duration = entry['duration_s'] + entry.get('lead_in_s', 0.0)
            bench.run('excitation/start_program', name, self._timeout(int(duration / DT_S)),
                      self._progress(name))
            written = self._stop_capture(bench)
            recorded[name] = {'bag': str(path), 'duration_s': duration, 'messages': written}
            self.say(f'    {name}: {duration:.1f} s, {written} messages -> {path}')
        self.results['experiments'] = recorded

    def identification(self, bench: BenchClient, variants=IDENTIFIED,
                       title='2/5 identification through the Identify action (DMDc)') -> None:
        """Step 2: forward and inverse models per gear from the bags, held-out sines."""
        self.say(title)
        table = self.results.setdefault('identification', {})
        for gear in (1, 2):
            train = [self.bags / f'gear{gear}_excitation']
            hold_out = [self.bags / f'gear{gear}_sine_{hz_label(hz)}'
                        for hz in HELD_OUT_HZ[gear]]
            for variant in variants:
                spec = f'gear{gear}_{variant}'
                started = time.monotonic()
                result = bench.identify(train, spec, hold_out, self.models)
                if not result.success and variant.endswith('paper'):
                    # the paper's structure may fit poorly; that is a result, not a failure
                    table[spec] = {'gear': gear, 'refused': result.message,
                                   'direction': variant.split('_')[0]}
                    self.say(f'    {spec:<24} refused: {result.message}')
                    continue
                if not result.success:
                    raise DemoError(f'identification of {spec} failed: {result.message}')
                model = result.models[0]
                fits = {f.segment: {'fit_percent': f.fit_percent, 'rmse': f.rmse,
                                    'held_out': f.held_out, 'samples': int(f.samples)}
                        for f in model.fits}
                held = [v['fit_percent'] for v in fits.values() if v['held_out']]
                table[spec] = {
                    'gear': gear, 'direction': 'forward' if 'forward' in variant else 'inverse',
                    'structure': model.structure, 'model_id': model.model_id,
                    'model_path': result.model_paths[0], 'spectral_radius': model.spectral_radius,
                    'coefficients_sha256': LinearModel.load(result.model_paths[0]).digest(),
                    'fits': fits, 'mean_held_out_fit_percent': float(np.mean(held)),
                    'seconds': time.monotonic() - started}
                self.say(f'    {spec:<24} {model.structure:<10} held-out fit '
                         + ' '.join(f'{v:5.1f}' for v in held) + ' %  '
                         f'rho {model.spectral_radius:.4f}')

    def _stop_capture(self, bench: BenchClient) -> int:
        """Close the capture; its message count. Samples it missed are said and kept."""
        written = bench.stop_capture()
        for hole in bench.capture_holes:
            self.results.setdefault('capture_holes', []).append(hole)
            self.say(f'    warning: the capture lost samples: {hole}')
        return written

    def _hand_over_to_controller(self, bench: BenchClient) -> None:
        if self._controller_on:
            return
        # the controller first: a step answered twice is harmless (the plant takes the
        # first), a step answered by nobody waits for the driver's timeout
        bench.set_parameters('torque_controller', enabled=True, mode='feedforward_pid')
        bench.set_parameters('excitation', enabled=False)
        self._controller_on = True

    def tracking(self, bench: BenchClient) -> None:
        """Step 3: the ten sine groups with feedforward + PID, PID only, feedforward only."""
        self.say('3/5 sine tracking, ten groups x three controllers (inverse models: '
                 'gear*_inverse_best)')
        self._hand_over_to_controller(bench)
        bench.start_capture(self.bags / 'tracking', CONTROL_CAPTURED)
        rows = self.results.setdefault('tracking', {})
        for gear in (1, 2):
            if gear == 2:
                bench.shift(2, 0.3)
            for name in sorted(n for n in self.scenarios if n.startswith(f'gear{gear}_group')):
                scenario = self.scenarios[name]
                row = rows[name] = {'gear': gear, 'paper_rmse_nm': scenario.paper_rmse_nm,
                                    'rmse_nm': {}}
                timeout = self._timeout(int(round(scenario.duration_s / DT_S)))
                for mode in MODES:
                    bench.set_parameters('torque_controller', mode=mode)
                    start, samples = bench.run('start_scenario', name, timeout,
                                               self._progress(f'{name} {mode}'))
                    first = start + int(round(scenario.evaluate_from_s / DT_S))
                    window = bench.window(first, start + samples)
                    if len(window['index']) < 0.95 * (start + samples - first):
                        raise DemoError(f'{name} {mode}: only {len(window["index"])} of '
                                        f'{start + samples - first} samples recorded')
                    error = window['reference_nm'] - window['torque_nm']
                    row['rmse_nm'][mode] = float(np.sqrt(np.mean(error ** 2)))
                    self.traces[(name, mode)] = window
                self.say(f'    {name}: RMSE ' + '  '.join(
                    f'{m} {row["rmse_nm"][m]:.3f}' for m in MODES)
                    + f'  (paper {scenario.paper_rmse_nm})')
        bench.shift(1, 0.3)
        bench.set_parameters('torque_controller', mode='feedforward_pid')
        self.results['tracking_bag'] = {'bag': str(self.bags / 'tracking'),
                                        'messages': self._stop_capture(bench)}

    def upshifts(self, bench: BenchClient) -> None:
        """Step 4: local inverse models per torque group, then the upshift series."""
        self.say('4/5 upshift series under torque control with local inverse models')
        self._hand_over_to_controller(bench)
        self.identification(bench, variants=('inverse_local',), title='    local inverse '
                            'models per torque group (Identify action)')
        # the controller takes the models from the models topic (the bench is held meanwhile)
        bench.spin_for(1.0)
        scenario = self.scenarios['upshift_series']
        before = len(bench.shift_results)
        bench.start_capture(self.bags / 'upshift_series', CONTROL_CAPTURED)
        start, samples = bench.run('start_scenario', 'upshift_series',
                                   self._timeout(int(round(scenario.duration_s / DT_S))),
                                   self._progress('upshift_series'))
        groups = scenario.segments[0::4]  # each group: gear 1, upshift, gear 2, downshift
        expected = 2 * len(groups)
        bench.spin_until(lambda: len(bench.shift_results) - before >= expected, 30,
                         f'{expected} shift results')
        messages = self._stop_capture(bench)
        window = bench.window(start, start + samples)
        self.traces['upshift_series'] = window
        shifts = []
        for k, result in enumerate(bench.shift_results[before:before + expected]):
            shifts.append({
                'group': k // 2 + 1, 'torque_nm': float(groups[k // 2].trajectory.sample(0)[0]),
                'kind': 'upshift' if k % 2 == 0 else 'downshift',
                'success': bool(result.success), 'final_gear': int(result.final_gear),
                'shift_time_s': result.shift_time_s, 'torque_dip_nm': result.torque_dip_nm,
                'torque_overshoot_nm': result.torque_overshoot_nm,
                'torque_rate_rms_nm_s': result.torque_rate_rms_nm_s,
                'torque_rate_peak_nm_s': result.torque_rate_peak_nm_s,
                'slip_energy_j': result.slip_energy_j,
                'torque_hole_violations': int(result.torque_hole_violations),
                'tie_up_violations': int(result.tie_up_violations)})
        tie_up_faults = int(np.count_nonzero(window['status'] & BenchMeasurement.STATUS_TIE_UP))
        self.results['upshifts'] = {'shifts': shifts, 'bag': str(self.bags / 'upshift_series'),
                                    'messages': messages,
                                    'driver_tie_up_samples': tie_up_faults}
        for s in shifts:
            self.say(f"    group {s['group']} {s['kind']:<9} at {s['torque_nm']:4.0f} N*m: dip "
                     f"{s['torque_dip_nm']:5.2f} N*m, overshoot {s['torque_overshoot_nm']:5.2f}"
                     f" N*m, slip {s['slip_energy_j']:6.1f} J, violations "
                     f"{s['torque_hole_violations'] + s['tie_up_violations']}")

    def copy_bags(self, folder: Path) -> None:
        """Replace folder's bags with the experiment and upshift bags of this run."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names = list(self.results['experiments']) + ['upshift_series']
        for name in names:
            target = folder / name
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(self.bags / name, target)
            size = sum(f.stat().st_size for f in target.iterdir())
            self.say(f'    {target}: {size / 1e6:.2f} MB')
