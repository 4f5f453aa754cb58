"""Closed loop over DDS (lockstep): plant, driver, torque controller and shift scheduler."""

import dataclasses
import os
import time

import numpy as np
import pytest
from helpers.graph import WAITING_PACE, Graph
from helpers.models import inverse_models

rclpy = pytest.importorskip('rclpy')
from mrfdct_interfaces.action import Shift  # noqa: E402
from mrfdct_interfaces.msg import (  # noqa: E402
    BenchMeasurement,
    GearState,
    PlantTruth,
    TorqueReference,
)
from mrfdct_interfaces.srv import StartScenario  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from mrfdct_ros.demo.client import RECORD_QOS  # noqa: E402
from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS  # noqa: E402

SCENARIOS = """
sine_reading: raised_cosine
settle_s: 0.5
scenarios:
  group_b: {type: sine, gear: 1, frequency_hz: 1.5, amplitude_nm: 50, bias_nm: 10, duration_s: 1.5}
"""


@pytest.fixture(scope='module')
def model_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp('models')
    inverse_models(directory)
    scenario_file = directory / 'scenarios.yaml'
    scenario_file.write_text(SCENARIOS)
    return directory


class Recorder:
    """What the test process receives of the loop's streams.

    Its queries are O(1) (the newest index, the watchdog's changes kept as they arrive): a
    spin_until predicate runs after every callback, and one that scanned all samples made
    this process trail the plant by thousands of samples once the driver's safe state ran
    the plant fast.
    """

    def __init__(self, g):
        self.measurements, self.references, self.truth, self.gear = {}, {}, [], []
        self.newest = -1
        self.watchdog_changes = []  # (sample_index, watchdog bit) where the bit changed
        self._watchdog = False
        node = g.node
        self.subs = [
            node.create_subscription(BenchMeasurement, '/bench/measurement',
                                     self._on_measurement, RECORD_QOS),
            node.create_subscription(TorqueReference, '/bench/torque_reference',
                                     lambda m: self.references.setdefault(m.sample_index, m),
                                     RECORD_QOS),
            node.create_subscription(PlantTruth, '/bench/truth', self.truth.append, RECORD_QOS),
            node.create_subscription(GearState, '/bench/gear_state', self.gear.append,
                                     LATCHED_QOS)]

    def _on_measurement(self, m):
        self.measurements.setdefault(m.sample_index, m)
        self.newest = max(self.newest, m.sample_index)
        watchdog = bool(m.status & BenchMeasurement.STATUS_WATCHDOG)
        if watchdog != self._watchdog:
            self._watchdog = watchdog
            self.watchdog_changes.append((m.sample_index, watchdog))

    def last(self):
        return self.newest

    def gear_step(self):
        """The step of the newest gear state, or of the newest measurement if that is later.

        The scheduler stamps gear states with the sample clock (1 ms steps here), and this
        process's measurement stream can trail the other streams by hundreds of samples.
        """
        stamp = self.gear[-1].header.stamp
        return max(self.newest, (stamp.sec * 1_000_000_000 + stamp.nanosec) // 1_000_000)

    def truth_after(self, g, index, timeout=30):
        """The newest plant truth once its stream has passed `index`.

        The truth comes from the plant, the measurements from the driver: this process can
        match the plant's writer seconds later (two fresh-clone runs had none of it for the
        first 1600 samples, and none at all during a 6 s test).
        """
        assert g.spin_until(lambda: self.truth and self.truth[-1].sample_index > index,
                            timeout), f'no plant truth after sample {index}\n{g.logs()}'
        return self.truth[-1]

    def rmse(self, start, stop):
        errors = [self.references[k].torque_nm - self.measurements[k].output_torque_nm
                  for k in range(start, stop) if k in self.references and k in self.measurements]
        assert len(errors) > 0.95 * (stop - start)
        return float(np.sqrt(np.mean(np.square(errors))))


def start_graph(env, log_dir, model_dir, scheduler_params=None, controller_params=None,
                composed=False, plant_params=None, driver_params=None):
    """The four nodes as processes, or in one `composed` process."""
    g = Graph(env, log_dir)
    recorder = Recorder(g)
    nodes = {'plant': (['plant.yaml'], plant_params or {}),
             'driver': (['driver.yaml'], driver_params or {}),
             'torque_controller': (['controller.yaml'], {
                 'gear1_inverse_model': model_dir / 'gear1_inverse.yaml',
                 'gear2_inverse_model': model_dir / 'gear2_inverse.yaml',
                 **(controller_params or {})}),
             'shift_scheduler': (['scheduler.yaml'], {
                 'scenario_file': model_dir / 'scenarios.yaml', **(scheduler_params or {})})}
    g.start_nodes(nodes, composed)
    return g, recorder


def set_mode(g, mode):
    client = g.node.create_client(SetParameters, '/bench/torque_controller/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(name='mode', value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value=mode))])
    assert g.call(client, request).results[0].successful


def run_group(g, recorder):
    client = g.node.create_client(StartScenario, '/bench/start_scenario')
    response = g.call(client, StartScenario.Request(scenario='group_b'))
    assert response.accepted, response.message
    start = recorder.last()
    steps = int(round(response.duration_s / 0.001))
    assert g.spin_until(lambda: recorder.last() >= start + steps + 5, 120), g.logs()
    # the reference stream can trail the measurement stream in this process (a loaded
    # fresh-clone run had 1325 of the window's 1400 pairs at this point): wait for the window
    window = range(start + 600, start + steps)  # after the settling hold
    g.spin_until(lambda: all(k in recorder.references and k in recorder.measurements
                             for k in window), 30)
    return recorder.rmse(window.start, window.stop)


def test_feedforward_carries_the_load_over_dds(ros_env, tmp_path, model_dir):
    """Issue #11's goals on the paper's group b (RMSE 4.54 N*m), through the real nodes."""
    g, recorder = start_graph(ros_env, tmp_path, model_dir)
    try:
        assert g.spin_until(lambda: recorder.last() > 100, 60), g.logs()
        rmse = {}
        for mode in ('feedforward_pid', 'pid', 'feedforward'):
            set_mode(g, mode)
            rmse[mode] = run_group(g, recorder)
        assert rmse['feedforward_pid'] <= 0.5 * 4.54, rmse
        assert rmse['feedforward_pid'] <= 0.7 * rmse['pid'], rmse
        assert rmse['feedforward'] <= 4.54, rmse  # the inverse model alone beats the paper
    finally:
        g.close()


def autostart_run(env, log_dir, model_dir, steps, composed=False, check=None):
    # The plant is held at step 0 until this process's recorder has it. Composed, the loop
    # is matched within its process at once and would run ahead of the recorder; with
    # processes, under two CPU burners the recorder matched late too (657 of 1501 samples).
    # Paced: this process must receive every sample. Unpaced, the composed loop ran ahead of
    # it by more than the driver's history (then 1000 samples), and sample 703 of 1500 never
    # came (an idle fresh-clone run). The history is 5000 samples now, 20 s at this pace.
    g, recorder = start_graph(env, log_dir, model_dir, {'autostart_scenario': 'group_b'},
                              composed=composed,
                              plant_params={'lockstep_hold_at_index': 0, **WAITING_PACE})
    try:
        assert g.spin_until(lambda: 0 in recorder.measurements, 60), g.logs()
        client = g.node.create_client(SetParameters, '/bench/plant/set_parameters')
        release = g.call(client, SetParameters.Request(parameters=[Parameter(
            name='lockstep_hold_at_index', value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER, integer_value=-1))]))
        assert release.results[0].successful, release.results[0].reason
        assert g.spin_until(lambda: recorder.last() >= steps, 120), g.logs()
        if check:
            check(g)
        return {k: (m.clutch1_current_a, m.clutch2_current_a, m.output_torque_nm)
                for k, m in recorder.measurements.items() if k <= steps}
    finally:
        g.close()


def parameter_names(g, node):
    from rcl_interfaces.srv import ListParameters

    client = g.node.create_client(ListParameters, f'/bench/{node}/list_parameters')
    return set(g.call(client, ListParameters.Request()).result.names)


def test_closed_loop_runs_with_the_same_seed_are_identical_in_processes_or_composed(
        ros_env, tmp_path, model_dir):
    """Two runs with the same seed give the same samples, even composed.

    The second runs the four nodes in one `composed` process, where each keeps its own
    parameters (a /** file reaches only its node).
    """
    def own_parameters(g):
        driver, controller = parameter_names(g, 'driver'), parameter_names(g, 'torque_controller')
        assert 'backend' in driver and 'backend' not in controller
        assert 'gear1_inverse_model' in controller and 'gear1_inverse_model' not in driver

    steps = 1500
    separate = autostart_run(ros_env, tmp_path, model_dir, steps)
    composed = autostart_run(ros_env, tmp_path, model_dir, steps, composed=True,
                             check=own_parameters)
    common = sorted(set(separate) & set(composed))
    assert len(common) > 1400 and sorted(composed) == list(range(steps + 1)), \
        (len(separate), len(composed))
    assert [separate[k] for k in common] == [composed[k] for k in common]
    assert np.ptp([composed[k][2] for k in common]) > 30.0


def send_shift(g, client, target, handover=0.3, profile=Shift.Goal.PROFILE_COSINE,
               cancel_at_progress=None):
    """Send a Shift goal; (result, feedback).

    cancel_at_progress: cancel it once a HANDOVER feedback reports that progress (a point
    of the shift, not a wall-clock delay: under load a 0.6 s shift finished before a cancel
    sent 0.15 s after the goal).
    """
    assert client.wait_for_server(timeout_sec=30), g.logs()
    goal = Shift.Goal(target_gear=target, handover_time_s=handover, profile=profile)
    feedback = []
    future = client.send_goal_async(goal, feedback_callback=feedback.append)
    assert g.spin_until(future.done, 30)
    handle = future.result()
    assert handle.accepted
    result = handle.get_result_async()
    if cancel_at_progress is not None:
        assert g.spin_until(lambda: result.done() or any(
            f.feedback.phase == Shift.Feedback.PHASE_HANDOVER and
            f.feedback.progress >= cancel_at_progress for f in feedback), 60), g.logs()
        assert not result.done(), [(f.feedback.phase, f.feedback.progress) for f in feedback]
        handle.cancel_goal_async()
    assert g.spin_until(result.done, 120), g.logs()
    if cancel_at_progress is None:
        # the feedback topic can trail the result in this process (a loaded fresh-clone run
        # had the phases up to HANDOVER only when the result came): wait for DONE
        g.spin_until(lambda: feedback and
                     feedback[-1].feedback.phase == Shift.Feedback.PHASE_DONE, 10)
    return result.result().result, feedback


def test_upshift_under_torque_control_and_a_cancelled_downshift(ros_env, tmp_path, model_dir):
    # paced: the test process must see a HANDOVER feedback and cancel while the shift runs
    g, recorder = start_graph(ros_env, tmp_path, model_dir, {'idle_torque_nm': 40.0},
                              plant_params=WAITING_PACE)
    try:
        # Every feedback message is checked, so the client keeps them all (the recorders'
        # deep history): with the default depth of 10, a loaded fresh-clone run (two
        # burners) lost PREPARE, the first of about 20, while this process was slow to take
        # them.
        client = ActionClient(g.node, Shift, '/bench/shift', feedback_sub_qos_profile=RECORD_QOS)
        # the scheduler's feedback writer matches the client before the goal: PREPARE is
        # published once, at the goal's start
        g.wait_until_matched_by('/bench/gear_state', GearState, LATCHED_QOS)
        assert g.spin_until(lambda: recorder.last() > 800, 60), g.logs()  # settled at 40
        result, feedback = send_shift(g, client, 2)
        assert result.success, result.message
        assert result.final_gear == 2
        assert result.tie_up_violations == 0 and result.torque_hole_violations == 0
        assert result.torque_dip_nm < 8.0
        assert result.shift_time_s == pytest.approx(0.3, abs=0.01)
        assert feedback and any(0 < f.feedback.progress < 1 for f in feedback)
        # #13 item 10: every phase is reported, in order, with the shares of the moment
        phases = [f.feedback.phase for f in feedback]
        P = Shift.Feedback
        assert phases[0] == P.PHASE_PREPARE and phases[-2:] == [P.PHASE_RELEASE, P.PHASE_DONE]
        assert set(phases[1:-2]) == {P.PHASE_HANDOVER}, phases
        first, done = feedback[0].feedback, feedback[-1].feedback
        assert first.clutch1_torque_nm == pytest.approx(40.0) and first.clutch2_torque_nm == 0
        assert done.clutch1_torque_nm == 0 and done.clutch2_torque_nm == pytest.approx(40.0)
        # a goal that cannot run is aborted with its reason, which ros2 action shows
        again, _ = send_shift(g, client, 2)
        assert not again.success and again.message == 'gear 2 is engaged already'
        statuses = [m.status for m in recorder.measurements.values()]
        assert not any(s & BenchMeasurement.STATUS_TIE_UP for s in statuses)
        assert g.spin_until(lambda: recorder.gear and recorder.gear[-1].state == 2, 10)
        settle = recorder.gear_step()
        assert g.spin_until(lambda: recorder.last() > settle + 300, 60)
        released = recorder.truth_after(g, settle + 300)
        assert released.clutch1_coil_current_a < 0.05   # clutch 1 released
        # a downshift cancelled half way hands the torque back: gear 2, clutch 1 off again
        result, _ = send_shift(g, client, 1, handover=0.6, cancel_at_progress=0.2)
        assert not result.success and 'cancelled' in result.message
        assert result.final_gear == 2 and result.tie_up_violations == 0
        assert g.spin_until(lambda: recorder.gear[-1].state == 2 and
                            not recorder.gear[-1].shift_active, 10)
        mark = recorder.gear_step()
        assert g.spin_until(lambda: recorder.last() > mark + 400, 60)
        assert recorder.truth_after(g, mark + 400).clutch1_coil_current_a < 0.05
        assert recorder.measurements[recorder.last()].status & ~16 == 0  # no fault bits
        assert abs(recorder.measurements[recorder.last()].output_torque_nm - 40.0) < 5.0
    finally:
        g.close()


def test_the_first_latched_gear_state_is_stamped_before_any_sample(ros_env, tmp_path):
    """#13 item 10: it was stamped 0 (no sample clock yet)."""
    g = Graph(ros_env, tmp_path)
    try:
        states = []
        g.node.create_subscription(GearState, '/bench/gear_state', states.append, LATCHED_QOS)
        g.start('shift_scheduler', 'shift_scheduler', params_files=['scheduler.yaml'])
        assert g.spin_until(lambda: states, 30), g.logs()
        stamp = states[0].header.stamp.sec + states[0].header.stamp.nanosec * 1e-9
        assert abs(stamp - time.time()) < 60, stamp  # the node's clock, not 0
        assert states[0].gear == 1 and not states[0].shift_active
    finally:
        g.close()


def test_models_are_hot_swapped_or_refused_and_stale_references_command_zero(
        ros_env, tmp_path, model_dir):
    from builtin_interfaces.msg import Time
    from helpers import processes
    from mrfdct_interfaces.msg import ControllerState, ModelFit, StateSpaceModel

    from mrfdct_ros.ident import LinearModel
    from mrfdct_ros.ident.model_msg import model_to_msg

    g, recorder = start_graph(ros_env, tmp_path, model_dir, {'idle_torque_nm': 30.0})
    try:
        states = []
        g.node.create_subscription(ControllerState, '/bench/controller_state', states.append,
                                   STREAM_QOS)
        models_pub = g.node.create_publisher(StateSpaceModel, '/bench/models', LATCHED_QOS)
        assert g.spin_until(lambda: recorder.last() > 300 and states, 60), g.logs()
        gear1 = LinearModel.load(model_dir / 'gear1_inverse.yaml')
        wrong = model_to_msg(gear1, StateSpaceModel, ModelFit, Time)
        wrong.gear = 2  # claims gear 2, but the model file says gear 1
        models_pub.publish(wrong)
        assert g.spin_until(lambda: 'keeps its model' in g.logs(), 20), g.logs()
        # an unstable inverse model (A scaled to spectral radius 1.01) is refused too (#17)
        kept_id = states[-1].model_id
        scale = 1.01 / gear1.spectral_radius
        unstable = dataclasses.replace(gear1, model_id='gear1_unstable', a=gear1.a * scale,
                                       bank=[(a * scale, b) for a, b in gear1.bank])
        models_pub.publish(model_to_msg(unstable, StateSpaceModel, ModelFit, Time))
        assert g.spin_until(lambda: 'gear1_unstable: unstable (spectral radius 1.0100)' in
                            g.logs(), 20), g.logs()
        g.spin_until(lambda: False, 0.3)
        assert states[-1].model_id == kept_id != 'gear1_unstable'
        before = states[-1].clutch1_command_a
        gear1.model_id = 'gear1_hot_swapped'
        models_pub.publish(model_to_msg(gear1, StateSpaceModel, ModelFit, Time))
        assert g.spin_until(lambda: states[-1].model_id == 'gear1_hot_swapped', 20), g.logs()
        assert before > 0.1 and abs(states[-1].clutch1_command_a - before) < 0.05  # no bump
        assert not states[-1].saturated
        # a live set of the model file parameter loads the file, or is refused naming it
        client = g.node.create_client(SetParameters, '/bench/torque_controller/set_parameters')

        def set_parameter(name, **value):
            kind = ParameterType.PARAMETER_STRING if 'string_value' in value else \
                ParameterType.PARAMETER_DOUBLE
            return g.call(client, SetParameters.Request(parameters=[Parameter(
                name=name, value=ParameterValue(type=kind, **value))])).results[0]
        result = set_parameter('gear1_inverse_model', string_value=str(tmp_path / 'none.yaml'))
        assert not result.successful and 'gear1_inverse_model' in result.reason \
            and 'none.yaml' in result.reason
        gear1.model_id = 'gear1_from_parameter'
        gear1.save(tmp_path / 'gear1_from_parameter.yaml')
        result = set_parameter('gear1_inverse_model',
                               string_value=str(tmp_path / 'gear1_from_parameter.yaml'))
        assert result.successful, result.reason
        assert g.spin_until(lambda: states[-1].model_id == 'gear1_from_parameter', 20), g.logs()
        result = set_parameter('gear1.tracking_gain', double_value=-1.0)
        assert not result.successful and 'gear1.tracking_gain: must be 0' in result.reason
        # the scheduler dies: references go stale, the controller commands zero
        scheduler = next(p for p in g.procs if p.log_path.name == 'shift_scheduler.log')
        processes.stop(scheduler)
        assert g.spin_until(lambda: states[-1].clutch1_command_a == 0.0 and
                            not states[-1].enabled, 30), g.logs()
        # from there the coil decays through the freewheel diode (L/R 30 ms): from the ~1 A
        # it carried, below 0.01 A in about 70 ms. Counted from the controller's own step,
        # not from this process's newest measurement: that stream can trail the state stream
        # here (a loaded fresh-clone run had measurements up to 2910 and the coil still at
        # 0.56 A at 3297, counting from 2910)
        zeroed_at = states[-1].sample_index
        assert recorder.truth_after(g, zeroed_at + 150).clutch1_coil_current_a < 0.01
    finally:
        g.close()


def test_a_stalled_controller_resumes_without_overshoot(ros_env, tmp_path, model_dir):
    """SIGSTOP the controller until the driver has taken over, then SIGCONT it (#12 item 5)."""
    import signal

    # The controller stalls here, not the plant. With the suite's load (a demo beside it) the
    # plant process itself once went 2 s without a sample, and the driver rightly latched a
    # feedback fault (1.5 s); test_a_dead_plant_is_a_feedback_fault tests that rule.
    # The driver takes over after 0.2 s of wall time, not the config's 2 s, so that the
    # stall stays short: Fast DDS's shared-memory transport (which rmw_fastrtps keeps under
    # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) has a Watchdog thread in every process that
    # marks a port "not ok" when a listener waiting on it has not moved between two of its
    # checks, about a second apart (SharedMemGlobal.hpp, Watchdog::run). Stopped for 2 s and
    # more, the controller twice never heard a measurement again after SIGCONT (fresh-clone
    # runs E1I1 and L1I1, 2026-12-21), as a recorder stopped behind a 1 kHz stream did. The
    # takeover rule is the same: one wait that runs out, then the sample-clock watchdog.
    g, recorder = start_graph(ros_env, tmp_path, model_dir, {'idle_torque_nm': 40.0},
                              driver_params={'sim_feedback_timeout_s': 10.0,
                                             'lockstep_command_timeout_s': 0.2})
    try:
        # the recorder's truth subscription can match long after its measurement one (a CI
        # run had truth from sample 1627 on only): wait until it holds the hold's window
        assert g.spin_until(lambda: recorder.last() > 1500 and recorder.truth and
                            recorder.truth[0].sample_index < recorder.last() - 600, 60), \
            g.logs()
        # the same hold started from rest (as far as the truth stream has it)
        unfaulted_peak = max(t.clutch1_coil_current_a for t in recorder.truth)
        controller = next(p for p in g.procs if p.log_path.name == 'torque_controller.log')
        stopped_at = recorder.last()
        changes_before = len(recorder.watchdog_changes)
        os.kill(controller.pid, signal.SIGSTOP)
        stopped_wall = time.monotonic()

        def takeover():
            """(the first watchdog sample after the stop, the first one after it without)."""
            changes = recorder.watchdog_changes[changes_before:]
            on = next((k for k, bit in changes if bit), None)
            off = next((k for k, bit in changes if not bit and on is not None and k > on),
                       None)
            return on, off

        # the driver takes over after 0.2 s (above); waited for, not slept: on a loaded
        # machine the plant's steps after the takeover can come slowly. 200 samples: the
        # ramp to zero (safe_ramp_time_s 0.1 from the limit, 0.04 from the hold's 0.76 A) and
        # the coil's decay below 0.05 A (L/R 30 ms: 80 ms) take about 120. With 300 and a
        # 0.3 s wait the stall took 1.3 s on an idle machine.
        took_over = g.spin_until(lambda: takeover()[0] is not None and
                                 recorder.last() - takeover()[0] > 200, 60)
        stopped_s = time.monotonic() - stopped_wall
        os.kill(controller.pid, signal.SIGCONT)
        assert took_over, f'the driver did not take over\n{g.logs()}'
        # The resume, as the recorded stream has it: the first sample after the takeover that
        # the driver no longer answers itself. This process's view can trail the plant (a
        # fresh-clone run saw sample 3908 at SIGCONT while the driver was at 6513), so its
        # newest sample is not where the controller resumed.
        assert g.spin_until(lambda: takeover()[1] is not None, 60), \
            f'the controller did not take the bench back\n{g.logs()}'
        resumed_at = takeover()[1]
        assert g.spin_until(lambda: recorder.last() > resumed_at + 2000, 60), g.logs()
        # the current of the hold before the stall and of the restart, read now: this
        # process's truth stream can trail its measurements (a fresh-clone run found none of
        # the hold's last 500 samples there yet when the controller was stopped)
        recorder.truth_after(g, resumed_at + 2000)
        hold = [t.clutch1_coil_current_a for t in recorder.truth
                if stopped_at - 500 < t.sample_index <= stopped_at]
        assert len(hold) >= 20, (len(hold), stopped_at, recorder.truth[0].sample_index)
        held = np.mean(hold)
        after = [t for t in recorder.truth if t.sample_index > stopped_at]
        assert min(t.clutch1_coil_current_a for t in after) < 0.05  # ramped down meanwhile
        peak = max(t.clutch1_coil_current_a for t in after if t.sample_index > resumed_at)
        print(f'[figure] controller SIGSTOP {stopped_s:.1f} s: coil 1 peak after resuming '
              f'{peak:.3f} A; the hold carried {held:.3f} A; start from rest peaked at '
              f'{unfaulted_peak:.3f} A')
        # Unfaulted, the hold goes on at `held` (0.76 A). The restart from the ramped-down
        # current is the PID's normal transient up to it: while the coil current rises (L/R
        # 30 ms) the integrator runs ahead, and it peaked 28-34 % over `held` here (0.97-1.02
        # A in 25 runs). The wound-up restart this guards against peaked at 1.6-1.8 A, over
        # twice `held`.
        assert peak <= 1.5 * held, (peak, held, g.logs())
        final = recorder.measurements[recorder.last()]
        trace = [(k, m.status, round(m.clutch1_current_a, 3), round(m.output_torque_nm, 1))
                 for k, m in sorted(recorder.measurements.items())[-2100::100]]
        assert abs(final.output_torque_nm - 40.0) < 5.0 and final.status & ~16 == 0, \
            f'{trace}\n{g.logs()}'
    finally:
        g.close()
