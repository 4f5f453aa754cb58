"""mrfdct-identify end to end on MCAP bags written from the simulated bench."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.bag_messages import measurement, slow_bag

from mrfdct_ros.bags.writer import BagWriter
from mrfdct_ros.ident import LinearModel
from mrfdct_ros.ident.excitation import excitation_current
from mrfdct_ros.plant import BenchPlant

CLI = Path(sys.prefix) / 'bin' / 'mrfdct-identify'


def bench_bag(path, current, seed):
    trace = BenchPlant(seed=seed).simulate(np.c_[current, np.zeros_like(current)])
    with BagWriter(path) as bag:
        for k in range(len(current)):
            ns = 10**9 + k * 10**6
            msg = measurement(k, ns * 1e-9, trace.measured_current_a[k, 0],
                              trace.measured_torque_nm[k], trace.measured_current_a[k, 1])
            bag.write('/bench/measurement', 'mrfdct_interfaces/msg/BenchMeasurement', ns, msg)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    bench_bag(root / 'gear1_excitation', excitation_current(30.0, seed=1), seed=1)
    t = np.arange(3000) * 0.001
    bench_bag(root / 'gear1_sine_1hz', 0.3 + 0.6 * (1 - np.cos(2 * np.pi * t)), seed=2)
    return root


def run(*args):
    return subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_identifies_from_bags_and_writes_model_and_plot(bags, tmp_path):
    out = tmp_path / 'gear1.yaml'
    result = run(bags / 'gear1_excitation', '--spec', 'gear1_forward_best', '--hold-out',
                 bags / 'gear1_sine_1hz', '-o', out, '--plot', tmp_path / 'fit.png',
                 '--work-dir', tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'spectral radius' in result.stdout and 'gear1_sine_1hz' in result.stdout
    model = LinearModel.load(out)
    held_out = [f for f in model.fits if f['held_out']]
    assert held_out and held_out[0]['fit_percent'] > 85.0
    assert model.provenance['source_bags'][0].endswith('gear1_excitation')
    assert (tmp_path / 'fit.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['fit.png', 'gear1.yaml']


@pytest.mark.parametrize(('extra', 'message'), [
    (['--spec', 'nope'], "no spec 'nope'"),
    (['--spec', 'gear1_forward_best', '--field', 'output_torque_nm=/missing:data'],
     'no topic /missing'),
    (['--spec', 'gear1_forward_best', '--hold-out', 'BAGS/gear1_sine_1hz', '--min-fit', '99.9'],
     'below --min-fit 99.9 %; no model written'),
])
def test_failures_exit_1_with_one_line_and_write_nothing(bags, tmp_path, extra, message):
    extra = [str(a).replace('BAGS', str(bags)) for a in extra]
    work = tmp_path / 'work'
    work.mkdir()
    result = run(bags / 'gear1_excitation', *extra, '-o', tmp_path / 'model.yaml',
                 '--work-dir', work)
    assert result.returncode == 1
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == [work] and list(work.iterdir()) == []


def test_help_explains_the_field_mapping():
    result = run('--help')
    assert result.returncode == 0 and 'CHANNEL=/TOPIC:PATH' in result.stdout


def test_a_killed_run_leaves_nothing_that_the_next_run_keeps(tmp_path):
    """SIGKILL while reading: the next run removes the orphaned store; live runs' files stay."""
    import os
    import signal
    import socket
    import time

    slow_bag(tmp_path / 'slow')
    work = tmp_path / 'work'
    work.mkdir()
    args = [str(CLI), str(tmp_path / 'slow'), '--spec', 'gear1_forward_paper', '--time-source',
            'log', '--field', 'clutch1_current_a=/temperature:temperature', '--field',
            'output_torque_nm=/temperature:variance', '-o', str(tmp_path / 'model.yaml'),
            '--work-dir', str(work), '--no-progress']
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not list(work.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    (orphan,) = work.iterdir()
    assert orphan.name.startswith(f'mrfdct-segments-{socket.gethostname().replace("-", "_")}'
                                  f'-{proc.pid}-')
    # a killed model writer's temporary file, and a live process's (this test's), side by side
    host = socket.gethostname().replace('-', '_')
    dead_temp = tmp_path / f'.model.yaml.{host}-{proc.pid}-abcd'
    live_temp = tmp_path / f'.model.yaml.{host}-{os.getpid()}-abcd'
    dead_temp.write_text('half a model')
    live_temp.write_text('being written')
    result = run(bags_for_cleanup(tmp_path), '--spec', 'gear1_forward_best', '-o',
                 tmp_path / 'model.yaml', '--work-dir', work)
    assert result.returncode == 0, result.stderr
    assert list(work.iterdir()) == []
    assert not dead_temp.exists() and live_temp.exists()


def bags_for_cleanup(root):
    path = root / 'excitation'
    bench_bag(path, excitation_current(10.0, seed=4), seed=4)
    return path
