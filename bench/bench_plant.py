"""Bench simulation speed: per-step (what the plant node calls) and batch, against real time.

.venv/bin/python bench/bench_plant.py [--out out/bench/plant.json]
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mrfdct_ros.plant import BenchPlant

REPO = Path(__file__).resolve().parents[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'plant.json'))
    args = parser.parse_args(argv)
    plant = BenchPlant(seed=0)
    start = time.perf_counter()
    plant.step([0.0, 0.0])
    first_s = time.perf_counter() - start  # loading the compiled kernels
    rng = np.random.default_rng(0)
    commands = np.repeat(rng.uniform(0, 2, (1000, 2)), 100, axis=0)
    dt = plant.params.sample_time_s
    results = {'first_step_s': first_s}
    n_step = 20_000
    start = time.perf_counter()
    for command in commands[:n_step]:
        plant.step(command)
    per_step = (time.perf_counter() - start) / n_step
    results['step_us'] = per_step * 1e6
    results['step_realtime_factor'] = dt / per_step
    for n in (100_000, 1_000_000):
        plant.reset()
        batch = np.resize(commands, (n, 2))
        start = time.perf_counter()
        plant.simulate(batch)
        per = (time.perf_counter() - start) / n
        results[f'batch_{n}_us_per_step'] = per * 1e6
        results[f'batch_{n}_realtime_factor'] = dt / per
    print(f'first step (kernel load): {first_s * 1e3:.1f} ms')
    print(f'step():    {results["step_us"]:.2f} us/step = {results["step_realtime_factor"]:.0f}x '
          'real time at 1 kHz (target >= 20x)')
    for n in (100_000, 1_000_000):
        print(f'simulate({n}): {results[f"batch_{n}_us_per_step"]:.3f} us/step = '
              f'{results[f"batch_{n}_realtime_factor"]:.0f}x real time')
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
