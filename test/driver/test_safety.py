"""Safety supervisor logic without ROS: limits, slew, watchdog, e-stop, tie-up, plausibility."""

import re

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
    ({'current_plausible_a': 2.0}, 'current_plausible_a: 2.0 A must be above the coil'),
    ({'torque_stuck_current_a': 2.0}, 'torque_stuck_current_a: 2.0 A must be below the coil '
     'maximum 2.0 A'),
])
def test_bad_config_is_named(settings, message):
    with pytest.raises(ValueError, match=message.replace('(', r'\(')):
        SafetyConfig(**settings)


@pytest.mark.parametrize(('latched', 'watchdog', 'limited', 'bits'), [
    ((), False, False, Status.OK),
    ((), True, False, Status.WATCHDOG),
    (('emergency_stop',), False, False, Status.EMERGENCY_STOP),
    (('tie_up',), False, False, Status.TIE_UP),
    (('sensor',), False, False, Status.SENSOR_FAULT),
    (('feedback',), False, False, Status.SENSOR_FAULT),
    (('command',), False, False, Status.SENSOR_FAULT),
    ((), False, True, Status.CURRENT_LIMITED),
    (('emergency_stop', 'tie_up', 'feedback'), True, True,
     Status.WATCHDOG | Status.EMERGENCY_STOP | Status.TIE_UP | Status.SENSOR_FAULT
     | Status.CURRENT_LIMITED),
    (('tie_up', 'sensor'), True, False, Status.WATCHDOG | Status.TIE_UP | Status.SENSOR_FAULT),
])
def test_each_condition_sets_exactly_its_status_bits(latched, watchdog, limited, bits):
    sup = SafetySupervisor()
    for kind in latched:
        sup.latch(kind, f'{kind} for the test')
    sup.watchdog_active, sup.limited = watchdog, limited
    assert sup.status() == bits


def test_the_status_bits_are_the_message_constants():
    msg = pytest.importorskip('mrfdct_interfaces.msg')
    for name in ('OK', 'WATCHDOG', 'EMERGENCY_STOP', 'TIE_UP', 'SENSOR_FAULT',
                 'CURRENT_LIMITED'):
        assert getattr(Status, name) == getattr(msg.BenchMeasurement, f'STATUS_{name}')


def test_a_stuck_reading_late_in_a_run_still_waits_its_time():
    """The stuck time counts from when the reading stuck, not from the run's start."""
    sup = SafetySupervisor(SafetyConfig(torque_stuck_time_s=0.05))
    start = 10.0
    for k in range(49):
        sup.measurement(start + k * DT, 1.0, 0.0, 0.2)
    assert not sup.latched
    sup.measurement(start + 0.05, 1.0, 0.0, 0.2)
    assert 'sensor' in sup.latched


def test_stalls_and_watchdog_trips_are_counted_each_time():
    sup = SafetySupervisor(SafetyConfig(feedback_timeout_s=0.05))
    sup.measurement(0.0, 0.0, 0.0, 10.0)
    sup.check_feedback(0.0)
    assert sup.check_feedback(0.026) == pytest.approx(0.026)  # just over half the timeout
    sup.measurement(0.027, 0.0, 0.0, 10.0)
    assert sup.check_feedback(0.060) == pytest.approx(0.034)
    assert sup.stalls == 2 and sup.longest_stall_s == pytest.approx(0.034) and not sup.latched
    cfg = SafetyConfig(watchdog_timeout_s=0.05)
    sup = SafetySupervisor(cfg)
    start = 0.0
    for trip in (1, 2, 3):
        run(sup, [(1.0, 0.0)] * 20 + [None] * 80, start=start)
        start += 0.1
        assert sup.watchdog_trips == trip


def test_a_fresh_supervisor_is_disarmed_quiet_and_outputs_zero():
    sup = SafetySupervisor()
    assert sup.status() == Status.OK
    assert sup.shift_active is False and sup.estop_asserted is False
    assert sup.check_feedback(0.0) is None and not sup.latched  # no feedback yet: no silence
    out = sup.output(0.0)
    assert out.shape == (2,) and np.all(out == 0.0) and not sup.latched
    assert sup.reset() == (True, 'no faults to clear')


def test_a_non_finite_command_latches_and_is_not_taken():
    sup = SafetySupervisor()
    run(sup, [(1.0, 0.0)] * 20)
    sup.command(0.02, float('nan'), 0.0)
    assert sup.latched['command'] == 'non-finite current command [nan, 0.0]'
    assert sup.status() & Status.SENSOR_FAULT and sup.command_a.tolist() == [1.0, 0.0]
    sup.set_emergency_stop(True)
    assert sup.latched['emergency_stop'] == 'emergency stop asserted'


def test_the_slew_limits_a_fall_as_a_rise():
    sup = SafetySupervisor(SafetyConfig(slew_rate_a_s=100.0))
    run(sup, [(1.5, 0.0)] * 40)
    out = run(sup, [(0.0, 0.0)] * 40, start=0.04)
    assert np.allclose(np.diff(out[:, 0])[:14], -0.1)  # 100 A/s * 1 ms
    assert out[-1, 0] == 0.0


def test_a_tie_up_latches_at_its_time_exactly_and_names_both_currents():
    step = 2.0**-10  # times exact in binary, so "exactly at the hold time" is exact
    sup = SafetySupervisor(SafetyConfig(tie_up_time_s=8 * step, slew_rate_a_s=1e6))
    for k in range(9):  # over the threshold from the second step on: 7 steps
        sup.command(k * step, 1.0, 0.5)
        sup.output(k * step)
    assert not sup.latched
    sup.command(9 * step, 1.0, 0.5)
    sup.output(9 * step)  # 8 steps: the hold time, exactly
    assert sup.latched['tie_up'] == ('both clutches above 0.3 A outside a shift '
                                     '(1.000, 0.500) A')


def test_the_stuck_sensor_reason_says_for_how_long():
    sup = SafetySupervisor(SafetyConfig(torque_stuck_time_s=0.05))
    for k in range(60):
        sup.measurement(3.0 + k * DT, 1.0, 0.0, 0.2)
    assert re.fullmatch(r'torque reads 0\.200 N\*m while a coil carries 1\.000 A \(for '
                        r'0\.05[01] s\): sensor or calibration dead', sup.latched['sensor'])


def test_the_limits_are_inclusive():
    """A reading exactly at a limit is plausible; a command exactly at the timeout is on time."""
    cfg = SafetyConfig()
    sup = SafetySupervisor(cfg)
    sup.measurement(0.0, 0.0, 0.0, cfg.torque_limit_nm)
    sup.measurement(0.001, cfg.current_plausible_a, 0.0, 10.0)
    assert not sup.latched, sup.latched
    for current_a, torque_nm in ((cfg.torque_stuck_current_a, 0.2), (1.0, cfg.torque_stuck_nm)):
        sup = SafetySupervisor(cfg)  # exactly at the stuck current, or at the stuck torque
        for k in range(200):
            sup.measurement(k * DT, current_a, 0.0, torque_nm)
        assert not sup.latched, (current_a, torque_nm, sup.latched)
    sup = SafetySupervisor(SafetyConfig(tie_up_threshold_a=0.3, slew_rate_a_s=1e6))
    run(sup, [(0.3, 0.3)] * 100)  # both exactly at the tie-up threshold
    assert not sup.latched
    sup = SafetySupervisor(SafetyConfig(watchdog_timeout_s=0.05, feedback_timeout_s=0.05))
    sup.command(0.0, 1.0, 0.0)
    sup.output(0.0)
    sup.output(0.05)
    assert not sup.watchdog_active
    sup.measurement(0.0, 0.0, 0.0, 10.0)
    for now in (0.02, 0.04, 0.05):
        sup.check_feedback(now)
    assert 'feedback' not in sup.latched


def test_an_announcement_without_its_time_left_holds_for_the_cap():
    sup = SafetySupervisor(SafetyConfig(max_shift_announcement_s=2.0))
    sup.set_shift_active(True, 1.0)
    assert sup.shift_until_s == pytest.approx(3.0)
    sup.output(3.0)
    assert sup.shift_active  # until the end, inclusive
    sup.output(3.001)
    assert not sup.shift_active and sup.shift_expiries == 1
    sup.set_shift_active(True, 4.0, time_left_s=0.5)
    sup.set_shift_active(False, 4.1)  # the shift ended: no announcement left to expire
    sup.output(4.2)
    assert not sup.shift_active and sup.shift_until_s is None and sup.shift_expiries == 1


def test_a_stuck_reading_that_recovers_and_sticks_again_counts_afresh():
    sup = SafetySupervisor(SafetyConfig(torque_stuck_time_s=0.05))
    for k in range(40):
        sup.measurement(k * DT, 1.0, 0.0, 0.2)
    sup.measurement(0.040, 1.0, 0.0, 30.0)  # torque back: the count restarts
    for k in range(41, 90):
        sup.measurement(k * DT, 1.0, 0.0, 0.2)
    assert not sup.latched
    sup.measurement(0.092, 1.0, 0.0, 0.2)  # 51 ms since it stuck again
    assert 'sensor' in sup.latched


def test_the_interlock_and_status_after_a_watchdog_recovery():
    cfg = SafetyConfig(watchdog_timeout_s=0.05, tie_up_time_s=0.01, slew_rate_a_s=1e6)
    sup = SafetySupervisor(cfg)
    run(sup, [(1.0, 0.0)] * 10 + [None] * 100)
    assert sup.watchdog_active and sup.status() == Status.WATCHDOG  # not CURRENT_LIMITED
    run(sup, [(1.0, 1.0)] * 30, start=0.2)  # the commands return, both clutches on
    assert not sup.watchdog_active and 'tie_up' in sup.latched
