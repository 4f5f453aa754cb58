"""mrfdct-identify: identify a DMDc model from rosbag2 bags, offline, without ROS.

    mrfdct-identify TRAIN_BAG... --spec gear1_inverse_best [--hold-out BAG...] -o model.yaml

Channels of the spec are read from the bags by field path. The defaults take the bench's
calibrated measurement topic (/bench/measurement, BenchMeasurement), or the topic the spec's
`fields` names (the shift specs read the torque shares from /bench/torque_reference);
--field CHANNEL=PATH maps a channel to any numeric field of any topic
(e.g. output_torque_nm=/wrench:wrench.torque.z).
Prints the model, its free-run metrics per segment and the spectral radius; writes the model
YAML atomically and, with --plot, a PNG of measured against free-run simulated output.
Each bag is read once; the resampled data go to a temporary folder (--work-dir) and are
fitted and evaluated from there a block at a time, so memory stays flat for any bag length.
Slow topics: --dt sets the sample time (the spec's dt_s otherwise); --dt auto takes the
slowest channel's median sample spacing in the first training bag.

Exit codes: 0 success; 1 the data or a file refused (bag, topic, field, spec, model), with one
line naming it; 2 bad usage (an unknown option or channel, a malformed value, a missing
--work-dir), with one line. Nothing is written on a refusal.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np

from mrfdct_ros.bags.reader import (
    CHUNK_MESSAGES,
    BagError,
    BagSalvageWarning,
    sample_spacing,
    segments_from_bags,
)
from mrfdct_ros.ident import IdentificationError, fit_model
from mrfdct_ros.ident import features as feat
from mrfdct_ros.ident.spec import DEFAULT_TOPIC, load_specs
from mrfdct_ros.ident.store import SegmentStore
from mrfdct_ros.paths import find_data

__all__ = ['main']

DEFAULT_FIELDS = ('clutch1_current_a', 'clutch2_current_a', 'output_torque_nm',
                  'input_speed_rad_s', 'output_speed_rad_s')


class UsageError(Exception):
    """Bad usage: exit code 2, one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f'{message} (see --help)')


def _sample_time(text: str) -> float | str:
    if text == 'auto':
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds or 'auto'") \
            from None
    if not value > 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'{text} s must be positive and finite')
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog='mrfdct-identify', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split('\n\n', 2)[2])
    parser.add_argument('bags', nargs='+', type=Path, help='training bags (dirs or .mcap)')
    parser.add_argument('--spec', required=True,
                        help='spec name in --spec-file (e.g. gear1_forward_best)')
    parser.add_argument('--spec-file', type=Path, default=None,
                        help='YAML of named specs (default: the installed '
                             'config/data/model_specs.yaml)')
    parser.add_argument('--hold-out', nargs='*', type=Path, default=[], metavar='BAG',
                        help='bags used only for validation')
    parser.add_argument('--field', action='append', default=[], metavar='CHANNEL=/TOPIC:PATH',
                        help="map a channel to a field path (default: the spec's fields, else "
                             f'{DEFAULT_TOPIC}:CHANNEL)')
    parser.add_argument('--time-source', choices=('header', 'log'), default='header',
                        help='time samples by header stamp (default) or by bag log time')
    parser.add_argument('-o', '--output', type=Path, required=True, help='model YAML to write')
    parser.add_argument('--plot', type=Path, default=None, help='PNG of the free-run fit')
    parser.add_argument('--no-progress', action='store_true',
                        help='no progress bar (it is drawn on a terminal for long bags)')
    parser.add_argument('--work-dir', type=Path, default=None,
                        help='folder for the resampled data while identifying, 8 bytes per '
                             'sample and channel, removed afterwards (default: system temp)')
    parser.add_argument('--dt', type=_sample_time, default=None, metavar='SECONDS|auto',
                        help="sample time of the identification grid (default: the spec's "
                             "dt_s); 'auto': the slowest channel's median sample spacing")
    parser.add_argument('--min-fit', type=float, default=None,
                        help='refuse the model if a held-out free-run fit %% is below this')
    return parser


def _fields(spec, overrides: list[str]) -> dict[str, str]:
    fields = spec.field_paths()
    channels = list(fields)
    for item in overrides:
        channel, sep, path = item.partition('=')
        if not sep or channel not in fields:
            raise UsageError(f'--field {item}: expected CHANNEL=/topic:field with CHANNEL one '
                             f"of the spec's channels {', '.join(channels)}")
        fields[channel] = path
    return fields


def _table(model) -> str:
    lines = [f'model {model.model_id}: {model.spec.structure}, {model.spec.direction}, '
             f'gear {model.spec.gear}, dt {model.dt_s} s, spectral radius '
             f'{model.spectral_radius:.6f}',
             f'  states  {model.state_names}', f'  inputs  {model.input_names}', '',
             f'  {"segment":<28} {"held out":>8} {"samples":>8} {"fit %":>7} {"RMSE":>9} '
             f'{"max err":>9} {"VAF %":>7} {"1-step %":>8}']
    for f in model.fits:
        lines.append(f"  {f['segment']:<28} {str(f['held_out']):>8} {f['samples']:>8} "
                     f"{f['fit_percent']:7.2f} {f['rmse']:9.4f} {f['max_abs_error']:9.4f} "
                     f"{f['vaf_percent']:7.2f} {f['one_step_fit_percent']:8.2f}")
        per_state = f.get('output_fit_percent', [])
        if len(per_state) > 1:
            lines.append('    fit % per state: ' + ', '.join(
                f'{name} {fit:.2f}' for name, fit in zip(model.output_names, per_state,
                                                          strict=True)))
    lines.extend(f'  local bank: {note}' for note in model.bank_notes)
    return '\n'.join(lines)


PLOT_POINTS = 20_000  # per segment: a long segment is plotted at every k-th sample


def _trace(model, segment):
    """(t, y, y_hat) of the first output's free run, thinned to at most PLOT_POINTS."""
    step = max(1, -(-len(segment) // PLOT_POINTS))
    ys, y_hats, done = [], [], 0
    for y, y_hat in model.free_run_blocks(segment):
        keep = np.arange((-done) % step, y.shape[1], step)
        ys.append(y[0, keep])
        y_hats.append(y_hat[0, keep])
        done += y.shape[1]
    y, y_hat = np.concatenate(ys), np.concatenate(y_hats)
    start = segment.t0_s + (feat.lags(model.spec) + feat.feature_offset(
        model.spec, segment.dt_s)) * segment.dt_s
    return start + np.arange(len(y)) * step * segment.dt_s, y, y_hat


def _plot(model, segments, path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(segments), 1, figsize=(10, 2.6 * len(segments)), squeeze=False)
    for ax, segment in zip(axes[:, 0], segments, strict=True):
        t, y, y_hat = _trace(model, segment)
        ax.plot(t, y, label='measured', lw=0.8)
        ax.plot(t, y_hat, label='free-run model', lw=0.8)
        ax.set_title(segment.name + (' (held out)' if segment.held_out else ''), fontsize=9)
        ax.set_ylabel(model.output_names[0])
    axes[-1, 0].set_xlabel('time, s')
    axes[0, 0].legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    temporary = path.with_name(f'.{path.name}.tmp.png')
    fig.savefig(temporary, dpi=110)
    plt.close(fig)
    temporary.replace(path)


class ProgressBar:
    """progress(read, total) of the bag reader as a bar on a terminal (nothing otherwise).

    Drawn only for bags of more than one read chunk, so short runs stay quiet.
    """

    def __init__(self, stream, width: int = 30):
        """Draw on stream (a terminal) with a bar of width characters."""
        self.stream, self.width = stream, width
        self.enabled = getattr(stream, 'isatty', lambda: False)()

    def __call__(self, read: int, total: int) -> None:
        """Redraw after read of total messages."""
        if not self.enabled or total <= CHUNK_MESSAGES:
            return
        fraction = min(read / total, 1.0)
        bar = '#' * int(fraction * self.width)
        self.stream.write(f'\rreading bag [{bar:<{self.width}}] {fraction * 100:5.1f} %  '
                          f'{read:,} / {total:,} messages')
        if read >= total:
            self.stream.write('\n')
        self.stream.flush()


def run(args) -> int:
    """Identify, print, write; raises IdentificationError or BagError on refusal."""
    spec_file = args.spec_file or find_data('config/data/model_specs.yaml')
    specs = load_specs(spec_file)
    if args.spec not in specs:
        raise IdentificationError(f'{spec_file}: no spec {args.spec!r}; known: {sorted(specs)}')
    spec = specs[args.spec]
    fields = _fields(spec, args.field)
    if args.work_dir is not None and not args.work_dir.is_dir():
        raise UsageError(f'--work-dir {args.work_dir} ' + (
            'is not a folder' if args.work_dir.exists() else 'does not exist'))
    if args.dt == 'auto':
        spacing = sample_spacing(args.bags[0], fields, args.time_source)
        args.dt = round(max(spacing.values()), 9)
        print(f'sample time {args.dt:g} s (--dt auto: the slowest channel of {args.bags[0]}, '
              + ', '.join(f'{c} {step:.4g} s' for c, step in spacing.items()) + ')')
    if args.dt is not None:
        spec = dataclasses.replace(spec, dt_s=args.dt)
    progress = None if args.no_progress else ProgressBar(sys.stderr)
    with SegmentStore(args.work_dir) as store:
        return _identify(args, spec, fields, progress, store)


def _identify(args, spec, fields, progress, store) -> int:
    """Resample the bags into the store (flat memory), fit, print, write."""
    train = segments_from_bags(args.bags, fields, spec.dt_s, args.time_source,
                               spec.max_gap_factor, progress=progress, store=store)
    held_out = segments_from_bags(args.hold_out, fields, spec.dt_s, args.time_source,
                                  spec.max_gap_factor, progress=progress, store=store) \
        if args.hold_out else []
    for segment in held_out:
        segment.held_out = True
    provenance = {'source_bags': [str(b) for b in args.bags + args.hold_out],
                  'source_topics': [f'{c}={p}' for c, p in fields.items()],
                  'window_start_s': min(s.t0_s for s in train),
                  'window_end_s': max(s.t0_s + len(s) * s.dt_s for s in train),
                  'tool': 'mrfdct-identify'}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # conditioning warnings are kept in the provenance
        model = fit_model(spec, train, held_out, provenance=provenance,
                          model_id=args.output.stem)
    print(_table(model))
    for note in model.provenance.get('dropped_segments', []):
        print(f'  dropped: {note}')
    for warning in model.provenance.get('warnings', []):
        print(f'  warning: {warning}')
    if args.min_fit is not None:
        low = [f for f in model.fits if f['held_out'] and f['fit_percent'] < args.min_fit]
        if low:
            raise IdentificationError(
                f"held-out fit {low[0]['fit_percent']:.2f} % on {low[0]['segment']} is below "
                f'--min-fit {args.min_fit} %; no model written')
    model.save(args.output)
    print(f'wrote {args.output}')
    if args.plot:
        _plot(model, train + held_out, args.plot)
        print(f'wrote {args.plot}')
    return 0


def main(argv=None) -> int:
    """Entry point of mrfdct-identify."""
    try:
        args = _parser().parse_args(argv)
        with warnings.catch_warnings():
            # a bag read from its intact records only: one line saying what was lost
            warnings.showwarning = _show_salvage_warning
            warnings.simplefilter('always', BagSalvageWarning)
            return run(args)
    except UsageError as exc:
        print(f'mrfdct-identify: error: {exc}', file=sys.stderr)
        return 2
    except (IdentificationError, BagError, FileNotFoundError) as exc:
        print(f'mrfdct-identify: error: {exc}', file=sys.stderr)
        return 1


def _show_salvage_warning(message, category, *_args, **_kwargs) -> None:
    print(f'mrfdct-identify: warning: {message}', file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
