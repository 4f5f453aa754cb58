"""Safety supervisor logic without ROS: limits, slew, watchdog, e-stop, tie-up, plausibility."""

import numpy as np
import pytest

from mrfdct_ros.driver import SafetyConfig, SafetySupervisor, Status

DT = 0.001


def run(sup, commands, start=0.0):
    """Feed one command per step; return outputs."""
    outputs = []
    for k, command in enumerate(commands):
        now = start + k * DT
        if command is not None:
            sup.command(now, *command)
        outputs.append(sup.output(now))
    return np.array(outputs)


def test_limits_and_slew():
    sup = SafetySupervisor(SafetyConfig(clutch1_max_current_a=1.5, slew_rate_a_s=100.0))
    out = run(sup, [(5.0, -1.0)] * 40)
    assert np.allclose(np.diff(out[:, 0])[:14], 0.1)   # 100 A/s * 1 ms
    assert out[-1, 0] == pytest.approx(1.5) and out[-1, 1] == 0.0
    assert sup.status() & Status.CURRENT_LIMITED


def test_watchdog_ramps_to_zero_within_the_configured_time_and_recovers():
    cfg = SafetyConfig(watchdog_timeout_s=0.05, safe_ramp_time_s=0.1)
    sup = SafetySupervisor(cfg)
    out = run(sup, [(1.5, 0.0)] * 100 + [None] * 300)
    trip = 100 + int(cfg.watchdog_timeout_s / DT)
    assert out[trip - 1, 0] == pytest.approx(1.5)
    zero = np.flatnonzero(out[:, 0] == 0.0)
    assert zero[0] - trip <= cfg.safe_ramp_time_s / DT + 1
    assert sup.watchdog_trips == 1 and sup.status() & Status.WATCHDOG
    out = run(sup, [(0.5, 0.0)] * 50, start=0.4)
    assert out[-1, 0] == pytest.approx(0.5) and not sup.watchdog_active


def test_emergency_stop_latches_and_reset_needs_it_released():
    sup = SafetySupervisor()
    run(sup, [(1.0, 0.0)] * 50)
    sup.set_emergency_stop(True)
    out = run(sup, [(1.0, 0.0)] * 200, start=0.05)
    assert out[-1, 0] == 0.0 and sup.status() & Status.EMERGENCY_STOP
    sup.set_emergency_stop(False)
    assert run(sup, [(1.0, 0.0)] * 10, start=0.3)[-1, 0] == 0.0  # still latched
    ok, message = sup.reset()
    assert ok and 'emergency_stop' in message
    sup.set_emergency_stop(True)
    assert sup.reset() == (False, 'emergency stop is still asserted; release it first')


def test_tie_up_only_outside_an_announced_shift():
    sup = SafetySupervisor(SafetyConfig(tie_up_threshold_a=0.3, tie_up_time_s=0.005))
    out = run(sup, [(1.0, 1.0)] * 100)
    assert 'tie_up' in sup.latched and out[-1].max() < 1.0
    assert sup.reset()[0]
    sup.set_shift_active(True)
    out = run(sup, [(1.0, 1.0)] * 100, start=1.0)
    assert not sup.latched and np.allclose(out[-1], 1.0)


@pytest.mark.parametrize(('reading', 'fragment'), [
    ((float('nan'), 0.0, 10.0), 'non-finite'), ((0.5, 0.0, 250.0), 'torque 250.000'),
    ((4.0, 0.0, 10.0), 'current (4.000, 0.000) A')])
def test_implausible_feedback_latches(reading, fragment):
    sup = SafetySupervisor()
    sup.measurement(0.0, *reading)
    assert fragment in sup.latched['sensor'] and sup.status() & Status.SENSOR_FAULT


def test_stale_feedback_latches():
    sup = SafetySupervisor(SafetyConfig(feedback_timeout_s=0.05))
    sup.measurement(0.0, 0.0, 0.0, 10.0)
    sup.check_feedback(0.04)
    assert not sup.latched
    sup.check_feedback(0.06)
    assert 'no feedback for 0.060 s' in sup.latched['feedback']


def test_bad_config_is_named():
    with pytest.raises(ValueError, match='slew_rate_a_s: must be positive'):
        SafetyConfig(slew_rate_a_s=0.0)
