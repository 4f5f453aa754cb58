"""The driver's wait for the state of its latched e-stop input (no ROS)."""

import numpy as np

from mrfdct_ros.driver import LatchedEstopWatch, SafetySupervisor, Status


def test_start_up_lasts_the_hold_when_no_latched_publisher_is_there():
    watch = LatchedEstopWatch(started_s=10.0, hold_s=1.0)
    assert watch.holding and watch.starting
    assert watch.update(10.99) is None and watch.starting
    assert 'within estop_startup_hold_s (1.0 s)' in watch.update(11.0)
    assert not watch.holding


def test_a_latched_sample_ends_the_start_up_early():
    watch = LatchedEstopWatch(started_s=0.0, hold_s=1.0)
    watch.publisher_matched(0.2, 1)
    assert watch.starting and watch.awaiting
    assert watch.sample(0.3) == 'a latched emergency_stop was heard'
    assert not watch.holding


def test_the_start_up_waits_past_the_hold_for_a_matched_publishers_state():
    # the reader matched before the hold ended, the sample is still on its way
    watch = LatchedEstopWatch(started_s=0.0, hold_s=1.0, max_wait_s=5.0)
    watch.publisher_matched(0.9, 1)
    assert watch.update(3.0) is None and watch.starting
    assert watch.sample(3.1) is not None and not watch.holding


def test_after_start_up_a_new_publishers_missing_state_holds_until_it_arrives():
    watch = LatchedEstopWatch(started_s=0.0, hold_s=1.0)
    watch.update(1.0)
    watch.publisher_matched(7.0, 1)
    assert watch.awaiting and watch.holding and not watch.starting
    watch.sample(7.004)
    assert not watch.holding
    watch.publisher_matched(8.0, 0)  # it left: nothing to wait for
    assert not watch.holding


def test_a_publisher_that_never_sends_is_waited_for_at_most_max_wait():
    watch = LatchedEstopWatch(started_s=0.0, hold_s=1.0, max_wait_s=5.0)
    watch.publisher_matched(0.5, 1)
    assert watch.update(5.4) is None and watch.starting
    event = watch.update(5.5)
    assert 'sent no state in 5.0 s' in event and not watch.holding and watch.gave_up == 1


def test_an_asserted_stop_from_any_publisher_ends_the_start_up():
    watch = LatchedEstopWatch(started_s=0.0, hold_s=1.0)
    assert watch.asserted() == 'an emergency stop was heard'
    assert not watch.starting and watch.asserted() is None


def test_a_zero_hold_does_not_wait():
    assert not LatchedEstopWatch(started_s=0.0, hold_s=0.0).holding


def test_an_unknown_e_stop_drives_zero_and_shows_the_bit_without_latching():
    sup = SafetySupervisor()
    sup.command(0.0, 1.0, 0.0)
    sup.output(0.0)
    sup.output(0.01)
    assert sup.output_a[0] > 0.5
    sup.set_estop_unknown(True)
    assert sup.safe_state and sup.status() & Status.EMERGENCY_STOP
    for k in range(2, 200):
        sup.command(k * 0.001, 1.0, 0.0)
        out = sup.output(k * 0.001)
    assert np.all(out == 0.0) and not sup.latched
    assert sup.reset()[0] and sup.estop_unknown  # an input, not a fault
    sup.set_estop_unknown(False)
    sup.command(0.3, 1.0, 0.0)
    sup.output(0.3)
    assert sup.output(0.31)[0] > 0.0 and not sup.status() & Status.EMERGENCY_STOP
