"""Shift profiles against finite differences, the split's shares, the monitor's figures."""

import numpy as np
import pytest

from mrfdct_ros.control.shift import PROFILES, ShiftMonitor, profile, split

H = 1e-6


@pytest.mark.parametrize('name', PROFILES)
def test_each_profile_runs_from_0_to_1_with_derivatives_matching_finite_differences(name):
    s = np.linspace(0.0, 1.0, 101)[1:-1] + 0.0007
    phi, dphi, ddphi = profile(name, s)
    assert profile(name, 0.0)[0] == 0.0 and profile(name, 1.0)[0] == pytest.approx(1.0)
    assert np.all(np.diff(phi) > 0)  # monotonic: the on-coming share only grows
    phi_plus, dphi_plus, _ = profile(name, s + H)
    phi_minus, dphi_minus, _ = profile(name, s - H)
    np.testing.assert_allclose(dphi, (phi_plus - phi_minus) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(ddphi, (dphi_plus - dphi_minus) / (2 * H), atol=1e-4)
    # outside the handover: held at the ends, no rate
    phi_out, dphi_out, ddphi_out = profile(name, np.array([-0.5, 0.0, 1.0, 1.5]))
    np.testing.assert_allclose(phi_out, [0.0, 0.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(dphi_out, 0.0)
    np.testing.assert_allclose(ddphi_out, 0.0)


def test_profile_values_at_mid_handover():
    assert profile('linear', 0.25)[0] == pytest.approx(0.25)
    assert profile('cosine', 0.5)[:2] == pytest.approx((0.5, np.pi / 2))
    assert profile('s_curve', 0.5)[:2] == pytest.approx((0.5, 1.875))
    with pytest.raises(ValueError, match="profile: 'jerk' is not one of"):
        profile('jerk', 0.5)


@pytest.mark.parametrize('upshift', [True, False])
@pytest.mark.parametrize('name', PROFILES)
def test_the_shares_are_phi_times_the_demand_with_product_rule_derivatives(name, upshift):
    """Checked in time against finite differences of the shares themselves."""
    handover_s, t = 0.4, np.linspace(0.01, 0.39, 77)

    def demand(t):  # a demand that changes during the shift
        return 40 + 10 * np.sin(3 * t), 30 * np.cos(3 * t), -90 * np.sin(3 * t)

    def shares(t):
        return split(name, t / handover_s, handover_s, *demand(t), upshift=upshift)

    off, on = shares(t)
    phi = profile(name, t / handover_s)[0]
    on_fraction = phi if upshift else 1 - phi
    np.testing.assert_allclose(on[0], on_fraction * demand(t)[0])
    np.testing.assert_allclose(off[0], (1 - on_fraction) * demand(t)[0])
    later, earlier = shares(t + H), shares(t - H)
    for clutch in (0, 1):
        np.testing.assert_allclose(
            (off, on)[clutch][1],
            (later[clutch][0] - earlier[clutch][0]) / (2 * H), rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(
            (off, on)[clutch][2],
            (later[clutch][1] - earlier[clutch][1]) / (2 * H), rtol=1e-4, atol=1e-2)


def test_the_figures_of_a_known_shift():
    dt = 0.001
    k = np.arange(400)
    reference = np.full(400, 40.0)
    # a 5 N*m dip at 100 ms, a 3 N*m overshoot at 300 ms, each a smooth bump
    measured = 40.0 - 5.0 * np.exp(-((k - 100) / 20.0)**2) + 3.0 * np.exp(-((k - 300) / 20.0)**2)
    share1 = np.clip(1 - k / 300, 0, 1) * 40.0
    share2 = 40.0 - share1
    monitor = ShiftMonitor(dt_s=dt)
    for values in zip(reference, measured, share1, share2, strict=True):
        monitor.add(*values, capacity_nm=80.0)
    figures = monitor.figures()
    assert figures['torque_dip_nm'] == pytest.approx(5.0, abs=1e-3)
    assert figures['torque_overshoot_nm'] == pytest.approx(3.0, abs=1e-3)
    smooth = np.array([measured[j:j + 5].mean() for j in range(len(measured) - 4)])
    rate = (smooth[1:] - smooth[:-1]) / dt
    assert figures['torque_rate_rms_nm_s'] == pytest.approx(np.sqrt(np.mean(rate**2)))
    assert figures['torque_rate_peak_nm_s'] == pytest.approx(np.max(np.abs(rate)))
    # clutch 1's share is in the gear-1 path: divided by the ratio for the clutch's own torque
    slip = sum((a / 2.425 + b) * 150.0 * dt for a, b in zip(share1, share2, strict=True))
    assert figures['slip_energy_j'] == pytest.approx(slip)
    assert figures['torque_hole_violations'] == 0 and figures['tie_up_violations'] == 0
    assert ShiftMonitor(dt_s=dt).figures() == {
        'torque_dip_nm': 0.0, 'torque_overshoot_nm': 0.0, 'torque_rate_rms_nm_s': 0.0,
        'torque_rate_peak_nm_s': 0.0, 'slip_energy_j': 0.0, 'torque_hole_violations': 0,
        'tie_up_violations': 0}


def test_a_torque_hole_counts_each_sample_short_by_more_than_the_tolerance():
    monitor = ShiftMonitor(dt_s=0.001, hole_tolerance_nm=10.0)
    monitor.add(40.0, 30.0, 40.0, 0.0, capacity_nm=80.0)   # short by exactly the tolerance
    monitor.add(40.0, 40.0, 40.0, 0.0, capacity_nm=30.0)   # capacity exactly at it
    assert monitor.torque_hole_violations == 0
    monitor.add(40.0, 29.9, 40.0, 0.0, capacity_nm=80.0)   # measured short
    monitor.add(40.0, 40.0, 40.0, 0.0, capacity_nm=29.9)   # capacity short
    monitor.add(40.0, 29.9, 40.0, 0.0, capacity_nm=29.9)   # both: still one sample
    assert monitor.torque_hole_violations == 3


@pytest.mark.parametrize('upshift', [True, False])
def test_a_tie_up_counts_the_samples_beyond_the_allowed_overlap(upshift):
    dt = 2.0**-10  # exact sums: 50 samples are exactly max_overlap_s
    monitor = ShiftMonitor(dt_s=dt, max_overlap_s=50 * dt, release_fraction=0.02)
    on_off = (lambda on, off: (off, on, upshift)) if upshift else \
        (lambda on, off: (on, off, upshift))
    for _ in range(80):  # the on-coming clutch carries the demand, the off-going stays on
        share1, share2, up = on_off(40.0, 5.0)
        monitor.add(40.0, 40.0, share1, share2, 80.0, upshift=up)
    assert monitor.tie_up_violations == 30
    share1, share2, up = on_off(40.0, 0.8)  # released: 0.8 N*m is 2 % of 40
    monitor.add(40.0, 40.0, share1, share2, 80.0, upshift=up)
    share1, share2, up = on_off(40.0, 5.0)  # engaged again: the overlap counts afresh
    for _ in range(50):
        monitor.add(40.0, 40.0, share1, share2, 80.0, upshift=up)
    assert monitor.tie_up_violations == 30
    share1, share2, up = on_off(39.1, 5.0)  # not yet carrying (under 98 % of 40: 39.2)
    for _ in range(100):
        monitor.add(40.0, 40.0, share1, share2, 80.0, upshift=up)
    assert monitor.tie_up_violations == 30
