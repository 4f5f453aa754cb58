"""The realtime plant's sample schedule (mrfdct_ros.plant.schedule), no ROS."""

import pytest

from mrfdct_ros.plant.schedule import SampleSchedule

DT = 0.002


def started(first_tick_late_s, scheduled_s=100.0):
    """A schedule whose first tick was scheduled at scheduled_s and ran first_tick_late_s late."""
    schedule = SampleSchedule(DT)
    now = scheduled_s + first_tick_late_s
    # the timer's next call is one period after the scheduled time of this one
    late = schedule.start(now, scheduled_s + DT - now)
    assert late == pytest.approx(first_tick_late_s)
    return schedule


@pytest.mark.parametrize('later_ticks_late_s', [0.00002, 0.0002, 0.0009])
def test_each_tick_makes_its_own_sample_due_whatever_the_first_tick_ran_late(later_ticks_late_s):
    # The first tick 0.9 ms late, later ones less: taken from the first tick's run time, the
    # origin made every later tick find nothing due and the next one two samples.
    schedule = started(0.0009)
    step = 0
    for n in range(1, 200):
        due = schedule.due(100.0 + n * DT + later_ticks_late_s, step)
        assert due == 1, (n, due)
        step += due


def test_a_stall_makes_the_missed_samples_due_at_once():
    schedule = started(0.0003)
    assert schedule.due(100.0 + 10 * DT + 0.0001, 0) == 10
    assert schedule.due(100.0 + 10 * DT - 0.0001, 0) == 9   # the tenth not yet


def test_steps_before_and_wall_time_count_from_the_scheduled_first_tick():
    schedule = started(0.0015)
    assert schedule.wall_time(5 * DT) == pytest.approx(100.0 + 5 * DT)
    assert schedule.steps_before(100.0 + 3.5 * DT, 0) == 4     # samples 0..3 fall due before
    assert schedule.steps_before(100.0 + 3.5 * DT, 6) == 0     # never negative


def test_a_next_call_beyond_a_period_counts_the_first_tick_on_time():
    schedule = SampleSchedule(DT)
    assert schedule.start(50.0, DT * 1.5) == 0.0
    assert schedule.origin_s == 50.0


def test_before_the_first_tick_nothing_is_due_and_the_period_must_be_positive():
    schedule = SampleSchedule(DT)
    assert not schedule.started and schedule.due(1e9, 0) == 0
    with pytest.raises(RuntimeError, match='not started'):
        schedule.wall_time(0.0)
    with pytest.raises(ValueError, match='sample_time_s: 0.0 is not a positive period'):
        SampleSchedule(0.0)
