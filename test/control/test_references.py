"""Reference trajectories: values at known points, derivatives against finite differences."""

import numpy as np
import pytest

from mrfdct_ros.control.references import (
    Constant,
    RaisedCosine,
    Ramp,
    Sine,
    SmoothStep,
    sine_group,
)

DT = 1e-6


def finite_differences(trajectory, t):
    """Central differences of the value and of the rate (independent of the analytic ones)."""
    value_plus, rate_plus, _ = trajectory.sample(t + DT)
    value_minus, rate_minus, _ = trajectory.sample(t - DT)
    return (value_plus - value_minus) / (2 * DT), (rate_plus - rate_minus) / (2 * DT)


TRAJECTORIES = [
    Constant(12.5),
    RaisedCosine(bias_nm=10.0, amplitude_nm=50.0, frequency_hz=1.5),
    Sine(bias_nm=10.0, amplitude_nm=50.0, frequency_hz=2.5),
    SmoothStep(start_nm=5.0, end_nm=45.0, rise_s=0.3, delay_s=0.2),
    SmoothStep(start_nm=40.0, end_nm=0.0, rise_s=0.5),
    Ramp(start_nm=0.0, end_nm=60.0, rate_nm_s=120.0, delay_s=0.1),
    Ramp(start_nm=60.0, end_nm=20.0, rate_nm_s=80.0, delay_s=0.25),
]


@pytest.mark.parametrize('trajectory', TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_the_analytic_derivatives_match_finite_differences(trajectory):
    # away from the corners of a ramp or step, where a derivative jumps
    t = np.linspace(0.0, 1.2, 241) + 0.0013
    value, rate, accel = trajectory.sample(t)
    assert value.shape == rate.shape == accel.shape == t.shape
    rate_fd, accel_fd = finite_differences(trajectory, t)
    scale = max(1.0, float(np.max(np.abs(rate))))
    np.testing.assert_allclose(rate, rate_fd, atol=1e-5 * scale)
    np.testing.assert_allclose(accel, accel_fd, atol=2e-3 * max(1.0, float(np.max(np.abs(accel)))))


def test_values_at_known_points():
    t = np.array([0.0, 1 / 6, 1 / 3, 2 / 3])  # a 1.5 Hz period is 2/3 s
    np.testing.assert_allclose(RaisedCosine(10.0, 50.0, 1.5).sample(t)[0],
                               [10.0, 35.0, 60.0, 10.0], atol=1e-9)
    t = np.array([0.0, 0.1, 0.2, 0.3])  # a 2.5 Hz period is 0.4 s
    np.testing.assert_allclose(Sine(10.0, 50.0, 2.5).sample(t)[0],
                               [10.0, 60.0, 10.0, -40.0], atol=1e-9)
    step = SmoothStep(5.0, 45.0, rise_s=0.3, delay_s=0.2)
    np.testing.assert_allclose(step.sample(np.array([0.0, 0.2, 0.35, 0.5, 2.0]))[0],
                               [5.0, 5.0, 25.0, 45.0, 45.0], atol=1e-9)
    # the step's rate peaks at mid-rise: 15/8 of the mean rate
    assert step.sample(np.array([0.35]))[1][0] == pytest.approx(40.0 / 0.3 * 15 / 8)
    ramp = Ramp(60.0, 20.0, rate_nm_s=80.0, delay_s=0.25)  # 0.5 s down
    value, rate, accel = ramp.sample(np.array([0.0, 0.5, 0.75, 1.0, 2.0]))
    np.testing.assert_allclose(value, [60.0, 40.0, 20.0, 20.0, 20.0], atol=1e-9)
    np.testing.assert_allclose(rate, [0.0, -80.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(accel, 0.0)
    value, rate, accel = Constant(12.5, duration_s=3.0).sample(np.array([0.0, 7.0]))
    np.testing.assert_allclose(value, 12.5)
    np.testing.assert_allclose(rate, 0.0)
    np.testing.assert_allclose(accel, 0.0)


def test_a_scalar_time_gives_scalars():
    value, rate, accel = RaisedCosine(0.0, 2.0, 0.25).sample(1.0)  # a quarter period
    assert np.ndim(value) == 0
    assert (float(value), float(rate), float(accel)) == pytest.approx(
        (1.0, np.pi / 2 * 1.0, 0.0), abs=1e-12)


def test_the_paper_groups_follow_the_configured_reading():
    raised = sine_group('raised_cosine', 10.0, 50.0, 1.0, 4.0)
    literal = sine_group('sine', 10.0, 50.0, 1.0, 4.0)
    assert isinstance(raised, RaisedCosine) and isinstance(literal, Sine)
    for trajectory in (raised, literal):
        assert (trajectory.bias_nm, trajectory.amplitude_nm, trajectory.frequency_hz,
                trajectory.duration_s) == (10.0, 50.0, 1.0, 4.0)
    with pytest.raises(ValueError, match="sine_reading: 'cosine' is not 'raised_cosine' or"):
        sine_group('cosine', 10.0, 50.0, 1.0, 4.0)
