"""DMDc fit time and peak memory against N, for our SVD path, our streaming path and PyDMD.

Each (method, N) runs in its own process so peak memory (ru_maxrss above the process's
baseline after imports) belongs to that fit alone. The streaming path is fed chunks as a
bag reader would feed it; the SVD path and PyDMD need the whole matrices. Also reports the
held-out free-run fit of each model structure on the hysteretic test system.

    .venv/bin/python bench/bench_dmdc.py [--sizes 1e4,1e5,1e6,1e7] [--out out/bench/dmdc.json]
"""

import argparse
import json
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

REPO = Path(__file__).resolve().parents[1]
CHUNK = 250_000
N_STATES, N_INPUTS = 1, 4  # the paper's structure: T; I, dI/dt, d2I/dt2, bias


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def chunks(n_samples, seed=0):
    """(X, X', U) chunks of a first-order torque response to three random inputs + bias."""
    rng = np.random.default_rng(seed)
    zi = np.zeros(1)
    gains = np.array([3.0, 0.05, 1e-4])
    for lo in range(0, n_samples, CHUNK):
        m = min(CHUNK, n_samples - lo)
        u = np.vstack([rng.standard_normal((3, m + 1)) * [[1.0], [10.0], [100.0]],
                       np.ones((1, m + 1))])
        drive = gains @ u[:3] + 0.5
        torque, zi = lfilter([1.0], [1.0, -0.97], drive, zi=zi)
        torque = torque + 0.01 * rng.standard_normal(m + 1)
        yield torque[None, :-1], torque[None, 1:], u[:, :-1]
        zi = zi  # carried into the next chunk


def whole(n_samples):
    parts = list(chunks(n_samples))
    return tuple(np.hstack([p[i] for p in parts]) for i in range(3))


def run_one(method: str, n_samples: int) -> dict:
    from mrfdct_ros.ident import GramAccumulator, exact_dmdc

    if method == 'pydmd':
        import pydmd  # imported before timing and before the memory baseline
    warnings.simplefilter('ignore')
    baseline = rss_mb()
    start = time.perf_counter()
    if method == 'streaming':
        gram = GramAccumulator(N_STATES, N_INPUTS)
        for x, xp, u in chunks(n_samples):
            gram.add(x, xp, u)
        data_done = time.perf_counter()
        result = gram.solve()
        a, b = result.a, result.b
    else:
        x, xp, u = whole(n_samples)
        data_done = time.perf_counter()
        if method == 'svd':
            result = exact_dmdc(x, xp, u)
            a, b = result.a, result.b
        else:
            snapshots = np.hstack([x, xp[:, -1:]])
            dmdc = pydmd.DMDc(svd_rank=-1, svd_rank_omega=-1).fit(snapshots, u)
            a = (dmdc.basis @ dmdc.operator.as_numpy_array @ dmdc.basis.T).real
            b = dmdc.B.real
    end = time.perf_counter()
    return {'method': method, 'n_samples': n_samples, 'total_s': end - start,
            'data_s': data_done - start,
            # streaming interleaves data and fit; report its whole time as fit time
            'fit_s': (end - start) if method == 'streaming' else end - data_done,
            'peak_mb_above_baseline': rss_mb() - baseline,
            'a': np.asarray(a).ravel().tolist(), 'b': np.asarray(b).ravel().tolist()}


def structure_fits() -> list[dict]:
    sys.path.insert(0, str(REPO / 'test'))
    from helpers import hysteretic_system as hs

    from mrfdct_ros.ident import ModelSpec, fit_model, inverse_spec

    held_out = [(0.5, 1.5, 0.2), (1.0, 1.2, 0.5), (2.0, 1.0, 0.3), (3.0, 1.6, 0.1)]
    train = [hs.segment('excitation', hs.excitation_current(), noise_nm=0.1)]
    validate = [hs.segment(f'sine_{f}hz', hs.sine_current(f, a, b), held_out=True,
                           noise_nm=0.1, seed=i) for i, (f, a, b) in enumerate(held_out)]
    base = dict(name='g1', states=['torque_nm'],
                inputs=[{'channel': 'current_a', 'derivatives': [0, 1, 2]}],
                local_bank={'schedule_channel': 'current_a', 'edges': [0.6, 1.2]})
    rows = []
    for structure in ('dmdc', 'lifted', 'local_bank'):
        for bias in (False, True):
            for direction in ('forward', 'inverse'):
                spec = ModelSpec(**base, structure=structure, bias=bias,
                                 state_delays=2 if direction == 'inverse' else 0)
                if direction == 'inverse':
                    spec = inverse_spec(spec)
                try:
                    model = fit_model(spec, train, validate)
                    fits = [f['fit_percent'] for f in model.fits if f['held_out']]
                    rows.append({'structure': structure, 'bias': bias, 'direction': direction,
                                 'held_out_fit_percent': fits, 'mean': float(np.mean(fits)),
                                 'spectral_radius': model.spectral_radius})
                except Exception as exc:  # noqa: BLE001  (a refused model is a result too)
                    rows.append({'structure': structure, 'bias': bias, 'direction': direction,
                                 'refused': str(exc)})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', default='1e4,1e5,1e6,1e7')
    parser.add_argument('--methods', default='svd,streaming,pydmd')
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'dmdc.json'))
    parser.add_argument('--one', nargs=2, metavar=('METHOD', 'N'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one[0], int(float(args.one[1])))))
        return 0
    rows = []
    print(f'{"method":>10} {"N":>10} {"fit s":>9} {"total s":>9} {"peak MB":>9}  max|A-A_svd|')
    for n in (int(float(s)) for s in args.sizes.split(',')):
        reference = None
        for method in args.methods.split(','):
            out = subprocess.run([sys.executable, __file__, '--one', method, str(n)],
                                 capture_output=True, text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            reference = reference or row['a']
            row['max_abs_a_diff_vs_first'] = float(np.max(np.abs(
                np.array(row['a']) - np.array(reference))))
            rows.append(row)
            print(f'{method:>10} {n:>10} {row["fit_s"]:9.3f} {row["total_s"]:9.3f} '
                  f'{row["peak_mb_above_baseline"]:9.1f}  {row["max_abs_a_diff_vs_first"]:.2e}')
    by = {(r['method'], r['n_samples']): r for r in rows}
    for n in sorted({r['n_samples'] for r in rows}):
        if ('pydmd', n) in by and ('streaming', n) in by:
            speedup = by[('pydmd', n)]['total_s'] / by[('streaming', n)]['total_s']
            print(f'N={n}: streaming is {speedup:.1f}x faster than PyDMD (data + fit)')
    fits = structure_fits()
    print('\nheld-out free-run fit % on the hysteretic test system (4 sines):')
    for row in fits:
        label = f'{row["direction"]:>8} {row["structure"]:>10} bias={row["bias"]!s:5}'
        if 'refused' in row:
            print(f'{label} refused: {row["refused"][:80]}')
        else:
            values = ' '.join(f'{v:5.1f}' for v in row['held_out_fit_percent'])
            print(f'{label} mean {row["mean"]:5.1f}  [{values}]  rho {row["spectral_radius"]:.4f}')
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({'fits_vs_n': rows, 'structures': fits}, indent=1))
    print(f'\nwrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
