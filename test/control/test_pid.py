"""PID: anti-windup on the total command, derivative filter, bumpless changes, enable, dt."""

import numpy as np
import pytest

from mrfdct_ros.control import PidController, PidGains

DT = 0.001


def first_order_plant(gain=50.0, tau=0.01):
    state = {'y': 0.0}

    def step(u):
        state['y'] += (gain * u - state['y']) * DT / tau
        return state['y']
    return step


def run(pid, reference, steps, plant, feedforward=0.0, t0=0.0):
    y, out = 0.0, []
    for k in range(steps):
        result = pid.update(reference[k] if np.ndim(reference) else reference, y,
                            t0 + k * DT, feedforward)
        y = plant(result.command)
        out.append((y, result.command, result.i, result.saturated))
    return np.array(out, dtype=float)


def test_back_calculation_stops_windup_and_recovers_without_overshoot():
    gains = PidGains(kp=0.01, ki=2.0)
    reference = np.r_[np.full(2000, 150.0), np.full(1500, 60.0)]  # 150 is out of reach
    with_aw = run(PidController(gains, 0.0, 2.0), reference, 3500, first_order_plant())
    no_aw = run(PidController(PidGains(kp=0.01, ki=2.0, tracking_gain=1e-9), 0.0, 2.0),
                reference, 3500, first_order_plant())
    assert with_aw[1999, 3] == 1.0 and with_aw[1999, 1] == 2.0   # saturated at the clamp
    assert with_aw[1999, 2] < 3.0                                  # integrator bounded
    assert no_aw[1999, 2] > 50.0                                   # it would run away
    after = with_aw[2000:, 0]
    # comes down from saturation to 60 overshooting below it by less than 5 %
    assert after.min() > 60.0 - 0.05 * 60.0
    assert abs(after[-1] - 60.0) < 0.5
    assert np.sum(np.abs(no_aw[2000:, 0] - 60) > 1) > np.sum(np.abs(after - 60) > 1) + 200


def test_anti_windup_uses_the_total_command_with_feedforward():
    # feedforward alone already saturates: the PID integrator must not wind up behind it
    pid = PidController(PidGains(kp=0.01, ki=2.0), 0.0, 2.0)
    for k in range(1000):
        out = pid.update(100.0, 50.0, k * DT, feedforward=2.5)
    assert out.command == 2.0 and out.saturated
    assert pid.integral < -0.4  # driven down by the clamp, not up by the error


def test_derivative_filter_and_derivative_on_measurement():
    gains = PidGains(kp=0.0, ki=0.0, kd=0.01, derivative_filter_s=0.005)
    on_error = PidController(gains, -10, 10, derivative_on='error')
    on_meas = PidController(gains, -10, 10, derivative_on='measurement')
    # reference step: derivative on error kicks, derivative on measurement does not
    for pid in (on_error, on_meas):
        pid.update(0.0, 0.0, 0.0)
    kick = on_error.update(10.0, 0.0, DT).d
    quiet = on_meas.update(10.0, 0.0, DT).d
    assert kick > 0.0 and quiet == 0.0
    # a ramp in the measurement settles on kd * slope through the first-order filter
    pid = PidController(gains, -10, 10, derivative_on='measurement')
    terms = [pid.update(0.0, 100.0 * k * DT, k * DT).d for k in range(200)]
    assert terms[-1] == pytest.approx(-0.01 * 100.0, rel=1e-3)
    tau_steps = np.flatnonzero(np.array(terms) <= -0.632 * 1.0)[0]
    assert tau_steps == pytest.approx(0.005 / DT, abs=1.5)


def test_bumpless_gain_change():
    pid = PidController(PidGains(kp=0.01, ki=1.0), 0.0, 2.0)
    for k in range(100):
        before = pid.update(40.0, 30.0, k * DT).command
    pid.set_gains(PidGains(kp=0.05, ki=1.0))
    after = pid.update(40.0, 30.0, 100 * DT).command
    assert after == pytest.approx(before, abs=1.1 * 1.0 * 10.0 * DT)  # only one step of I


def test_enable_resets_or_tracks_the_applied_command():
    pid = PidController(PidGains(kp=0.01, ki=1.0), 0.0, 2.0)
    for k in range(500):
        pid.update(50.0, 10.0, k * DT)
    pid.enable()                      # reset
    assert pid.integral == 0.0
    pid.enable(applied_command=1.2, feedforward=0.5, error=5.0)  # bumpless
    out = pid.update(50.0, 45.0, 1.0, feedforward=0.5)
    assert out.command == pytest.approx(1.2, abs=1e-9)


def test_dt_from_stamps_is_bounded():
    pid = PidController(PidGains(ki=1.0), -100, 100, dt_max=0.01)
    pid.update(1.0, 0.0, 0.0)
    pid.update(1.0, 0.0, 5.0)          # a 5 s gap counts as dt_max
    assert pid.integral == pytest.approx(1.0 * 0.001 + 1.0 * 0.01)
    pid.update(1.0, 0.0, 4.0)          # time went backwards: nominal dt
    assert pid.integral == pytest.approx(0.011 + 0.001)


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match='kp: must be >= 0'):
        PidGains(kp=-1.0)
    with pytest.raises(ValueError, match="derivative_on: 'rate'"):
        PidController(PidGains(), derivative_on='rate')
