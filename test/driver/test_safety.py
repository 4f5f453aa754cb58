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
    # the ramp runs at the limit over safe_ramp_time_s: 1.5 A of 2 A takes 75 % of it
    first_zero = np.flatnonzero(out[trip:, 0] == 0.0)[0]
    assert first_zero == pytest.approx(0.75 * cfg.safe_ramp_time_s / DT, abs=1.5)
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
    sup.set_shift_active(True, 1.0)
    out = run(sup, [(1.0, 1.0)] * 100, start=1.0)
    assert not sup.latched and np.allclose(out[-1], 1.0)


def test_a_shift_announcement_expires_after_its_time_left():
    sup = SafetySupervisor(SafetyConfig(tie_up_threshold_a=0.3, tie_up_time_s=0.01))
    run(sup, [(1.0, 0.0)] * 10)
    sup.set_shift_active(True, 0.01, time_left_s=0.35)   # 0.3 s handover + 0.05 s overlap
    out = run(sup, [(1.0, 1.0)] * 800, start=0.01)
    assert sup.shift_expiries == 1 and not sup.shift_active
    latched_at = (np.flatnonzero(np.diff(out[:, 1]) < 0)[0] + 1) * DT  # the ramp down starts
    # tie-up is legitimate for the announced 0.35 s, then the interlock trips within
    # tie_up_time_s
    assert 0.35 + 0.01 - 2 * DT <= latched_at <= 0.35 + 0.01 + 2 * DT
    assert 'tie_up' in sup.latched


def test_renewed_announcements_hold_and_a_silent_one_is_capped():
    cfg = SafetyConfig(max_shift_announcement_s=0.5)
    sup = SafetySupervisor(cfg)
    run(sup, [(1.0, 0.0)] * 10)
    for k in range(10):  # renewed every 0.1 s: holds for 1 s
        sup.set_shift_active(True, 0.01 + 0.1 * k, time_left_s=0.15)
        run(sup, [(1.0, 1.0)] * 100, start=0.01 + 0.1 * k)
    assert not sup.latched and sup.shift_active
    sup.set_shift_active(True, 1.1, time_left_s=0.0)  # a publisher that gives no time
    run(sup, [(1.0, 1.0)] * 600, start=1.1)
    assert sup.shift_expiries == 1 and 'tie_up' in sup.latched
    sup = SafetySupervisor(cfg)
    sup.set_shift_active(True, 0.0, time_left_s=100.0)  # capped
    run(sup, [(1.0, 1.0)] * 520)
    assert sup.shift_expiries == 1
    sup.set_shift_active(True, 0.6, time_left_s=1.0)
    sup.end_shift()  # the scheduler is gone
    assert not sup.shift_active and sup.shift_expiries == 2


def test_a_torque_reading_stuck_at_zero_while_current_flows_latches():
    sup = SafetySupervisor(SafetyConfig(torque_stuck_time_s=0.05))
    for k in range(49):
        sup.measurement(k * DT, 1.0, 0.0, 0.2)
    assert not sup.latched
    sup.measurement(0.05, 1.0, 0.0, 0.2)
    assert 'torque reads 0.200 N*m while a coil carries 1.000 A' in sup.latched['sensor']
    quiet = SafetySupervisor()  # no current: zero torque is plausible
    for k in range(200):
        quiet.measurement(k * DT, 0.01, 0.0, 0.1)
    assert not quiet.latched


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


def test_an_own_stall_is_not_counted_as_bench_silence():
    """The driver not scheduled for 0.3 s: the bench's silence counts from the stall's end."""
    sup = SafetySupervisor(SafetyConfig(feedback_timeout_s=0.05))
    sup.measurement(0.0, 0.0, 0.0, 10.0)
    for now in np.arange(0.0025, 0.0201, 0.0025):
        assert sup.check_feedback(now) is None
    assert sup.check_feedback(0.32) == pytest.approx(0.30)  # the stall, measured
    assert not sup.latched and sup.stalls == 1 and sup.longest_stall_s == pytest.approx(0.30)
    for now in np.arange(0.3225, 0.3676, 0.0025):  # a silent bench still latches, 50 ms on
        sup.check_feedback(now)
    assert not sup.latched
    sup.check_feedback(0.3725)
    assert 'no feedback for 0.052 s' in sup.latched['feedback']
    assert sup.reset()[0] and sup.stalls == 1  # a count, not a fault


def test_a_gap_shorter_than_half_the_timeout_is_no_stall():
    sup = SafetySupervisor(SafetyConfig(feedback_timeout_s=0.05))
    sup.measurement(0.0, 0.0, 0.0, 10.0)
    sup.check_feedback(0.01)
    assert sup.check_feedback(0.035) is None and sup.stalls == 0
    sup.check_feedback(0.051)
    assert 'no feedback for 0.051 s' in sup.latched['feedback']


@pytest.mark.parametrize(('settings', 'message'), [
    ({'slew_rate_a_s': 0.0}, 'slew_rate_a_s: must be positive'),
    ({'watchdog_timeout_s': float('inf')}, 'watchdog_timeout_s: must be positive and finite'),
    ({'clutch1_max_current_a': 5.0}, 'clutch1_max_current_a: 5.0 A is above the coil maximum'),
    ({'clutch2_max_current_a': 1e9}, 'clutch2_max_current_a: 1000000000.0 A is above'),
    ({'current_plausible_a': 1.5}, 'current_plausible_a: 1.5 A must be above the coil'),
])
def test_bad_config_is_named(settings, message):
    with pytest.raises(ValueError, match=message.replace('(', r'\(')):
        SafetyConfig(**settings)
