"""Plant and driver as separate processes over DDS (localhost), started as `ros2 run` would."""

import math
import threading
import time

import numpy as np
import pytest
from helpers.graph import (
    PATIENT_DRIVER,
    PATIENT_PLANT,
    REALTIME_SETUP,
    WAITING_PACE,
    Graph,
    realtime_test_thread,
)
from scipy.stats import theilslopes

rclpy = pytest.importorskip('rclpy')
from mrfdct_interfaces.msg import (  # noqa: E402
    BenchMeasurement,
    ClutchCurrents,
    GearState,
    PlantTruth,
)
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from mrfdct_ros.demo.client import RECORD_QOS  # noqa: E402
from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS  # noqa: E402

STATUS = BenchMeasurement


class ScriptedController:
    """Answers each measurement k with command(k) (a callable) until stop_at.

    It starts answering only once its subscriptions and publisher have matched the nodes
    (a lockstep plant waits at step 0 until then), so no sample is missed. Its subscriptions
    keep every sample of a run, however far this process falls behind.
    """

    def __init__(self, graph, command, stop_after=None, answer_within_s=None):
        """answer_within_s: answer only measurements stamped within this long of now.

        For a realtime plant, whose stamps are wall time: behind a stall of this process the
        backlog is read but not answered, as the torque controller acts on the newest
        measurement only. Answered, it reached the driver seconds late and was refused.
        """
        self.command, self.stop_after = command, stop_after
        self.answer_within_ns = None if answer_within_s is None else int(answer_within_s * 1e9)
        self.answered = 0
        self.last_answered = None
        self.measurements, self.truth = [], []
        self.newest_watchdog = -1  # sample index of the newest measurement with the bit
        self.pub = graph.node.create_publisher(ClutchCurrents, '/bench/current_command',
                                               STREAM_QOS)
        self.subs = [
            graph.node.create_subscription(BenchMeasurement, '/bench/measurement', self._on,
                                           RECORD_QOS),
            graph.node.create_subscription(PlantTruth, '/bench/truth', self._on_truth,
                                           RECORD_QOS)]
        self.ready = False

    def _matched(self):
        if not self.ready:
            self.ready = all(s.get_publisher_count() > 0 for s in self.subs) and \
                self.pub.get_subscription_count() > 0
        return self.ready

    def _on_truth(self, msg):
        if self._matched():
            self.truth.append(msg)

    def _on(self, msg):
        if not self._matched():
            return
        self.measurements.append(msg)
        k = msg.sample_index
        if msg.status & STATUS.STATUS_WATCHDOG:
            self.newest_watchdog = k
        if self.answer_within_ns is not None and time.time_ns() - (
                msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) > \
                self.answer_within_ns:
            return
        if self.stop_after is None or self.answered < self.stop_after:
            self.answered += 1
            self.last_answered = k
            c1, c2 = self.command(k)
            self.pub.publish(ClutchCurrents(sample_index=k, clutch1_current_a=c1,
                                            clutch2_current_a=c2))

    def last_index(self):
        return self.measurements[-1].sample_index if self.measurements else -1


@pytest.fixture
def graph(ros_env, tmp_path):
    graphs = []

    def make(plant_params=None, driver_params=None):
        # The test is the controller: patient lockstep unless a test sets its own timeouts.
        g = Graph(ros_env, tmp_path)
        g.start('plant', 'plant', params_files=['plant.yaml'],
                params={**PATIENT_PLANT, **(plant_params or {})})
        g.start('driver', 'driver', params_files=['driver.yaml'],
                params={**PATIENT_DRIVER, **(driver_params or {})})
        graphs.append(g)
        return g

    yield make
    for g in graphs:
        logs = g.logs()
        codes = g.close()
        assert all(c in (0, -2) for c in codes), f'exit codes {codes}\n{logs}'


def step_input(k):
    return (1.2 if k >= 50 else 0.0), 0.0


def test_command_reaches_the_plant_and_torque_comes_back(graph):
    g = graph()
    ctl = ScriptedController(g, step_input)
    assert g.spin_until(lambda: ctl.last_index() >= 600, 60), g.logs()
    by_index = {m.sample_index: m for m in ctl.measurements}
    assert list(by_index) == list(range(len(by_index)))  # every step, in order
    idle, loaded = by_index[40].output_torque_nm, by_index[600].output_torque_nm
    assert 0.0 < idle < 4.0            # the idle drag (paper_bench: 1.1 N*m)
    assert loaded > idle + 30.0        # 1.2 A on clutch 1 in gear 1
    assert by_index[600].clutch1_current_a == pytest.approx(1.2, abs=0.1)
    assert by_index[600].header.stamp.nanosec == 600 * 1_000_000  # sample clock in lockstep
    faults = ~STATUS.STATUS_CURRENT_LIMITED
    assert all(m.status & faults == 0 for m in ctl.measurements)
    # the 0 -> 1.2 A step is slew-limited (400 A/s) for a few steps, and reported
    limited = [m.sample_index for m in ctl.measurements
               if m.status & STATUS.STATUS_CURRENT_LIMITED]
    assert limited and 50 < limited[0] <= 53 and len(limited) <= 5


def run_lockstep(env, log_dir, steps):
    g = Graph(env, log_dir)
    try:
        g.start('plant', 'plant', params_files=['plant.yaml'], params=PATIENT_PLANT)
        g.start('driver', 'driver', params_files=['driver.yaml'], params=PATIENT_DRIVER)
        ctl = ScriptedController(g, lambda k: (0.8 + 0.6 * math.sin(k / 40.0) if k > 20
                                               else 0.0, 0.3 if k > 300 else 0.0))
        assert g.spin_until(lambda: ctl.last_index() >= steps, 60), g.logs()
        # a lockstep plant offers a waiting step again: one sample per index, the first copy
        first = {}
        for m in ctl.measurements:
            first.setdefault(m.sample_index, m)
        return [(k, m.clutch1_current_a, m.clutch2_current_a, m.output_torque_nm)
                for k, m in sorted(first.items()) if k <= steps]
    finally:
        g.close()  # the next run must not hear this one


def test_lockstep_runs_with_the_same_seed_are_identical(ros_env, tmp_path):
    first = run_lockstep(ros_env, tmp_path, 500)
    second = run_lockstep(ros_env, tmp_path, 500)
    assert len(first) == 501
    assert first == second


def final_truth(ctl, key):
    return getattr(ctl.truth[-1], key)


def test_realtime_sample_clock_keeps_to_the_wall_clock(graph):
    # As the README's real-time set-up runs a realtime plant: SCHED_FIFO where permitted (else
    # a warning). On the normal scheduler, beside the other test sessions, the plant got too
    # little CPU to keep up at all: its sample clock lost 4.2 s in 4.4 s (a fresh-clone run).
    g = graph(plant_params={'clock_mode': 'realtime', 'publish_truth': False,
                            **REALTIME_SETUP})
    seen = []
    g.node.create_subscription(BenchMeasurement, '/bench/raw_measurement',
                               lambda m: seen.append((time.monotonic(), m)), 100)
    # The wall time of a sample is taken in this thread: on the normal scheduler beside the
    # other test sessions it received late enough to trace a slope of 0.133 s/s (C1I3).
    with realtime_test_thread():
        assert g.spin_until(lambda: len(seen) > 10, 60), g.logs()
        assert g.spin_until(lambda: seen[-1][0] - seen[10][0] > 4.0, 30), g.logs()
    # Python timers overrun a 1 kHz period (one step per tick ran at ~0.6x); the plant steps
    # by elapsed time instead. Each sample's wall time less its sample time is its delivery
    # lag plus the clocks' offset, so the least of them per half second (the sample that came
    # quickest) traces the offset; a sample clock off the wall clock makes it drift. A
    # fresh-clone run's comparison of just two samples, the first of them delivered late, was
    # off by 23 %; one comparing the first and the last second alone failed when this process
    # got every sample of one second 0.35 s late (idle). The Theil-Sen slope of the eight
    # minima holds against two such windows, and a plant 15 % slow still fails it (0.15 s/s).
    wall = np.array([t for t, _ in seen[10:]])
    offset = wall - np.array([m.sample_index for _, m in seen[10:]]) * 1e-3
    window = np.minimum(((wall - wall[0]) / 0.5).astype(int), 7)
    starts = [w for w in range(8) if np.any(window == w)]  # none empty unless a stall
    least = np.array([offset[window == w].min() for w in starts])
    slope = theilslopes(least, 0.5 * np.array(starts))[0]
    # the bound of 0.3 s in 4 s that the two-window version had, as a rate
    assert abs(slope) < 0.075, (slope, least - least[0], wall[-1] - wall[0], g.logs())
    stamps_ns = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                          for _, m in seen[10:]])
    index = np.array([m.sample_index for _, m in seen[10:]])
    np.testing.assert_array_equal(np.diff(stamps_ns), np.diff(index) * 1_000_000)


@pytest.mark.parametrize('clock_mode', ['lockstep', 'realtime'])
def test_watchdog_ramps_the_currents_to_zero(graph, clock_mode):
    # This test's scripted controller shares its process with the recorders, so under load
    # it can lag; generous timeouts keep the takeover from starting before the commands stop.
    # The takeover waits 3 s of wall time: a stall of this process before its last answer
    # must not start it early (1 s was seen to be too short with two CPU burners).
    # Realtime: plant and driver as the README's real-time set-up runs them, SCHED_FIFO where
    # permitted. On the normal scheduler beside the other test sessions, the first flagged
    # sample came 70 samples after this process's last answer (bound 150; a fresh-clone run).
    realtime = REALTIME_SETUP if clock_mode == 'realtime' else {}
    g = graph(plant_params={'clock_mode': clock_mode, 'lockstep_timeout_s': 10.0, **realtime},
              driver_params={'lockstep_command_timeout_s': 3.0, 'watchdog_timeout_s': 0.2,
                             **realtime})
    ctl = ScriptedController(g, lambda k: (1.5, 0.0))
    # Stop answering only once the coil really carries the current: in realtime a late
    # start (this process's subscriptions matched before the driver heard its publisher,
    # or a stalled DDS write) once let all of a fixed 300 answers go unheard (coil at 0 A).
    # This thread answers the steps: on the normal scheduler beside the other test sessions
    # its answer to the last lockstep step once came after the driver's 3 s takeover (the
    # first flagged sample was stopped + 1; a fresh-clone run, C1I3).
    with realtime_test_thread():
        assert until_loaded(g, ctl, lambda: ctl.answered >= 300 and ctl.truth and
                            ctl.truth[-1].clutch1_coil_current_a > 1.3, 60), g.logs()
        ctl.stop_after = ctl.answered  # no more commands from here
        stopped = ctl.last_answered
    # No more commands. Lockstep: the sample clock stops, so after lockstep_command_timeout_s
    # of wall time the driver answers the waiting step itself; realtime: after
    # watchdog_timeout_s (here 200 ms) of samples.
    # This process may trail the driver by more than the 200 samples (a loaded run saw the
    # driver's watchdog in its log, but not yet the flagged samples): wait for them.
    assert g.spin_until(lambda: ctl.last_index() >= stopped + 400 and
                        ctl.newest_watchdog > stopped, 60), g.logs()
    assert max(t.clutch1_coil_current_a for t in ctl.truth) > 1.3
    after = [m.sample_index for m in ctl.measurements
             if m.status & STATUS.STATUS_WATCHDOG and m.sample_index > stopped]
    assert after, g.logs()
    if clock_mode == 'lockstep':
        assert after[0] == stopped + 2
        assert not any(m.status & STATUS.STATUS_WATCHDOG for m in ctl.measurements
                       if m.sample_index <= stopped)
    else:
        assert after[0] >= stopped + 150  # 200 samples, less what was in flight
    assert g.spin_until(lambda: ctl.truth[-1].clutch1_coil_current_a < 0.02, 10)
    assert 'watchdog' in g.logs()


def until_loaded(g, ctl, loaded, timeout, resets=3):
    """Spin until loaded(); a feedback fault latched on the way is reset (at most `resets`).

    The set-up of a test, not what it checks: a realtime plant stalled for 4 s once (one
    CPU burner, fresh-clone run), the driver rightly latched 'no plant sample for 1.5 s',
    and the coil never carried the current the test waited for. The reset is the operator's
    step; the faults it cleared are printed.
    """
    watch = _FaultWatch(ctl)
    reset = None
    deadline = time.monotonic() + timeout
    while True:
        if not g.spin_until(lambda: watch.faulted() or loaded(),
                            max(deadline - time.monotonic(), 0)):
            return False
        if loaded():
            return True
        if resets == 0:
            return False
        resets -= 1
        watch.disarm()
        reset = reset or g.node.create_client(Trigger, '/bench/driver/reset')
        response = g.call(reset, Trigger.Request())
        print(f'[set-up] a fault latched before the test proper, reset: {response.message}')


class _FaultWatch:
    """Reads a ScriptedController's new measurements for the sensor/feedback fault bit."""

    def __init__(self, ctl):
        self.ctl = ctl
        self.read = 0        # measurements looked at so far
        self.armed = True    # after a reset: armed again by the first unflagged sample

    def disarm(self):
        """Samples measured before a reset may still be on their way with the bit."""
        self.armed = False

    def faulted(self) -> bool:
        fresh = self.ctl.measurements[self.read:]
        self.read += len(fresh)
        for m in fresh:
            flagged = bool(m.status & STATUS.STATUS_SENSOR_FAULT)
            if self.armed and flagged:
                return True
            self.armed = self.armed or not flagged
        return False


def test_emergency_stop_latches_until_reset(graph):
    g = graph()
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    estop = g.node.create_publisher(Bool, '/bench/emergency_stop', LATCHED_QOS)
    estop.publish(Bool(data=False))  # an e-stop node's released state
    reset = g.node.create_client(Trigger, '/bench/driver/reset')
    assert g.spin_until(lambda: ctl.last_index() >= 200, 60), g.logs()
    assert ctl.truth[-1].clutch1_coil_current_a > 0.9
    estop.publish(Bool(data=True))
    assert g.spin_until(lambda: ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP, 30)
    mark = ctl.last_index()
    assert g.spin_until(lambda: ctl.last_index() >= mark + 300, 60)
    assert final_truth(ctl, 'clutch1_coil_current_a') < 0.02  # commands still say 1.0 A
    response = g.call(reset, Trigger.Request())
    assert not response.success and 'still asserted' in response.message
    estop.publish(Bool(data=False))
    g.spin_until(lambda: False, 0.3)
    assert g.spin_until(lambda: ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP, 1)
    received = len(ctl.measurements)
    response = g.call(reset, Trigger.Request())
    assert response.success, response.message
    # The samples measured before the reset may still be on their way to this process (a
    # backlog of more than 10 was seen): the reset shows as the first unflagged one after it.
    assert g.spin_until(lambda: any(not m.status & STATUS.STATUS_EMERGENCY_STOP
                                    for m in ctl.measurements[received:]), 30), g.logs()
    mark = next(m.sample_index for m in ctl.measurements[received:]
                if not m.status & STATUS.STATUS_EMERGENCY_STOP)
    assert g.spin_until(lambda: ctl.last_index() >= mark + 300, 60)
    # After it the latch is gone and the status is OK, except where this process stalled for
    # longer than the driver's lockstep command timeout (0.25 s): then the driver takes over
    # for a sample or two and flags the watchdog, as it should (seen once in a full run, as
    # the very last sample).
    after = [m.status for m in ctl.measurements if m.sample_index >= mark]
    assert len(after) > 250
    flagged = [(m.sample_index, m.status) for m in ctl.measurements
               if m.sample_index >= mark and m.status & STATUS.STATUS_EMERGENCY_STOP]
    assert not flagged, (mark, flagged[:3], len(flagged), g.logs())
    assert sum(status == STATUS.STATUS_OK for status in after) >= 0.95 * len(after), after
    assert final_truth(ctl, 'clutch1_coil_current_a') > 0.9


def test_a_latched_e_stop_publisher_without_a_state_counts_as_asserted_for_a_while(graph):
    # a latched publisher whose state has not arrived may be an asserted e-stop on its way.
    # The wait is wall time, the coil's decay sample time: with a 1 s wait a loaded run's
    # loop (this test process answers every step) stepped too few samples for the current to
    # fall below 0.02 A before the wait ended and the current rose again.
    g = graph(driver_params={'estop_state_max_wait_s': 4.0})
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 200, 60), g.logs()
    assert ctl.truth[-1].clutch1_coil_current_a > 0.9
    g.node.create_publisher(Bool, '/bench/emergency_stop', LATCHED_QOS)  # it never publishes
    assert g.spin_until(lambda: ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP,
                        30), g.logs()
    asserted_at = ctl.last_index()
    assert g.spin_until(lambda: ctl.truth[-1].clutch1_coil_current_a < 0.02, 30), (
        f'{ctl.last_index() - asserted_at} samples since the e-stop bit, coil '
        f'{ctl.truth[-1].clutch1_coil_current_a:.3f} A\n{g.logs()}')
    # then it is no longer waited for: the loop resumes without a reset
    assert g.spin_until(lambda: 'sent no state in 4.0 s' in g.logs(), 30), g.logs()
    assert g.spin_until(lambda: ctl.truth[-1].clutch1_coil_current_a > 0.9, 30), g.logs()
    assert not ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP


def test_tie_up_outside_a_shift_faults_and_an_announced_shift_is_allowed(graph):
    g = graph()
    gear = g.node.create_publisher(GearState, '/bench/gear_state', LATCHED_QOS)
    ctl = ScriptedController(g, lambda k: (1.0, 1.0 if k >= 200 else 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 400, 60), g.logs()
    tied = [m for m in ctl.measurements if m.status & STATUS.STATUS_TIE_UP]
    assert tied, 'tie-up not detected'
    assert final_truth(ctl, 'clutch1_coil_current_a') < 0.05
    assert final_truth(ctl, 'clutch2_coil_current_a') < 0.05
    from diagnostic_msgs.msg import DiagnosticArray

    shifting = []
    g.node.create_subscription(DiagnosticArray, '/diagnostics', lambda a: shifting.extend(
        kv.value == 'true' for st in a.status for kv in st.values
        if kv.key == 'shift_active'), 10)
    announcement = GearState(state=GearState.STATE_UPSHIFTING, gear=1, target_gear=2,
                             shift_active=True)
    # Re-announced as the scheduler does during a shift: one announcement holds for
    # max_shift_announcement_s (2 s) of sample time only, and on a loaded machine the wait
    # for the diagnostics below plus 300 samples took longer (tie-up latched again). From a
    # thread of its own: a timer of this process's node does not run while it waits for the
    # reset's answer, and the latched driver answers every step itself, so the plant ran 2 s
    # of samples ahead during one such wait (a fresh-clone run, idle: tie-up latched again).
    announcing = threading.Event()

    def announce():
        while not announcing.wait(0.05):
            gear.publish(announcement)
    announcer = threading.Thread(target=announce, daemon=True)
    announcer.start()
    try:
        # the driver has the announcement before the reset (a fixed 0.3 s was too short for
        # a loaded machine: the tie-up latched again before the announcement arrived)
        assert g.spin_until(lambda: shifting and shifting[-1], 30), g.logs()
        reset = g.node.create_client(Trigger, '/bench/driver/reset')
        assert g.call(reset, Trigger.Request()).success
        # This process may trail the stream by thousands of samples when the reply comes
        # (the latched driver answered every step itself, and the plant ran ahead): samples
        # counted from its newest one were still from before the reset, tie-up bit and all
        # (a fresh-clone run beside two other test sessions). So count from the first sample
        # without the bit: the reset's.
        latched_from = next(i for i, m in enumerate(ctl.measurements)
                            if m.status & STATUS.STATUS_TIE_UP)

        def first_cleared():
            return next((m.sample_index for m in ctl.measurements[latched_from:]
                         if not m.status & STATUS.STATUS_TIE_UP), None)
        assert g.spin_until(lambda: first_cleared() is not None, 60), g.logs()
        cleared = first_cleared()
        assert g.spin_until(lambda: ctl.last_index() >= cleared + 300 and ctl.truth and
                            ctl.truth[-1].sample_index >= cleared + 300, 60), g.logs()
        after = [m for m in ctl.measurements if m.sample_index > cleared]
        assert not [m.sample_index for m in after if m.status & STATUS.STATUS_TIE_UP], \
            g.logs()
        # and both clutches carried current meanwhile, well above the tie-up threshold
        assert final_truth(ctl, 'clutch2_coil_current_a') > 0.9
        assert final_truth(ctl, 'clutch1_coil_current_a') > 0.9
    finally:
        announcing.set()
        announcer.join()


@pytest.mark.parametrize(('name', 'value', 'why'), [
    ('torque_offset_nm', 190.0, 'torque out of the sensor range'),
    ('torque_gain', 0.001, 'torque stuck near zero while current flows')])
def test_implausible_feedback_latches_a_sensor_fault(graph, name, value, why):
    g = graph()
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 200, 60), g.logs()
    client = g.node.create_client(SetParameters, '/bench/driver/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    assert g.call(client, request).results[0].successful
    assert g.spin_until(lambda: ctl.measurements[-1].status & STATUS.STATUS_SENSOR_FAULT, 30), why
    mark = ctl.last_index()
    assert g.spin_until(lambda: ctl.last_index() >= mark + 300, 60)
    assert final_truth(ctl, 'clutch1_coil_current_a') < 0.02
    assert 'fault latched' in g.logs()


def set_driver_parameter(g, name, value):
    client = g.node.create_client(SetParameters, '/bench/driver/set_parameters')
    kind = {float: ('double_value', ParameterType.PARAMETER_DOUBLE),
            str: ('string_value', ParameterType.PARAMETER_STRING)}[type(value)]
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=kind[1], **{kind[0]: value}))])
    return g.call(client, request).results[0]


def test_unsafe_calibration_and_limits_are_refused_with_their_names(graph):
    g = graph()
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 100, 60), g.logs()
    for name, value, fragment in [
            ('torque_gain', 0.0, 'a zero gain would hide the sensor'),
            ('current_gain', float('nan'), 'must be finite'),
            ('torque_offset_nm', float('inf'), 'must be finite'),
            ('torque_offset_nm', 250.0, 'not within +-torque_limit_nm'),
            ('clutch1_max_current_a', 5.0, 'above the coil maximum coil_max_current_a = 2.0'),
            ('clutch2_max_current_a', 1e9, 'above the coil maximum'),
            ('current_plausible_a', 1.9, 'must be above the coil maximum'),
            ('watchdog_timeout_s', float('nan'), 'watchdog_timeout_s: must be positive')]:
        result = set_driver_parameter(g, name, value)
        assert not result.successful and name in result.reason and fragment in result.reason, \
            (name, value, result.reason)
    result = set_driver_parameter(g, 'coil_max_current_a', 3.0)
    assert not result.successful and 'read-only' in result.reason
    # the refused values changed nothing: the current is still the commanded 1.0 A
    mark = ctl.last_index()
    assert g.spin_until(lambda: ctl.last_index() >= mark + 100, 60)
    assert final_truth(ctl, 'clutch1_coil_current_a') == pytest.approx(1.0, abs=0.05)
    assert all(m.status & ~STATUS.STATUS_CURRENT_LIMITED == 0 for m in ctl.measurements)


def samples_until(ctl, start_index, predicate):
    """Samples from start_index to the first truth sample that satisfies predicate."""
    hits = [t.sample_index for t in ctl.truth if t.sample_index >= start_index and predicate(t)]
    return hits[0] - start_index if hits else None


def coils_off(truth):
    return max(truth.clutch1_coil_current_a, truth.clutch2_coil_current_a) < 0.01


def test_emergency_stop_from_a_volatile_publisher_stops_the_bench(graph):
    """What `ros2 topic pub /bench/emergency_stop std_msgs/msg/Bool '{data: true}'` offers."""
    g = graph()
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    estop = g.node.create_publisher(Bool, '/bench/emergency_stop', 10)  # rclpy's default
    assert g.spin_until(lambda: ctl.last_index() >= 200 and estop.get_subscription_count() > 0,
                        60), g.logs()
    estop.publish(Bool(data=True))
    assert g.spin_until(
        lambda: ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP, 30), g.logs()
    assert_coils_off_after_the_stop(g, ctl, 'volatile e-stop')
    assert 'emergency stop asserted' in g.logs()


def assert_coils_off_after_the_stop(g, ctl, what):
    """From 1.0 A: ramped at 2 A per safe_ramp_time_s (0.1 s), 50 ms, plus the coil's lag."""
    stopped = next(m.sample_index for m in ctl.measurements
                   if m.status & STATUS.STATUS_EMERGENCY_STOP)
    assert g.spin_until(lambda: ctl.last_index() >= stopped + 300, 60)
    off = samples_until(ctl, stopped, coils_off)
    print(f'[figure] {what}: coils below 0.01 A {off} samples after the stop')
    assert off is not None and off <= 80, off


def test_ros2_topic_pub_of_the_emergency_stop_stops_the_bench(graph):
    """The README's command, with the real ros2 CLI (it repeats once a second until Ctrl-C)."""
    import signal
    import subprocess

    from helpers.ros2_cli import ros2

    command = [ros2(), 'topic', 'pub', '/bench/emergency_stop', 'std_msgs/msg/Bool',
               '{data: true}']
    g = graph(plant_params=WAITING_PACE)  # while the ros2 CLI starts
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 200, 60), g.logs()
    pub = subprocess.Popen(command, env=g.env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        heard = g.spin_until(
            lambda: ctl.measurements[-1].status & STATUS.STATUS_EMERGENCY_STOP, 30)
    finally:
        pub.send_signal(signal.SIGINT)
        output = pub.communicate(timeout=30)[0]
    assert heard, output + g.logs()
    assert 'publishing #1' in output
    assert_coils_off_after_the_stop(g, ctl, 'ros2 topic pub e-stop')


def test_a_latched_emergency_stop_is_heard_at_start_up(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    try:
        estop = g.node.create_publisher(Bool, '/bench/emergency_stop', LATCHED_QOS)
        estop.publish(Bool(data=True))  # before the driver exists
        g.start('plant', 'plant', params_files=['plant.yaml'], params=PATIENT_PLANT)
        g.start('driver', 'driver', params_files=['driver.yaml'], params=PATIENT_DRIVER)
        ctl = ScriptedController(g, lambda k: (1.0, 0.0))
        # the latched driver answers the plant's steps itself, with zero current
        assert g.spin_until(lambda: ctl.last_index() >= 300 and len(ctl.truth) > 100, 60), \
            g.logs()
        assert max(t.clutch1_coil_current_a for t in ctl.truth) < 0.01
        # Discovery can bring the e-stop publisher to the driver seconds late (3 s seen, idle);
        # until then the driver cannot know of it, and its first measurement may lack the bit.
        # A command of this process reaches the driver only after the e-stop publisher made
        # before it has matched, so from the first command on the state counts as asserted.
        first_answered = ctl.measurements[0].sample_index
        unflagged = [m.sample_index for m in ctl.measurements
                     if not m.status & STATUS.STATUS_EMERGENCY_STOP]
        assert all(k <= first_answered for k in unflagged), \
            f'samples {unflagged[:5]}.. not flagged\n{g.logs()}'
    finally:
        g.close()


def test_a_driver_waits_at_start_up_for_a_latched_emergency_stop(ros_env, tmp_path):
    # The e-stop is latched only after the driver has started, the loop's controller ready:
    # a driver that measured and commanded at once would drive 1 A until the stop arrived.
    g = Graph(ros_env, tmp_path)
    try:
        g.start('plant', 'plant', params_files=['plant.yaml'], params=PATIENT_PLANT)
        g.start('driver', 'driver', params_files=['driver.yaml'],
                params={**PATIENT_DRIVER, 'estop_startup_hold_s': 10.0})
        ctl = ScriptedController(g, lambda k: (1.0, 0.0))
        assert g.spin_until(lambda: 'driver ready' in g.logs() and ctl._matched(), 60), \
            g.logs()
        g.spin_until(lambda: False, 1.0)
        assert not ctl.measurements, 'a measurement before the e-stop state was known'
        estop = g.node.create_publisher(Bool, '/bench/emergency_stop', LATCHED_QOS)
        estop.publish(Bool(data=True))
        # the latched sample ends the wait long before the 10 s hold has passed
        assert g.spin_until(lambda: ctl.last_index() >= 300 and len(ctl.truth) > 100, 8), \
            g.logs()
        assert all(m.status & STATUS.STATUS_EMERGENCY_STOP for m in ctl.measurements)
        assert max(t.clutch1_coil_current_a for t in ctl.truth) < 0.01
        assert 'e-stop state known' in g.logs()
        assert 'no latched emergency_stop within' not in g.logs()
    finally:
        g.close()


def test_an_e_stop_offer_the_driver_cannot_hear_is_reported(graph):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    g = graph(driver_params={'diagnostics_period_s': 0.2})
    diagnostics = []
    g.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    g.node.create_publisher(Bool, '/bench/emergency_stop', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert g.spin_until(lambda: 'incompatible QoS' in g.logs(), 30), g.logs()
    assert '/bench/emergency_stop' in g.logs()

    def reported():
        status = diagnostics[-1].status[0] if diagnostics else None
        return status is not None and status.level == DiagnosticStatus.ERROR and \
            'emergency_stop' in status.message
    assert g.spin_until(reported, 10)
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert values['qos_incompatible'].startswith('emergency_stop: RELIABILITY')


def test_a_dead_scheduler_ends_its_shift_announcement(ros_env, tmp_path):
    """SIGKILL of the shift scheduler in the middle of an upshift: the interlock returns."""
    import os
    import signal

    scenario = tmp_path / 'scenarios.yaml'
    scenario.write_text('scenarios:\n  slow_upshift: {type: upshift_series, torques_nm: [40], '
                        'handover_time_s: 1.0, hold_s: 0.3}\n')
    g = Graph(ros_env, tmp_path)
    try:
        gear = []
        g.node.create_subscription(GearState, '/bench/gear_state', gear.append, LATCHED_QOS)
        g.start('plant', 'plant', params_files=['plant.yaml'], params=PATIENT_PLANT)
        g.start('driver', 'driver', params_files=['driver.yaml'], params=PATIENT_DRIVER)
        scheduler = g.start('scheduler', 'shift_scheduler', params_files=['scheduler.yaml'],
                            params={'scenario_file': scenario,
                                    'autostart_scenario': 'slow_upshift'})
        # a command source that overlaps the clutches whenever a shift is announced
        ctl = ScriptedController(g, lambda k: (1.0, 1.0) if gear and gear[-1].shift_active
                                 else (1.0, 0.0))
        assert g.spin_until(lambda: gear and gear[-1].shift_active and
                            gear[-1].shift_progress >= 0.2, 60), g.logs()
        os.kill(scheduler.pid, signal.SIGKILL)
        killed = ctl.last_index()
        assert gear[-1].shift_time_left_s == pytest.approx(
            (1.0 - gear[-1].shift_progress) + 0.05, abs=0.002)
        assert g.spin_until(lambda: ctl.last_index() >= killed + 1500, 60), g.logs()
        tie_up = next((m.sample_index for m in ctl.measurements
                       if m.sample_index > killed and m.status & STATUS.STATUS_TIE_UP), None)
        # The last announcement held for its time left (at most the 0.8 s of handover still
        # to run plus the 0.05 s overlap margin); then the interlock trips in tie_up_time_s.
        assert tie_up is not None and tie_up - killed <= 850 + 10 + 20, (tie_up, killed)
        off = samples_until(ctl, tie_up, coils_off)
        print(f'[figure] scheduler killed: tie-up {tie_up - killed} samples after the kill '
              f'(time left announced {gear[-1].shift_time_left_s:.3f} s), coils below 0.01 A '
              f'{off} samples later')
        assert off is not None and off <= 150, off
        assert 'shift announcement expired' in g.logs()
    finally:
        g.close()


def test_a_dead_plant_is_a_feedback_fault(graph):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    g = graph(driver_params={'diagnostics_period_s': 0.2, 'sim_feedback_timeout_s': 1.0})
    diagnostics = []
    g.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    ctl = ScriptedController(g, lambda k: (1.0, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 200 and diagnostics, 60), g.logs()
    plant = next(p for p in g.procs if p.log_path.name == 'plant.log')
    import time as _time
    killed_at = _time.monotonic()
    plant.kill()
    plant.wait(10)

    def faulted():
        status = diagnostics[-1].status[0]
        return status.level == DiagnosticStatus.ERROR and 'no plant sample' in status.message
    assert g.spin_until(faulted, 10), g.logs()
    print(f'[figure] plant killed: driver diagnostics ERROR after '
          f'{_time.monotonic() - killed_at:.3f} s wall')
    assert _time.monotonic() - killed_at < 1.0 + 0.2 + 1.0  # timeout + diagnostics period
    g.procs.remove(plant)


def test_realtime_plant_zeroes_the_coils_when_the_driver_dies(graph):
    """The bench controller's rule (docs/udp_protocol.md), so the second guard is testable.

    The plant is stopped for 0.5 s around the kill, as a loaded machine stalls a process: a
    fresh-clone run once saw the coils on 959 samples after the kill, when the plant took the
    driver's last command behind a stall and counted its 50 ms from then. Every sample is
    published (no catch-up skipping), so the test sees where the coils went off.
    """
    import os
    import signal

    # Beside the other test sessions (load 19) this process answered 2 s late, and later 40 s:
    # every answer was refused, and the coil never took the current. Answers to samples
    # older than 0.1 s would be stale at the plant too (its 50 ms rule counts from them).
    g = graph(plant_params={'clock_mode': 'realtime', 'max_catch_up_steps': 100_000,
                            **REALTIME_SETUP}, driver_params=REALTIME_SETUP)
    ctl = ScriptedController(g, lambda k: (1.0, 0.0), answer_within_s=0.1)

    def stamp_ns(t):
        return t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec

    def carrying_now():  # the coil on in a sample due less than 0.1 s ago
        return ctl.truth and ctl.truth[-1].clutch1_coil_current_a > 0.9 and \
            time.time_ns() - stamp_ns(ctl.truth[-1]) < 100_000_000
    driver = next(p for p in g.procs if p.log_path.name == 'driver.log')
    plant = next(p for p in g.procs if p.log_path.name == 'plant.log')
    # this thread answers the plant's samples: beside three CPU burners, on the normal
    # scheduler, it once had no fresh sample with the coil on for the 60 s (1 run in 9).
    # It stays SCHED_FIFO until the kill: back on the normal scheduler between the two, it
    # once came to the kill after the driver had ramped the coil down (0.000 A at the kill).
    with realtime_test_thread():
        assert until_loaded(g, ctl, carrying_now, 60), g.logs()
        # The sample of the kill is found by its stamp (the realtime plant stamps each sample
        # with the wall time it falls due): this process's view of the stream can lag the
        # plant by seconds on a loaded machine, so the last sample received is not where the
        # plant is.
        os.kill(plant.pid, signal.SIGSTOP)
        killed_ns = time.time_ns()
        driver.kill()
        driver.wait(10)
        g.procs.remove(driver)
        time.sleep(0.5)
        os.kill(plant.pid, signal.SIGCONT)
    assert g.spin_until(lambda: stamp_ns(ctl.truth[-1]) >= killed_ns + 1_000_000_000, 30), \
        g.logs()
    killed, at_kill = next((t.sample_index, t.clutch1_coil_current_a) for t in ctl.truth
                           if stamp_ns(t) >= killed_ns)
    assert at_kill > 0.5, f'the coil carried {at_kill:.3f} A at the kill: nothing tested'
    # 50 ms without a command, then the coils decay through the freewheel diode (L/R 30 ms)
    off = samples_until(ctl, killed, coils_off)
    print(f'[figure] driver killed (realtime) with {at_kill:.2f} A on coil 1: below 0.01 A '
          f'{off} samples later')
    assert off is not None and off <= 300, off
    assert 'coils driven to zero' in g.logs()


INTRUDER = """
import sys, time
import rclpy
from mrfdct_interfaces.msg import ClutchCurrents
from mrfdct_ros.nodes.common import STREAM_QOS
rclpy.init()
node = rclpy.create_node('intruder')
pub = node.create_publisher(ClutchCurrents, '/bench/current_command', STREAM_QOS)
deadline = time.monotonic() + 10
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.01)
started = time.monotonic()
for k in range(3000):  # bounded: 3 s at about 1 kHz
    pub.publish(ClutchCurrents(sample_index=k % 7, clutch1_current_a=1.7))
    time.sleep(0.001)
print('sent', time.monotonic() - started, flush=True)
"""


def test_a_second_command_source_is_refused_and_reported(graph):
    """A flood on current_command from another process, as in the fault campaign."""
    import subprocess
    import sys

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    g = graph(plant_params=WAITING_PACE, driver_params={'diagnostics_period_s': 0.2})
    diagnostics = []
    g.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    ctl = ScriptedController(g, lambda k: (0.5, 0.0))
    # the intruder's samples 0..6 then lie outside the driver's latest 1000
    assert g.spin_until(lambda: ctl.last_index() >= 1200, 60), g.logs()
    mark = ctl.last_index()
    intruder = subprocess.Popen([sys.executable, '-c', INTRUDER], env=g.env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    warned = []

    def watch():
        if diagnostics and diagnostics[-1].status[0].level == DiagnosticStatus.WARN:
            warned.append(diagnostics[-1].status[0].message)
        return intruder.poll() is not None
    assert g.spin_until(watch, 60), g.logs()
    output = intruder.stdout.read()
    intruder.stdout.close()
    assert 'sent' in output, output
    peak = max(t.clutch1_coil_current_a for t in ctl.truth if t.sample_index > mark)
    print(f'[figure] second source at 1.7 A: coil 1 peak {peak:.3f} A (commanded 0.5 A)')
    assert peak < 0.56
    assert any('more than one command source' in w for w in warned), warned
    assert 'refused: not one of the latest 1000 measurements' in g.logs()


def test_a_zero_for_an_answered_sample_is_no_second_command_source(graph):
    """The controller's own safe stop is no conflict; a different current still is.

    When measurements stop for stale_measurement_s the controller commands zero, stamped with
    the sample it answered last (a launch test saw this after a 0.3 s stall of the graph):
    the driver reported "two different current commands ... more than one command source".
    """
    g = graph()
    ctl = ScriptedController(g, lambda k: (0.5, 0.0), stop_after=500)
    assert g.spin_until(lambda: ctl.answered >= 500, 60), g.logs()
    k = ctl.last_answered
    ctl.pub.publish(ClutchCurrents(sample_index=k, clutch1_current_a=0.0,
                                   clutch2_current_a=0.0))
    g.spin_until(lambda: False, 1.2)  # the driver logs a source problem once a second
    assert 'two different current commands' not in g.logs(), g.logs()
    ctl.pub.publish(ClutchCurrents(sample_index=k, clutch1_current_a=0.9,
                                   clutch2_current_a=0.0))
    assert g.spin_until(lambda: f'two different current commands for sample {k}' in
                        g.logs(), 10), g.logs()


def test_a_bad_seed_is_refused_and_plant_services_keep_the_node_running(graph):
    g = graph()
    client = g.node.create_client(SetParameters, '/bench/plant/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(name='seed', value=ParameterValue(
        type=ParameterType.PARAMETER_INTEGER, integer_value=-1))])
    result = g.call(client, request).results[0]
    # the descriptor's range refuses it first (rclpy), naming the parameter
    assert not result.successful and result.reason == \
        'Parameter seed out of range. Min: 0, Max: 4294967295, value: -1'
    from rcl_interfaces.srv import DescribeParameters
    described = g.call(g.node.create_client(DescribeParameters,
                                            '/bench/plant/describe_parameters'),
                       DescribeParameters.Request(names=['seed'])).descriptors[0]
    assert (described.integer_range[0].from_value, described.integer_range[0].to_value) == \
        (0, 2**32 - 1)
    for service in ('reset', 'reload'):
        response = g.call(g.node.create_client(Trigger, f'/bench/plant/{service}'),
                          Trigger.Request())
        assert response.success, response.message
    plant = next(p for p in g.procs if p.log_path.name == 'plant.log')
    assert plant.poll() is None


def test_invalid_parameter_is_refused_with_its_name(graph):
    g = graph()
    client = g.node.create_client(SetParameters, '/bench/driver/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(
        name='watchdog_timeout_s',
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0))])
    result = g.call(client, request).results[0]
    assert not result.successful and 'watchdog_timeout_s' in result.reason
    result = set_driver_parameter(g, 'watchdog_timeout_s', 'soon')
    assert not result.successful and result.reason == \
        "watchdog_timeout_s: must be a double, got a string ('soon')"
    result = set_driver_parameter(g, 'watchdog_timout_s', 0.1)
    assert not result.successful and result.reason.startswith(
        'watchdog_timout_s: no such parameter on /bench/driver')
    request = SetParameters.Request(parameters=[Parameter(
        name='watchdog_timeout_s',
        value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=1))])
    assert g.call(client, request).results[0].successful  # an integer for a double is fine
    request = SetParameters.Request(parameters=[Parameter(
        name='use_sim_time', value=ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                  bool_value=False))])
    assert g.call(client, request).results[0].successful  # rclpy's own parameters still set


@pytest.mark.parametrize(('executable', 'params', 'message'), [
    ('driver', {'backend': 'can'}, "backend: 'can' is not 'sim' or 'udp'"),
    ('plant', {'physics.coil_inductance_h': 0.0},
     'physics.coil_inductance_h: must be positive'),
    ('plant', {'seed': -1}, 'seed: must be within 0..4294967295, got -1'),
    ('driver', {'backend': 'udp', 'keepalive_period_s': 1.0},
     'keepalive_period_s: must be within 0.0005..0.05, got 1.0'),
])
def test_invalid_start_parameters_exit_with_one_clear_line(ros_env, tmp_path, executable,
                                                           params, message):
    import subprocess

    from helpers.graph import node_command

    result = subprocess.run([str(c) for c in node_command(executable, params=params)],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert message in result.stdout
    assert 'Traceback' not in result.stdout + result.stderr


def test_ros2_param_describe_shows_the_ranges(graph):
    """The real `ros2 param describe`: ranges live in the descriptors, not only in checks."""
    import subprocess

    from helpers.ros2_cli import ros2

    command = ros2()
    g = graph()
    assert g.spin_until(lambda: '/bench/driver' in ['/bench/' + n for n in
                                                   g.node.get_node_names()], 30), g.logs()
    result = subprocess.run([command, 'param', 'describe', '--no-daemon', '--timeout', '20',
                             '/bench/driver',
                             'command_index_window', 'realtime_priority'], env=g.env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Min value: 1\n    Max value: 10000000' in result.stdout, result.stdout
    assert 'Min value: 0\n    Max value: 98' in result.stdout, result.stdout


def set_plant_hold(g, index):
    client = g.node.create_client(SetParameters, '/bench/plant/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(
        name='lockstep_hold_at_index', value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=index))])
    assert g.call(client, request).results[0].successful


def test_a_held_lockstep_plant_waits_at_its_step_and_resumes_where_released(graph):
    """The demo holds the bench between runs so that each starts on a sample index."""
    # a step timeout shorter than the holds: a hold is never a missed command. 1.5 s: with
    # 0.5 s, a stall of this process beside the other test sessions missed step 91.
    g = graph(plant_params={'lockstep_hold_at_index': 300, 'lockstep_timeout_s': 1.5})
    ctl = ScriptedController(g, lambda k: (0.8, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 300, 60), g.logs()
    # longer than the step timeout and than the driver's 1.5 s plant-silence fault
    g.spin_until(lambda: False, 2.5)
    assert ctl.last_index() == 300, 'the plant went past its hold'
    assert len([m for m in ctl.measurements if m.sample_index == 300]) >= 3  # offered again
    set_plant_hold(g, 600)
    assert g.spin_until(lambda: ctl.last_index() >= 600, 60), g.logs()
    g.spin_until(lambda: False, 1.8)  # past the step timeout
    assert ctl.last_index() == 600
    set_plant_hold(g, -1)
    assert g.spin_until(lambda: ctl.last_index() >= 700, 60), g.logs()
    indices = sorted({m.sample_index for m in ctl.measurements})
    assert indices == list(range(len(indices)))  # no step skipped across the holds
    assert all(m.status == STATUS.STATUS_OK for m in ctl.measurements
               if m.sample_index > 100), 'the driver faulted during a hold'
    # step 301 was advanced with the answer to 300 (the held step), not with zero coils
    truth = {t.sample_index: t for t in ctl.truth}
    assert truth[302].clutch1_coil_current_a > truth[300].clutch1_coil_current_a * 0.99
    assert 'no coil_drive command' not in g.logs()


def test_a_paced_lockstep_plant_keeps_to_its_pace_and_to_its_samples(graph):
    """lockstep_max_steps_per_s: an answer that comes early waits; nothing else changes.

    Only a lower bound on the time is checked: a busy machine makes the run slower, never
    faster. Free running, this loop takes about 2 ms a step here.
    """
    g = graph(plant_params={'lockstep_max_steps_per_s': 100.0})
    ctl = ScriptedController(g, lambda k: (0.8 if k % 40 < 20 else 0.2, 0.0))
    assert g.spin_until(lambda: ctl.last_index() >= 50, 60), g.logs()
    start_index, started = ctl.last_index(), time.monotonic()
    assert g.spin_until(lambda: ctl.last_index() >= start_index + 150, 60), g.logs()
    took = time.monotonic() - started
    print(f'[figure] paced at 100 steps/s: 150 steps in {took:.2f} s')
    assert took >= 150 / 100.0 * 0.9, took
    indices = sorted({m.sample_index for m in ctl.measurements})
    assert indices == list(range(len(indices)))  # no step skipped
    # each step advanced with its own answer: the coil follows the 20-step square wave
    truth = {t.sample_index: t.clutch1_coil_current_a for t in ctl.truth}
    k0 = (start_index // 40 + 1) * 40
    assert truth[k0 + 20] > truth[k0] + 0.1 and truth[k0 + 40] < truth[k0 + 20] - 0.1, \
        [truth[k] for k in (k0, k0 + 20, k0 + 40)]
    assert 'no coil_drive command' not in g.logs()
