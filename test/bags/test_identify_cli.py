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


def bench_bag(path, current, seed, every=1, skip=()):
    """The simulated bench at 1 kHz, every `every`-th sample recorded, none in skip ranges."""
    trace = BenchPlant(seed=seed).simulate(np.c_[current, np.zeros_like(current)])
    with BagWriter(path) as bag:
        for k in range(0, len(current), every):
            if any(lo <= k < hi for lo, hi in skip):
                continue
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
    assert model.bank_notes and all(f'  local bank: {note}' in result.stdout.splitlines()
                                    for note in model.bank_notes)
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


@pytest.mark.parametrize(('args', 'message'), [
    (['--field', 'nonsense=/bench/measurement:x'],
     "--field nonsense=/bench/measurement:x: expected CHANNEL=/topic:field with CHANNEL one of "
     "the spec's channels output_torque_nm, clutch1_current_a"),
    (['--work-dir', 'MISSING'], '--work-dir MISSING does not exist'),
    (['--dt', 'soon'], "argument --dt: 'soon' is not a number of seconds or 'auto' (see --help)"),
    (['--dt', '-1'], 'argument --dt: -1 s must be positive and finite (see --help)'),
    (['--no-such-option'], 'unrecognized arguments: --no-such-option (see --help)'),
])
def test_bad_usage_exits_2_with_one_line_and_writes_nothing(bags, tmp_path, args, message):
    args = [a.replace('MISSING', str(tmp_path / 'missing')) for a in args]
    message = message.replace('MISSING', str(tmp_path / 'missing'))
    result = run(bags / 'gear1_excitation', '--spec', 'gear1_forward_best', *args,
                 '-o', tmp_path / 'model.yaml')
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [f'mrfdct-identify: error: {message}']
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope='module')
def slow_bags(tmp_path_factory):
    """The bench recorded at 10 Hz and at 100 Hz (every 100th and 10th sample)."""
    root = tmp_path_factory.mktemp('slow')
    current = excitation_current(60.0, seed=3)
    bench_bag(root / 'at_10_hz', current, seed=3, every=100)
    bench_bag(root / 'at_100_hz', current, seed=3, every=10)
    return root


def test_a_slow_topic_is_refused_with_its_rate_and_what_to_change(slow_bags, tmp_path):
    result = run(slow_bags / 'at_10_hz', '--spec', 'gear1_forward_paper', '-o',
                 tmp_path / 'model.yaml')
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        f'mrfdct-identify: error: {slow_bags / "at_10_hz"}: no interval where every channel has '
        'data on the 0.001 s grid: channel output_torque_nm (/bench/measurement:'
        'output_torque_nm) has a sample every 0.1 s (10 Hz), more than max_gap_factor 3 x dt_s '
        'apart; use a sample time of at least 0.1 s (mrfdct-identify --dt 0.1, or --dt auto)']
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('dt', ['auto', '0.01'])
def test_a_slow_topic_is_identified_at_its_own_sample_time(slow_bags, tmp_path, dt):
    out = tmp_path / 'model.yaml'
    result = run(slow_bags / 'at_100_hz', '--spec', 'gear1_forward_paper', '--dt', dt, '-o', out)
    assert result.returncode == 0, result.stderr
    if dt == 'auto':
        assert 'sample time 0.01 s (--dt auto' in result.stdout
    model = LinearModel.load(out)
    assert model.dt_s == pytest.approx(0.01) and model.fits[0]['fit_percent'] > 80.0


TWO_STATES = """
both_currents_inverse:
  gear: 1
  direction: inverse
  states: [clutch1_current_a, clutch2_current_a]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1]}
"""


def test_a_two_state_model_prints_a_fit_per_state(bags, tmp_path):
    spec_file = tmp_path / 'specs.yaml'
    spec_file.write_text(TWO_STATES)
    out = tmp_path / 'model.yaml'
    result = run(bags / 'gear1_excitation', '--spec', 'both_currents_inverse', '--spec-file',
                 spec_file, '-o', out)
    assert result.returncode == 0, result.stderr
    (fit,) = LinearModel.load(out).fits
    first, second = fit['output_fit_percent']
    assert f'    fit % per state: clutch1_current_a {first:.2f}, clutch2_current_a ' \
        f'{second:.2f}' in result.stdout.splitlines()


def test_a_short_island_between_dropouts_is_dropped_and_reported(tmp_path):
    """40 s at 1 kHz with a 10-sample island between two dropouts."""
    bag = tmp_path / 'island'
    bench_bag(bag, excitation_current(40.0, seed=5), seed=5,
              skip=[(20_000, 20_100), (20_110, 20_200)])
    out = tmp_path / 'model.yaml'
    result = run(bag, '--spec', 'gear1_forward_paper', '-o', out)
    assert result.returncode == 0, result.stderr
    note = ('segment island#1: 10 samples, fewer than the 25 one needs (derivative window and '
            'lags)')
    assert f'  dropped: {note}' in result.stdout.splitlines()
    model = LinearModel.load(out)
    assert model.provenance['dropped_segments'] == [note]
    assert [f['segment'] for f in model.fits] == ['island#0', 'island#2']


def test_an_idle_clutch_current_as_input_is_refused(bags, tmp_path):
    """Clutch 2 is idle in this bag: its measured current is sensor noise around zero."""
    spec_file = tmp_path / 'specs.yaml'
    spec_file.write_text("""
both_currents_forward:
  gear: 1
  direction: forward
  states: [output_torque_nm]
  inputs:
    - {channel: clutch1_current_a, derivatives: [0, 1, 2]}
    - {channel: clutch2_current_a, derivatives: [0]}
""")
    result = run(bags / 'gear1_excitation', '--spec', 'both_currents_forward', '--spec-file',
                 spec_file, '-o', tmp_path / 'model.yaml')
    assert result.returncode == 1
    (line,) = result.stderr.strip().splitlines()
    assert "input 'clutch2_current_a' is only noise in the training data" in line
    assert not (tmp_path / 'model.yaml').exists()
