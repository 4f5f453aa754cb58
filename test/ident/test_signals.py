"""Uniform resampling with gap splitting, Savitzky-Golay derivatives, segment boundaries."""

import numpy as np
import pytest

from mrfdct_ros.ident import IdentificationError, ModelSpec, Segment, derivative, resample_uniform
from mrfdct_ros.ident.features import compute_features, snapshot_matrices
from mrfdct_ros.ident.signals import savgol_window

DT = 0.001


def test_gap_splits_the_data_and_nothing_is_interpolated_across_it():
    t = np.r_[np.arange(0, 1.0, DT), np.arange(1.5, 2.0, DT)]
    y = np.sin(t)
    segments = resample_uniform('run', t, {'y': y}, DT, max_gap_factor=3)
    assert [s.name for s in segments] == ['run#0', 'run#1']
    assert len(segments[0]) == 1000 and len(segments[1]) == 500
    assert segments[1].t0_s == pytest.approx(1.5)
    assert np.allclose(segments[1].channels['y'], np.sin(1.5 + DT * np.arange(500)))


def test_jittered_stamps_are_resampled_onto_the_grid():
    rng = np.random.default_rng(0)
    t = np.arange(2000) * DT + rng.uniform(-2e-4, 2e-4, 2000)
    t.sort()
    (segment,) = resample_uniform('jitter', t, {'y': 3 * t}, DT)
    grid = segment.t0_s + DT * np.arange(len(segment))
    assert np.allclose(segment.channels['y'], 3 * grid, atol=1e-12)


def test_non_monotonic_stamps_are_refused_with_the_index():
    t = np.array([0.0, 0.001, 0.002, 0.0015, 0.003])
    with pytest.raises(IdentificationError, match='not strictly increasing at sample 3'):
        resample_uniform('bag', t, {'y': t}, DT)


@pytest.mark.parametrize(('causal', 'tolerance'), [(False, 2e-4), (True, 2e-3)])
def test_savgol_derivatives_of_a_sine(causal, tolerance):
    # 2 Hz sine sampled at 1 kHz, 25 ms window, cubic: relative errors of d/dt and d2/dt2.
    w = 2 * np.pi * 2.0
    t = np.arange(4000) * DT
    x = np.sin(w * t)
    window = savgol_window(0.025, DT, 3)
    d1 = derivative(x, 1, DT, window, 3, causal)
    d2 = derivative(x, 2, DT, window, 3, causal)
    inner = slice(window, -window)
    assert np.max(np.abs(d1[inner] - w * np.cos(w * t[inner]))) / w < tolerance
    assert np.max(np.abs(d2[inner] + w**2 * np.sin(w * t[inner]))) / w**2 < 20 * tolerance
    if causal:
        assert np.all(np.isnan(d1[:window - 1])) and not np.isnan(d1[window - 1])
        # causal: the estimate at k does not change when later samples do
        changed = x.copy()
        changed[2000:] = 0.0
        assert np.array_equal(derivative(changed, 1, DT, window, 3, True)[:2000], d1[:2000],
                              equal_nan=True)


def test_snapshot_pairs_never_straddle_segments():
    spec = ModelSpec(states=['y'], inputs=[{'channel': 'u', 'derivatives': [0]}], bias=False,
                     state_delays=1)
    first = Segment('a', DT, {'y': np.arange(10.0), 'u': np.zeros(10)})
    second = Segment('b', DT, {'y': 100 + np.arange(5.0), 'u': np.zeros(5)})
    pairs = []
    for seg in (first, second):
        x, xp, _ = snapshot_matrices(compute_features(seg, spec), spec)
        pairs += list(zip(x[0], xp[0], strict=True))
    # each target is its own segment's next sample: y+1, never 9 -> 100
    assert all(target == current + 1 for current, target in pairs)
    assert len(pairs) == (10 - 2) + (5 - 2)


def test_causal_derivatives_drop_the_warm_up_samples():
    spec = ModelSpec(states=['y'], inputs=[{'channel': 'u', 'derivatives': [0, 1]}],
                     derivative={'window_s': 0.011, 'polyorder': 2, 'causal': True})
    seg = Segment('a', DT, {'y': np.arange(100.0), 'u': np.sin(np.arange(100.0))})
    features = compute_features(seg, spec)
    assert features.start == 10 and features.f.shape[1] == 90
    assert np.all(np.isfinite(features.f))
