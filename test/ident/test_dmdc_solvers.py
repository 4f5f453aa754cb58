"""Exact (SVD) and streaming (Gram) DMDc: recovery, agreement with PyDMD, conditioning."""

import warnings

import numpy as np
import pytest

from mrfdct_ros.ident import (
    GramAccumulator,
    IdentificationError,
    IllConditionedWarning,
    exact_dmdc,
)

A_TRUE = np.array([[0.95, 0.10, 0.0], [-0.08, 0.90, 0.05], [0.0, 0.02, 0.80]])
B_TRUE = np.array([[0.5, 0.0], [0.1, 0.3], [0.0, 1.0]])


def trajectory(n_samples, noise=0.0, seed=0, a=A_TRUE, b=B_TRUE):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((b.shape[1], n_samples))
    x = np.zeros((a.shape[0], n_samples + 1))
    for k in range(n_samples):
        x[:, k + 1] = a @ x[:, k] + b @ u[:, k]
    x_meas = x + noise * rng.standard_normal(x.shape)
    return x_meas[:, :-1], x_meas[:, 1:], u


def test_exact_dmdc_recovers_a_known_system_from_noise_free_data():
    x, xp, u = trajectory(2000)
    result = exact_dmdc(x, xp, u)
    assert np.max(np.abs(result.a - A_TRUE)) < 1e-10
    assert np.max(np.abs(result.b - B_TRUE)) < 1e-10
    assert np.allclose(np.sort_complex(result.eigenvalues),
                       np.sort_complex(np.linalg.eigvals(A_TRUE)), atol=1e-10)


def test_error_with_noise_shrinks_as_n_grows():
    errors = []
    for n in (1_000, 10_000, 100_000):
        x, xp, u = trajectory(n, noise=0.01, seed=3)
        # The measurement noise enters X too (errors-in-variables), so the estimate carries
        # a small bias; what shrinks with N is the variance part, visible at these sizes.
        result = exact_dmdc(x, xp, u)
        errors.append(np.linalg.norm(result.a - A_TRUE) + np.linalg.norm(result.b - B_TRUE))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01


def test_streaming_matches_svd_path_to_1e9():
    x, xp, u = trajectory(50_000, noise=0.05, seed=1)
    exact = exact_dmdc(x, xp, u)
    gram = GramAccumulator(3, 2)
    for lo in range(0, x.shape[1], 7_777):  # uneven chunks
        gram.add(x[:, lo:lo + 7_777], xp[:, lo:lo + 7_777], u[:, lo:lo + 7_777])
    streamed = gram.solve()
    assert gram.count == x.shape[1]
    assert np.linalg.norm(streamed.a - exact.a) / np.linalg.norm(exact.a) < 1e-9
    assert np.linalg.norm(streamed.b - exact.b) / np.linalg.norm(exact.b) < 1e-9


def test_merged_accumulators_equal_one_accumulator():
    x, xp, u = trajectory(10_000, noise=0.05, seed=2)
    whole, first, second = GramAccumulator(3, 2), GramAccumulator(3, 2), GramAccumulator(3, 2)
    whole.add(x, xp, u)
    first.add(x[:, :4000], xp[:, :4000], u[:, :4000])
    second.add(x[:, 4000:], xp[:, 4000:], u[:, 4000:])
    first.merge(second)
    assert np.allclose(first.solve().a, whole.solve().a, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('ranks', [(None, None), (4, 3), (4, 2), (3, 2)])
def test_matches_pydmd_dmdc(ranks):
    pydmd = pytest.importorskip('pydmd')
    rank_omega, rank_output = ranks
    x, xp, u = trajectory(5_000, noise=0.02, seed=4)
    snapshots = np.hstack([x, xp[:, -1:]])
    reference = pydmd.DMDc(svd_rank=rank_output or -1, svd_rank_omega=rank_omega or -1)
    reference.fit(snapshots, u)
    a_ref = reference.basis @ reference.operator.as_numpy_array @ reference.basis.T.conj()
    b_ref = reference.B
    # PyDMD does not scale rows; compare on our unscaled path (scaling changes truncation).
    ours = exact_dmdc(x, xp, u, rank_omega=rank_omega, rank_output=rank_output, scale=False)
    assert np.max(np.abs(ours.a - a_ref.real)) < 1e-8
    assert np.max(np.abs(ours.b - b_ref.real)) < 1e-8
    if ranks == (None, None):
        gram = GramAccumulator(3, 2)
        gram.add(x, xp, u)
        streamed = gram.solve(scale=False)
        assert np.max(np.abs(streamed.a - a_ref.real)) < 1e-8
        assert np.max(np.abs(streamed.b - b_ref.real)) < 1e-8
    else:
        gram = GramAccumulator(3, 2)
        gram.add(x, xp, u)
        streamed = gram.solve(rank_omega=rank_omega, rank_output=rank_output, scale=False)
        assert np.max(np.abs(streamed.a - a_ref.real)) < 1e-6
        assert np.max(np.abs(streamed.b - b_ref.real)) < 1e-6


def matched_pairs(ours, theirs):
    """Pair eigenvalues (and their columns) by nearest value; asserts a one-to-one match."""
    order = [int(np.argmin(np.abs(theirs - value))) for value in ours]
    assert sorted(order) == list(range(len(theirs)))
    return order


@pytest.mark.parametrize('ranks', [(None, None), (4, 3), (4, 2), (3, 2)])
def test_eigenvalues_and_modes_match_pydmd_dmdc(ranks):
    """Eigenvalues equal, and each mode parallel to PyDMD's (a mode has a free complex scale)."""
    pydmd = pytest.importorskip('pydmd')
    rank_omega, rank_output = ranks
    x, xp, u = trajectory(5_000, noise=0.02, seed=4)
    reference = pydmd.DMDc(svd_rank=rank_output or -1, svd_rank_omega=rank_omega or -1)
    reference.fit(np.hstack([x, xp[:, -1:]]), u)
    ours = exact_dmdc(x, xp, u, rank_omega=rank_omega, rank_output=rank_output, scale=False)
    order = matched_pairs(ours.eigenvalues, reference.eigs)
    assert np.allclose(ours.eigenvalues, reference.eigs[order], atol=1e-9)
    for k, j in enumerate(order):
        mine, theirs = ours.modes[:, k], reference.modes[:, j]
        alignment = abs(np.vdot(mine, theirs)) / (np.linalg.norm(mine) * np.linalg.norm(theirs))
        assert alignment == pytest.approx(1.0, abs=1e-9), (k, alignment)


def test_exact_modes_are_eigenvectors_of_the_least_squares_operator():
    """Untruncated: A Phi = Phi Lambda, with A from numpy's least squares, not from an SVD."""
    x, xp, u = trajectory(5_000, noise=0.02, seed=5)
    ours = exact_dmdc(x, xp, u, scale=False)
    operator = np.linalg.lstsq(np.vstack([x, u]).T, xp.T, rcond=None)[0].T
    a = operator[:, :3]
    assert np.allclose(ours.a, a, atol=1e-10)
    assert np.allclose(np.sort_complex(ours.eigenvalues), np.sort_complex(np.linalg.eigvals(a)),
                       atol=1e-10)
    for k, value in enumerate(ours.eigenvalues):
        mode = ours.modes[:, k]
        assert np.linalg.norm(a @ mode - value * mode) < 1e-9 * np.linalg.norm(mode)


def test_row_scaling_keeps_a_small_input_through_truncation():
    # Torque-like state ~30, current ~1, second derivative ~1e4: drop one rank of Omega.
    rng = np.random.default_rng(5)
    n = 20_000
    current = np.convolve(rng.standard_normal(n), np.ones(50) / 50, mode='same')
    accel = 1e4 * rng.standard_normal(n)
    torque = np.zeros(n + 1)
    for k in range(n):
        torque[k + 1] = 0.9 * torque[k] + 3.0 * current[k] + 1e-6 * accel[k]
    x, xp = 30 * torque[None, :-1], 30 * torque[None, 1:]
    u = np.vstack([current, accel])
    # An energy threshold on unscaled rows keeps only what the 1e4-sized row carries.
    scaled = exact_dmdc(x, xp, u, energy_omega=0.9999)
    unscaled = exact_dmdc(x, xp, u, energy_omega=0.9999, scale=False)
    assert scaled.rank_omega == 3
    assert scaled.b[0, 0] == pytest.approx(90.0, rel=1e-6)
    assert unscaled.rank_omega < 3
    assert abs(unscaled.b[0, 0] - 90.0) > 0.5 * 90.0


def test_ill_conditioned_data_warns_with_the_condition_number():
    x, xp, u = trajectory(2_000, seed=6)
    u = np.vstack([u, u[0] + 3e-7 * np.random.default_rng(0).standard_normal(u.shape[1])])
    gram = GramAccumulator(3, 3)
    gram.add(x, xp, u)
    with pytest.warns(IllConditionedWarning, match=r'condition number \d'):
        gram.solve()
    with pytest.warns(IllConditionedWarning, match=r'condition number \d'):
        exact_dmdc(x, xp, u)
    # Exactly collinear: refused, naming the deficiency.
    u[2] = u[0]
    with pytest.raises(IdentificationError, match=r'rank deficient \(5 of 6\)'):
        exact_dmdc(x, xp, u)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        exact_dmdc(*trajectory(2_000, seed=6))


def test_rank_refusals_name_the_limit():
    x, xp, u = trajectory(500)
    with pytest.raises(IdentificationError, match=r'Omega rank 9 is outside 1\.\.5'):
        exact_dmdc(x, xp, u, rank_omega=9)
    with pytest.raises(IdentificationError, match=r"X' rank 3 exceeds the Omega rank 2"):
        exact_dmdc(x, xp, u, rank_omega=2, rank_output=3)
    gram = GramAccumulator(3, 2)
    gram.add(x[:, :3], xp[:, :3], u[:, :3])
    with pytest.raises(IdentificationError, match='3 snapshot pairs are fewer than the 5'):
        gram.solve()
