"""ShiftScheduler on its sample clock: states, shares during a shift, cancel, refusals."""

import math

import pytest

from mrfdct_ros.control import references as refs
from mrfdct_ros.control.scheduler import (
    STATE_DOWNSHIFTING,
    STATE_FAULT,
    STATE_GEAR_1,
    STATE_GEAR_2,
    STATE_UPSHIFTING,
    ActiveShift,
    Scenario,
    ScenarioError,
    Segment,
    ShiftScheduler,
)
from mrfdct_ros.control.shift import ShiftMonitor

DT = 2.0**-10  # exact sample times: a handover ends exactly on a sample


def cosine(s):
    return (1 - math.cos(math.pi * s)) / 2


def test_an_upshift_hands_the_idle_torque_from_clutch_1_to_2():
    sched = ShiftScheduler(dt_s=DT, idle_torque_nm=30.0)
    assert (sched.state, sched.target_gear, sched.gear) == (STATE_GEAR_1, 1, 1)
    reference, events = sched.reference(0.0)
    assert (reference.gear, reference.torque, reference.clutch1, reference.clutch2) == \
        (1, (30.0, 0.0, 0.0), (30.0, 0.0, 0.0), (0.0, 0.0, 0.0)) and events == {}
    handover = 256 * DT
    shift = sched.start_shift(2, handover, 'cosine', 0.0)
    assert (sched.state, sched.target_gear) == (STATE_UPSHIFTING, 2)
    assert (shift.start_s, shift.handover_s, shift.profile, shift.upshift) == \
        (0.0, handover, 'cosine', True)
    for k in (64, 128, 192):
        t = k * DT
        reference, events = sched.reference(t)
        phi = cosine(k / 256)
        assert reference.clutch2[0] == pytest.approx(phi * 30.0)
        assert reference.clutch1[0] == pytest.approx((1 - phi) * 30.0)
        rate = math.pi / 2 * math.sin(math.pi * k / 256) / handover * 30.0
        assert reference.clutch2[1] == pytest.approx(rate)
        assert reference.clutch1[1] == pytest.approx(-rate)
        assert sched.shift_time_left_s(t) == pytest.approx(handover - t)
        assert sched.progress(t) == pytest.approx(k / 256) and events == {}
        sched.observe(reference, 30.0)
    reference, events = sched.reference(handover)
    figures = events['shift_done']
    assert figures['shift_time_s'] == handover and figures['cancelled'] is False
    assert figures['final_gear'] == 2 and sched.gear == 2 and sched.shift is None
    assert sched.finished_shifts == [figures] and (sched.state, sched.target_gear) == \
        (STATE_GEAR_2, 2)
    assert sched.progress(handover) == 0.0
    # the monitor saw the three observed samples: the shares add up, no violations
    assert figures['torque_hole_violations'] == 0 and figures['tie_up_violations'] == 0
    reference, _ = sched.reference(handover + DT)
    assert (reference.gear, reference.clutch1, reference.clutch2) == \
        (2, (0.0, 0.0, 0.0), (30.0, 0.0, 0.0))


def test_a_downshift_hands_back_and_a_cancel_runs_the_handover_back():
    sched = ShiftScheduler(dt_s=DT, gear=2, idle_torque_nm=40.0)
    assert sched.state == STATE_GEAR_2
    handover = 200 * DT
    sched.start_shift(1, handover, 'linear', 1.0)
    assert (sched.state, sched.target_gear) == (STATE_DOWNSHIFTING, 1)
    reference, _ = sched.reference(1.0 + 50 * DT)  # a quarter: clutch 1 has 25 %
    assert reference.clutch1[0] == pytest.approx(10.0)
    assert reference.clutch2[0] == pytest.approx(30.0)
    assert reference.clutch1[1] == pytest.approx(40.0 / handover)
    sched.cancel_shift(1.0 + 50 * DT)
    sched.cancel_shift(1.0 + 60 * DT)  # a second cancel changes nothing
    assert sched.shift.cancelled_at_s == 1.0 + 50 * DT
    assert sched.shift.origin_progress == pytest.approx(0.25)
    reference, _ = sched.reference(1.0 + 70 * DT)  # 20 samples back: 15 %
    assert sched.progress(1.0 + 70 * DT) == pytest.approx(0.15)
    assert reference.clutch1[0] == pytest.approx(6.0)
    assert reference.clutch1[1] == pytest.approx(-40.0 / handover)  # running backwards
    assert sched.shift_time_left_s(1.0 + 70 * DT) == pytest.approx(0.15 * handover)
    reference, events = sched.reference(1.0 + 100 * DT)  # back at the start
    figures = events['shift_done']
    assert figures['cancelled'] is True and figures['final_gear'] == 2 and sched.gear == 2
    assert figures['shift_time_s'] == pytest.approx(100 * DT)
    assert reference.clutch2[0] == pytest.approx(40.0) and reference.clutch1[0] == 0.0


def test_active_shift_progress_and_time_left():
    shift = ActiveShift(start_s=2.0, handover_s=0.5, profile='linear', upshift=True,
                        monitor=ShiftMonitor(DT))
    assert [shift.progress(t) for t in (1.0, 2.0, 2.25, 2.5, 3.0)] == \
        [0.0, 0.0, 0.5, 1.0, 1.0]
    assert shift.time_left_s(2.125) == pytest.approx(0.375)
    shift.cancelled_at_s, shift.origin_progress = 2.25, 0.5
    assert [shift.progress(t) for t in (2.25, 2.375, 2.5, 3.0)] == \
        pytest.approx([0.5, 0.25, 0.0, 0.0])
    assert shift.time_left_s(2.375) == pytest.approx(0.125)


@pytest.mark.parametrize(('args', 'message'), [
    ((3, 0.3, 'cosine'), 'target gear 3 is not 1 or 2'),
    ((2, 0.3, 'jerk'), "profile 'jerk' is not one of"),
    ((2, 0.0, 'cosine'), 'handover time 0.0 s must be positive'),
    ((2, float('nan'), 'cosine'), 'handover time nan s must be positive'),
    ((1, 0.3, 'cosine'), 'gear 1 is already engaged'),
])
def test_a_shift_that_cannot_run_is_refused_by_name(args, message):
    sched = ShiftScheduler(dt_s=DT)
    with pytest.raises(ScenarioError, match=message):
        sched.start_shift(*args, 0.0)
    assert sched.shift is None and sched.state == STATE_GEAR_1


def test_one_shift_at_a_time_and_no_scenario_during_it():
    sched = ShiftScheduler(dt_s=DT)
    sched.start_shift(2, 0.3, 'cosine', 0.0)
    with pytest.raises(ScenarioError, match='^a shift is already under way$'):
        sched.start_shift(2, 0.3, 'cosine', 0.1)
    scenario = Scenario('s', [Segment(1.0, 1, refs.Constant(5.0))])
    with pytest.raises(ScenarioError, match='^a shift is under way$'):
        sched.start_scenario(scenario, 0.1)
    sched.fault = True
    assert sched.state == STATE_FAULT


def test_a_scenario_plays_its_segments_then_holds_its_last_torque():
    sched = ShiftScheduler(dt_s=DT, idle_torque_nm=20.0)
    scenario = Scenario('steps', [Segment(256 * DT, 1, refs.Constant(10.0)),
                                  Segment(256 * DT, 1, refs.Ramp(10.0, 30.0, 80.0))])
    with pytest.raises(ScenarioError, match='starts in gear 1; gear 2 is engaged'):
        ShiftScheduler(dt_s=DT, gear=2).start_scenario(scenario, 0.0)
    sched.start_scenario(scenario, 1.0)
    assert sched.reference(1.0 + 100 * DT)[0].torque == (10.0, 0.0, 0.0)
    value, rate, _ = sched.reference(1.0 + 384 * DT)[0].torque  # 128 samples into the ramp
    assert value == pytest.approx(10.0 + 80.0 * 128 * DT) and rate == 80.0
    last = sched.reference(1.0 + 511 * DT)[0].torque[0]  # the last sample of the ramp
    assert last == pytest.approx(10.0 + 80.0 * 255 * DT)
    reference, events = sched.reference(1.0 + 512 * DT)
    assert events == {'scenario_done': 'steps'} and sched.scenario is None
    assert reference.torque == (last, 0.0, 0.0)  # the last total, held
    assert sched.reference(5.0)[0].torque == (last, 0.0, 0.0)
    sched.start_scenario(scenario, 6.0)
    sched.reference(6.0 + 300 * DT)
    sched.stop_scenario(6.0 + 300 * DT)
    held = sched.reference(7.0)[0].torque[0]
    assert held == pytest.approx(10.0 + 80.0 * 44 * DT)


def test_a_scenario_segment_with_a_shift_starts_it_at_the_segments_start():
    sched = ShiftScheduler(dt_s=DT)
    hold = refs.Constant(30.0)
    scenario = Scenario('up', [Segment(128 * DT, 1, hold),
                               Segment(256 * DT, 1, hold, shift_to=2, handover_s=256 * DT,
                                       profile='linear')])
    sched.start_scenario(scenario, 0.0)
    sched.reference(100 * DT)
    reference, _ = sched.reference(192 * DT)  # 64 samples into the shift segment
    assert sched.shift.start_s == 128 * DT and sched.shift.profile == 'linear'
    assert reference.clutch2[0] == pytest.approx(30.0 * 64 / 256)
