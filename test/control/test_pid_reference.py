"""PidController step by step against a reference written here from the documented law.

The law (mrfdct_ros/control/pid.py's docstring): P on the error, backward-Euler integral with
back-calculation kt (u_clamped - u), derivative of the error or of -measurement through a
first-order filter with time constant tf, output clamp, dt from stamps bounded.
"""

import numpy as np
import pytest

from mrfdct_ros.control.pid import PidController, PidGains


def reference_pid(gains, references, measurements, times, feedforward, lo, hi, on, dt_nominal):
    """The same law, written out independently: (p, i, d, command) per step."""
    integral = filtered = 0.0
    previous = last_time = None
    rows = []
    for r, y, t, ff in zip(references, measurements, times, feedforward, strict=True):
        dt = dt_nominal if last_time is None else float(np.clip(t - last_time, 1e-5, 0.05))
        last_time = t
        e = r - y
        signal = e if on == 'error' else -y
        rate = 0.0 if previous is None else (signal - previous) / dt
        previous = signal
        filtered = filtered + dt / (gains.derivative_filter_s + dt) * (rate - filtered)
        p, i, d = gains.kp * e, integral, gains.kd * filtered
        u = ff + p + i + d
        command = min(max(u, lo), hi)
        integral = integral + (gains.ki * e + gains.kt * (command - u)) * dt
        rows.append((p, i, d, command))
    return np.array(rows)


@pytest.mark.parametrize('derivative_on', ['error', 'measurement'])
def test_every_term_follows_the_law(derivative_on):
    gains = PidGains(kp=0.02, ki=3.0, kd=0.0004, derivative_filter_s=0.004)
    rng = np.random.default_rng(4)
    n = 600
    times = np.cumsum(rng.uniform(0.0008, 0.0012, n))  # jittered stamps
    references = 40 + 15 * np.sin(2 * np.pi * 2 * times)
    measurements = references - 3 + rng.normal(0, 0.5, n)
    feedforward = np.where(np.arange(n) < 300, 0.6, 1.9)  # the second half saturates
    pid = PidController(gains, 0.0, 2.0, derivative_on, 0.001)
    got = np.array([(o.p, o.i, o.d, o.command) for o in (
        pid.update(r, y, t, feedforward=ff)
        for r, y, t, ff in zip(references, measurements, times, feedforward, strict=True))])
    expected = reference_pid(gains, references, measurements, times, feedforward, 0.0, 2.0,
                             derivative_on, 0.001)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)
    assert np.any(got[:, 3] == 2.0) and np.any(np.abs(got[:, 2]) > 1e-3)  # clamp and D act


def test_saturation_is_reported_and_the_integrator_bleeds_off():
    pid = PidController(PidGains(kp=0.01, ki=5.0), 0.0, 1.0)
    outputs = [pid.update(100.0, 0.0, k * 0.001, feedforward=0.5) for k in range(200)]
    assert all(o.saturated and o.command == 1.0 for o in outputs[1:])
    # back-calculation: the integrator stays near what keeps the command at the limit
    assert outputs[-1].i < 1.0
    free = pid.update(60.0, 70.0, 0.2, feedforward=0.5)  # -0.1 A of P: inside
    assert not free.saturated


def test_stamps_outside_the_bounds_and_a_restarted_clock():
    pid = PidController(PidGains(ki=1.0), -10.0, 10.0, dt_nominal=0.001, dt_min=1e-5,
                        dt_max=0.05)
    steps = [(0.0, 0.001),        # no previous stamp: the nominal dt
             (1.0, 0.05),         # a 1 s gap counts as dt_max
             (1.0, 0.001),        # a repeated stamp: the nominal dt
             (1.0000001, 1e-5),   # 0.1 us: dt_min
             (0.5, 0.001),        # backwards: the nominal dt
             (0.52, 0.02)]        # inside the bounds: as stamped
    total = 0.0
    for stamp, dt in steps:
        pid.update(1.0, 0.0, stamp)
        total += dt
        assert pid.integral == pytest.approx(total), stamp
    pid.restart_clock(3.0)
    pid.update(1.0, 0.0, 3.0005)  # the clock restarted one nominal period before 3.0
    assert pid.integral == pytest.approx(total + 0.0015)
    pid.restart_clock(None)
    pid.update(1.0, 0.0, 9.0)  # no clock: nominal
    assert pid.integral == pytest.approx(total + 0.0025)


def test_enable_tracks_the_applied_command_and_reset_forgets():
    pid = PidController(PidGains(kp=0.02, ki=2.0), 0.0, 2.0)
    pid.update(40.0, 30.0, 0.0, feedforward=0.3)
    pid.enable(1.2, feedforward=0.3, error=5.0)
    out = pid.update(45.0, 40.0, None, feedforward=0.3)
    assert out.command == pytest.approx(1.2)  # continues from the applied current
    pid.enable()
    assert (pid.integral, pid.derivative) == (0.0, 0.0)
    out = pid.update(40.0, 40.0, None)
    assert out.command == 0.0 and out.i == 0.0


def test_defaults_and_refusals():
    pid = PidController(PidGains(kp=1.0))
    assert (pid.output_min, pid.output_max, pid.derivative_on) == (0.0, 2.0, 'measurement')
    assert (pid.dt_nominal, pid.dt_min, pid.dt_max) == (0.001, 1e-5, 0.05)
    assert pid.update(10.0, 0.0).command == 2.0 and pid.update(-10.0, 0.0).command == 0.0
    with pytest.raises(ValueError, match=r'^output clamp \[1.0, 1.0\] is empty$'):
        PidController(PidGains(), 1.0, 1.0)
    with pytest.raises(ValueError, match="derivative_on: 'rate' is not 'error' or"):
        PidController(PidGains(), derivative_on='rate')
    with pytest.raises(ValueError, match='^tracking_gain: must be positive, got 0.0$'):
        PidGains(tracking_gain=0.0)
    assert PidGains(kp=0.5, ki=2.0).kt == 4.0
    assert PidGains(tracking_gain=7.0).kt == 7.0
    assert PidGains(derivative_filter_s=0.004).kt == 250.0
