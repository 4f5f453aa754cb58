"""Identification a block at a time gives the model, metrics and free run of all at once.

From memory or from a SegmentStore on disk, in memory that does not grow with the data.
"""

import tracemalloc
import warnings

import numpy as np
import pytest
from helpers import hysteretic_system as hs
from scipy.signal import lfilter

from mrfdct_ros.ident import ModelSpec, fit_model, inverse_spec
from mrfdct_ros.ident.metrics import FitAccumulator, RunningMoments
from mrfdct_ros.ident.store import SegmentStore

BASE = dict(name='g1', states=['torque_nm'],
            inputs=[{'channel': 'current_a', 'derivatives': [0, 1, 2]}],
            local_bank={'schedule_channel': 'current_a', 'edges': [0.6, 1.2]})
WHOLE = 10**9  # one block per segment
VARIANTS = {
    'paper': dict(structure='dmdc'),
    'lifted': dict(structure='lifted'),
    'local_bank': dict(structure='local_bank'),
    'delays': dict(structure='dmdc', state_delays=2, input_delays=1),
    'causal': dict(structure='lifted', derivative={'causal': True}),
    'svd': dict(structure='local_bank', solver='svd'),
}


@pytest.fixture(scope='module')
def data():
    train = [hs.segment('excitation', hs.excitation_current(30.0), noise_nm=0.1),
             hs.segment('excitation2', hs.excitation_current(8.0, seed=3), noise_nm=0.1)]
    validate = [hs.segment('sine', hs.sine_current(1.0, 1.2, 0.5), held_out=True,
                           noise_nm=0.1, seed=1)]
    return train, validate


def assert_same_model(got, expected, rtol=1e-9):
    scale = np.max(np.abs(expected.b))
    assert np.allclose(got.a, expected.a, rtol=rtol, atol=rtol)
    assert np.allclose(got.b, expected.b, rtol=rtol, atol=rtol * scale)
    for (a1, b1), (a2, b2) in zip(got.bank, expected.bank, strict=True):
        assert np.allclose(a1, a2, rtol=rtol, atol=rtol)
        assert np.allclose(b1, b2, rtol=rtol, atol=rtol * scale)
    assert got.spec.lifted.scale == pytest.approx(expected.spec.lifted.scale, rel=1e-12)
    assert got.spec.lifted.rate_scale == pytest.approx(expected.spec.lifted.rate_scale,
                                                       rel=1e-12)
    for f1, f2 in zip(got.fits, expected.fits, strict=True):
        assert f1['samples'] == f2['samples'] and f1['segment'] == f2['segment']
        for key in ('fit_percent', 'rmse', 'max_abs_error', 'vaf_percent',
                    'one_step_fit_percent'):
            assert f1[key] == pytest.approx(f2[key], rel=1e-7, abs=1e-9), key


@pytest.mark.parametrize('variant', list(VARIANTS))
def test_small_blocks_give_the_whole_data_model(data, variant):
    spec = ModelSpec(**BASE, **VARIANTS[variant])
    if variant == 'delays':
        spec = inverse_spec(spec)
    whole = fit_model(spec, *data, block_pairs=WHOLE)
    blocks = fit_model(spec, *data, block_pairs=997)
    # The inverse model with delays is ill-conditioned (the Gram squares cond ~1e5), so
    # summing the same pairs in another order moves its coefficients by ~1e-8.
    assert_same_model(blocks, whole, rtol=1e-6 if variant == 'delays' else 1e-9)
    assert blocks.bank_notes == whole.bank_notes  # the same pairs in every regime
    assert whole.fits[-1]['fit_percent'] > 40.0  # a real model, not a degenerate one


def test_stored_segments_give_the_in_memory_model(data, tmp_path):
    spec = ModelSpec(**BASE, structure='local_bank')
    with SegmentStore(tmp_path) as store:
        stored = []
        for segment in data[0] + data[1]:
            writer = store.writer(segment.name, segment.dt_s, segment.t0_s,
                                  list(segment.channels))
            for lo in range(0, len(segment), 7000):
                writer.append({c: v[lo:lo + 7000] for c, v in segment.channels.items()})
            stored.append(writer.close())
            stored[-1].held_out = segment.held_out
        assert store.size_bytes == 8 * 2 * sum(len(s) for s in stored)
        on_disk = fit_model(spec, stored[:2], stored[2:], block_pairs=5000)
        assert np.array_equal(stored[0].load().channels['torque_nm'],
                              data[0][0].channels['torque_nm'])
        root = store.root
    assert not root.exists()
    assert_same_model(on_disk, fit_model(spec, *data, block_pairs=WHOLE))


def test_free_run_in_blocks_joins_into_the_whole_free_run(data):
    model = fit_model(ModelSpec(**BASE, structure='local_bank', state_delays=1), *data)
    segment = data[0][0]
    y, y_hat = model.free_run(segment)
    pieces = list(model.free_run_blocks(segment, block_pairs=1234))
    assert len(pieces) > 20
    assert np.array_equal(np.hstack([p[0] for p in pieces]), y)
    assert np.allclose(np.hstack([p[1] for p in pieces]), y_hat, rtol=1e-9, atol=1e-9)


def test_accumulated_metrics_equal_the_formulas():
    rng = np.random.default_rng(0)
    y = rng.normal(3.0, 2.0, (2, 10_000)) + np.array([[0.0], [50.0]])
    y_hat = y + rng.normal(0.1, 0.5, y.shape)
    accumulator, moments = FitAccumulator(), RunningMoments(2)
    for lo in range(0, 10_000, 777):
        accumulator.add(y[:, lo:lo + 777], y_hat[:, lo:lo + 777])
        moments.add(y[:, lo:lo + 777])
    metrics = accumulator.result()
    error = y - y_hat
    assert metrics['samples'] == 10_000
    assert metrics['fit_percent'] == pytest.approx(
        100 * (1 - np.linalg.norm(error) / np.linalg.norm(y - y.mean(axis=1, keepdims=True))),
        rel=1e-12)
    assert metrics['rmse'] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-12)
    assert metrics['max_abs_error'] == np.max(np.abs(error))
    assert metrics['vaf_percent'] == pytest.approx(100 * (1 - np.var(error) / np.var(y)),
                                                   rel=1e-12)
    assert np.allclose(moments.mean, y.mean(axis=1), rtol=1e-13)
    assert np.allclose(moments.variance, y.var(axis=1), rtol=1e-12)
    for row in range(2):  # each state's fit on its own (the CLI prints one per state)
        alone = 100 * (1 - np.linalg.norm(error[row]) / np.linalg.norm(y[row] - y[row].mean()))
        assert metrics['output_fit_percent'][row] == pytest.approx(alone, rel=1e-12)


def stored_linear_data(store, n, chunk=100_000):
    """A first-order system driven by random steps, written to the store a chunk at a time."""
    writer = store.writer(f'run{n}', 0.001, 0.0, ['current_a', 'torque_nm'])
    rng = np.random.default_rng(n)
    state = 0.0
    for _ in range(0, n, chunk):
        current = np.repeat(rng.uniform(0.0, 2.0, chunk // 1000), 1000)
        torque, (state,) = lfilter([0.05 * 20.0], [1.0, -0.95], current, zi=[state])
        writer.append({'current_a': current, 'torque_nm': torque})
    return writer.close()


def test_memory_does_not_grow_with_the_data(tmp_path):
    spec = ModelSpec(**BASE, structure='local_bank')
    peaks = {}
    with SegmentStore(tmp_path) as store:
        for n in (300_000, 1_200_000):
            segment = stored_linear_data(store, n)
            tracemalloc.start()
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                model = fit_model(spec, [segment])
            peaks[n] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
            assert model.fits[0]['samples'] == n and model.fits[0]['fit_percent'] > 90
    # Four times the data: the same working set (blocks of BLOCK_PAIRS), within noise.
    assert peaks[1_200_000] < 1.2 * peaks[300_000], peaks
    assert peaks[1_200_000] < 60, peaks
