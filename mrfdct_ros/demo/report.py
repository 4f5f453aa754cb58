"""The demo's report: results.json, report.md with the tables, and the PNG plots."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mrfdct_ros.bags.reader import segments_from_bags  # noqa: E402
from mrfdct_ros.demo.study import HELD_OUT_HZ, hz_label  # noqa: E402
from mrfdct_ros.ident.model import LinearModel  # noqa: E402
from mrfdct_ros.paths import write_text_atomic  # noqa: E402

__all__ = ['repeatable_figures', 'rmse_table', 'write_report']

_MODE_TITLES = {'feedforward_pid': 'FF + PID', 'pid': 'PID only', 'feedforward': 'FF only'}


def repeatable_figures(results: dict) -> dict:
    """Every figure of results.json that two lockstep runs must repeat to the bit.

    Not in it: wall times, paths, model ids (random), and the message counts of bags that
    also record gear_state (published on change and on the wall clock).
    """
    figures = {}
    for name, row in results.get('experiments', {}).items():
        figures[f'experiments.{name}.messages'] = row['messages']
    for spec, row in results.get('identification', {}).items():
        if 'refused' in row:
            figures[f'identification.{spec}.refused'] = row['refused']
            continue
        figures[f'identification.{spec}.spectral_radius'] = row['spectral_radius']
        figures[f'identification.{spec}.coefficients_sha256'] = row.get('coefficients_sha256')
        for segment, fit in row['fits'].items():
            for key in ('fit_percent', 'rmse', 'samples'):
                figures[f'identification.{spec}.{segment}.{key}'] = fit[key]
    for name, row in results.get('tracking', {}).items():
        for mode, rmse in row['rmse_nm'].items():
            figures[f'tracking.{name}.{mode}'] = rmse
    for k, shift in enumerate(results.get('upshifts', {}).get('shifts', [])):
        for key, value in shift.items():
            figures[f'upshifts.{k}.{key}'] = value
    if 'upshifts' in results:
        figures['upshifts.driver_tie_up_samples'] = results['upshifts']['driver_tie_up_samples']
    return figures


def rmse_table(tracking: dict) -> str:
    """The tracking RMSE table (markdown), each group beside the paper's RMSE."""
    lines = ['| group | FF + PID | PID only | FF only | paper (FF + PID) | FF + PID / paper |',
             '|---|---:|---:|---:|---:|---:|']
    for name, row in tracking.items():
        r = row['rmse_nm']
        paper = row.get('paper_rmse_nm')
        against = (f"{paper:.3f} | {r['feedforward_pid'] / paper:.2f}" if paper else '- | -')
        lines.append(f"| {name} | {r['feedforward_pid']:.3f} | {r['pid']:.3f} | "
                     f"{r['feedforward']:.3f} | {against} |")
    return '\n'.join(lines)


def _identification_table(identification: dict) -> str:
    lines = ['| model | structure | spectral radius | held-out fit per test, % | mean, % |',
             '|---|---|---:|---|---:|']
    for spec, row in identification.items():
        if 'refused' in row:
            lines.append(f"| {spec} | refused | - | {row['refused']} | - |")
            continue
        held = ', '.join(f"{name.split('_sine_')[-1]} {v['fit_percent']:.1f}"
                         for name, v in row['fits'].items() if v['held_out'])
        lines.append(f"| {spec} | {row['structure']} | {row['spectral_radius']:.4f} | {held} | "
                     f"{row['mean_held_out_fit_percent']:.1f} |")
    return '\n'.join(lines)


def _upshift_table(upshifts: dict) -> str:
    lines = ['| group | torque, N*m | shift | time, s | dip, N*m | overshoot, N*m | '
             'rate RMS, N*m/s | slip energy, J | hole / tie-up violations |',
             '|---:|---:|---|---:|---:|---:|---:|---:|---|']
    for s in upshifts['shifts']:
        lines.append(f"| {s['group']} | {s['torque_nm']:.0f} | {s['kind']} | "
                     f"{s['shift_time_s']:.3f} | {s['torque_dip_nm']:.2f} | "
                     f"{s['torque_overshoot_nm']:.2f} | {s['torque_rate_rms_nm_s']:.1f} | "
                     f"{s['slip_energy_j']:.1f} | {s['torque_hole_violations']} / "
                     f"{s['tie_up_violations']} |")
    return '\n'.join(lines)


def _fit_plot(path: Path, gear: int, identification: dict, bags: list[Path]) -> None:
    """Held-out sines: measured output against each model's free-run simulation."""
    models = {spec: LinearModel.load(entry['model_path']) for spec, entry in
              identification.items() if entry['gear'] == gear and 'refused' not in entry}
    # each bag read once, with every channel any of the models needs (they share one topic)
    channels = sorted({c for m in models.values()
                       for c in (*m.spec.states, *(i.channel for i in m.spec.inputs))})
    sample_times = {m.spec.dt_s for m in models.values()}
    if len(sample_times) > 1:
        raise ValueError(f'gear {gear} models of different sample times: {sorted(sample_times)}')
    fields = {c: f'/bench/measurement:{c}' for c in channels}
    segments = {bag: segments_from_bags([bag], fields, min(sample_times))[0]
                for bag in bags} if models else {}
    fig, axes = plt.subplots(2, len(bags), figsize=(4 * len(bags), 6), squeeze=False)
    for row, direction in enumerate(('forward', 'inverse')):
        entries = {k: identification[k] for k in models
                   if identification[k]['direction'] == direction}
        for col, bag in enumerate(bags):
            ax = axes[row, col]
            measured_drawn = False
            for spec, entry in entries.items():
                segment = segments[bag]
                y, y_hat = models[spec].free_run(segment)
                t = np.arange(y.shape[1]) * models[spec].spec.dt_s
                if not measured_drawn:
                    ax.plot(t, y[0], 'k', lw=1.2, label='measured')
                    measured_drawn = True
                ax.plot(t, y_hat[0], lw=0.9, label=f"{spec.split('_', 1)[1]} "
                        f"({entry['fits'].get(segment.name, {}).get('fit_percent', 0):.0f} %)")
            ax.set_title(f'{bag.name} ({direction})', fontsize=9)
            ax.set_xlabel('t, s')
            ax.set_ylabel('torque, N*m' if direction == 'forward' else 'current, A')
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _tracking_plot(path: Path, names: list[str], traces: dict) -> None:
    """Per group: reference and measured torque, and the error, for each controller."""
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.2 * len(names)), squeeze=False)
    for row, name in enumerate(names):
        for mode, title in _MODE_TITLES.items():
            w = traces[(name, mode)]
            t = (w['index'] - w['index'][0]) * 0.001
            if mode == 'feedforward_pid':
                axes[row, 0].plot(t, w['reference_nm'], 'k', lw=1.2, label='reference')
            axes[row, 0].plot(t, w['torque_nm'], lw=0.8, label=title)
            axes[row, 1].plot(t, w['reference_nm'] - w['torque_nm'], lw=0.8, label=title)
        axes[row, 0].set_title(name, fontsize=9)
        axes[row, 0].set_ylabel('torque, N*m')
        axes[row, 1].set_ylabel('error, N*m')
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel('t, s')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _upshift_plot(path: Path, window: dict) -> None:
    t = (window['index'] - window['index'][0]) * 0.001
    fig, axes = plt.subplots(3, 1, figsize=(11, 7), sharex=True)
    axes[0].plot(t, window['reference_nm'], 'k', lw=1.2, label='reference')
    axes[0].plot(t, window['torque_nm'], lw=0.8, label='measured')
    axes[0].set_ylabel('output torque, N*m')
    axes[0].legend(fontsize=8)
    axes[1].plot(t, window['clutch1_current_a'], label='clutch 1')
    axes[1].plot(t, window['clutch2_current_a'], label='clutch 2')
    axes[1].set_ylabel('current, A')
    axes[1].legend(fontsize=8)
    axes[2].step(t, window['gear'], where='post')
    axes[2].set_ylabel('gear (reference)')
    axes[2].set_xlabel('t, s')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_report(study) -> Path:
    """results.json, the PNGs and report.md under study.out; returns report.md's path."""
    out, results = study.out, study.results
    plots = {}
    for gear in (1, 2):
        if 'identification' in results:
            bags = [study.bags / f'gear{gear}_sine_{hz_label(hz)}' for hz in HELD_OUT_HZ[gear]]
            plots[f'fit_gear{gear}'] = out / f'fit_gear{gear}.png'
            _fit_plot(plots[f'fit_gear{gear}'], gear, results['identification'], bags)
        if 'tracking' in results:
            names = [n for n, row in results['tracking'].items() if row['gear'] == gear]
            plots[f'tracking_gear{gear}'] = out / f'tracking_gear{gear}.png'
            _tracking_plot(plots[f'tracking_gear{gear}'], names, study.traces)
    if 'upshift_series' in study.traces:
        plots['upshift_series'] = out / 'upshift_series.png'
        _upshift_plot(plots['upshift_series'], study.traces['upshift_series'])
    results['plots'] = {k: str(v) for k, v in plots.items()}
    write_text_atomic(out / 'results.json', json.dumps(results, indent=2, sort_keys=True))

    meta = results['run']
    text = [f"# mrfdct_ros demo report\n\nSimulated bench over DDS, plant profile "
            f"`{meta.get('plant_profile', 'paper_bench')}` (docs/plant_calibration.md), "
            f"{meta['clock_mode']} clock, "
            f"{'quick' if meta['quick'] else 'full'} plan, {meta['seconds']:.0f} s wall. "
            'Every figure is also in results.json; the bags are under bags/ '
            '(MCAP, rosbag2 layout).\n',
            '## 1. Identification experiments\n',
            '| experiment | duration, s | messages | bag |', '|---|---:|---:|---|']
    for name, row in results.get('experiments', {}).items():
        text.append(f"| {name} | {row['duration_s']:.1f} | {row['messages']} | "
                    f"bags/{Path(row['bag']).name} |")
    if 'identification' in results:
        text += ['\n## 2. Identification (DMDc), free-run fit on the held-out sines\n',
                 "Trained on each gear's excitation bag; `*_paper` is the paper's structure "
                 '(first-order, current and its two derivatives in, no bias), `*_best` the '
                 'richer structure of config/data/model_specs.yaml, `*_local` one inverse model '
                 'per torque group.\n', _identification_table(results['identification']),
                 '\n![gear 1 fits](fit_gear1.png)\n![gear 2 fits](fit_gear2.png)\n']
    if 'tracking' in results:
        text += ['## 3. Sine tracking, RMSE in N*m\n',
                 "The paper's ten groups (config/data/scenarios.yaml), scored after the settling "
                 'hold; feedforward from the identified `*_inverse_best` models.\n',
                 rmse_table(results['tracking']),
                 '\n![gear 1 tracking](tracking_gear1.png)\n'
                 '![gear 2 tracking](tracking_gear2.png)\n']
    if 'upshifts' in results:
        up = results['upshifts']
        text += ['## 4. Upshift series (local inverse models per torque group)\n',
                 _upshift_table(up),
                 f"\nDriver tie-up faults during the series: {up['driver_tie_up_samples']} "
                 'samples.\n', '![upshift series](upshift_series.png)\n']
    write_text_atomic(out / 'report.md', '\n'.join(text))
    return out / 'report.md'
