"""Shift scheduler node: gear state, references, shifts (`ros2 run mrfdct_ros shift_scheduler`).

Subscribes measurement (BenchMeasurement); publishes torque_reference (TorqueReference for
step k + 1 on measurement k, with analytic derivatives and per-clutch shares) and gear_state
(GearState, transient-local; shift_active tells the driver an overlap is legitimate) and
shift_results (ShiftResult, reliable: the figures of every finished shift, from a goal or a
scenario). Serves
the Shift action (shift), start_scenario (StartScenario) and stop_scenario (Trigger). The
logic is mrfdct_ros.control.scheduler.ShiftScheduler.
"""

from __future__ import annotations

from mrfdct_interfaces.action import Shift
from mrfdct_interfaces.msg import BenchMeasurement, GearState, ShiftResult, TorqueReference
from mrfdct_interfaces.srv import StartScenario
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger

from mrfdct_ros.control.scheduler import ScenarioError, ShiftScheduler, load_scenarios
from mrfdct_ros.nodes.common import (
    LATCHED_QOS,
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    declare_parameters,
    parameter_values,
    run_node,
    seconds_from_stamp,
    stamp_from_seconds,
)
from mrfdct_ros.paths import find_data

__all__ = ['ShiftSchedulerNode', 'main']

_PROFILE_NAMES = {Shift.Goal.PROFILE_LINEAR: 'linear', Shift.Goal.PROFILE_COSINE: 'cosine',
                  Shift.Goal.PROFILE_S_CURVE: 's_curve'}


def _default_scenarios() -> str:
    return str(find_data('config/data/scenarios.yaml'))


def _parameter_specs() -> dict[str, tuple]:
    return {
        'initial_gear': (1, 'gear engaged at start (1 or 2)', True),
        'scenario_file': ('', 'scenarios YAML; empty: share/mrfdct_ros/config/data/scenarios.yaml',
                          True),
        'idle_torque_nm': (20.0, 'reference held when no scenario runs, N*m', True),
        'autostart_scenario': ('', 'scenario started at the first measurement (lockstep: '
                               'the same step every run); empty: none', True),
        'dt_s': (0.001, 'sample time, s', True),
        'hole_tolerance_nm': (10.0, 'torque-hole invariant: allowed shortfall, N*m', True),
        'max_overlap_s': (0.05, 'tie-up invariant: longest overlap after handover, s', True),
        'slip_speed_rad_s': (150.0, 'slip speed for the slip-energy estimate, rad/s', True),
        'gear1_ratio': (2.425, 'output torque per clutch-1 torque, eta (1 + k)', True),
    }


def _validate(values: dict) -> str | None:
    if values['initial_gear'] not in (1, 2):
        return f"initial_gear: {values['initial_gear']} is not 1 or 2"
    for key in ('dt_s', 'hole_tolerance_nm', 'max_overlap_s', 'slip_speed_rad_s',
                'gear1_ratio'):
        if not values[key] > 0:
            return f'{key}: must be positive, got {values[key]}'
    return None


class ShiftSchedulerNode(Node):
    """Owns the gear state and the torque reference.

    Everything runs in one thread on the sample clock: services and action goals change the
    scheduler for the next reference, and a shift goal's coroutine awaits a future that the
    measurement callback completes.
    """

    def __init__(self, **node_options):
        """Declare parameters, load scenarios, wire topics, services and the action."""
        super().__init__('shift_scheduler', allow_undeclared_parameters=True, **node_options)
        self._specs = _parameter_specs()
        declare_parameters(self, self._specs, _validate)
        values = parameter_values(self, self._specs)
        path = values['scenario_file'] or _default_scenarios()
        try:
            self.scenarios = load_scenarios(path)
        except ScenarioError as exc:
            raise ValueError(str(exc)) from None
        self.autostart = values['autostart_scenario']
        if self.autostart and self.autostart not in self.scenarios:
            raise ValueError(f'autostart_scenario: no scenario {self.autostart!r} in {path}')
        self.dt_s = float(values['dt_s'])
        self.max_overlap_s = float(values['max_overlap_s'])
        self.scheduler = ShiftScheduler(
            dt_s=self.dt_s, gear=int(values['initial_gear']),
            idle_torque_nm=float(values['idle_torque_nm']),
            monitor_settings=dict(hole_tolerance_nm=float(values['hole_tolerance_nm']),
                                  max_overlap_s=float(values['max_overlap_s']),
                                  slip_speed_rad_s=float(values['slip_speed_rad_s']),
                                  gear1_ratio=float(values['gear1_ratio'])))
        self.sent: dict[int, object] = {}  # step -> Reference published for it
        self.sent_msgs: dict[int, TorqueReference] = {}
        self.last_index = None
        self.next_time_s = 0.0             # time of the next reference to be computed
        self.shift_goal = None             # (goal handle, future) of the running Shift goal
        self.reference_pub = self.create_publisher(TorqueReference, 'torque_reference',
                                                   RECORDED_STREAM_QOS)
        self.gear_pub = self.create_publisher(GearState, 'gear_state', LATCHED_QOS)
        self.shift_results_pub = self.create_publisher(ShiftResult, 'shift_results', 50)
        self.create_subscription(BenchMeasurement, 'measurement', self._on_measurement,
                                 STREAM_QOS)
        self.create_service(StartScenario, 'start_scenario', self._on_start_scenario)
        self.create_service(Trigger, 'stop_scenario', self._on_stop_scenario)
        self.action = ActionServer(self, Shift, 'shift', execute_callback=self._execute_shift,
                                   goal_callback=self._on_goal, cancel_callback=self._on_cancel)
        self._published_state, self._published_progress = None, 0.0
        self._publish_gear_state(force=True)
        self.get_logger().info(f'shift scheduler ready: gear {self.scheduler.gear}, '
                               f'{len(self.scenarios)} scenarios from {path}')

    # --- sample clock --------------------------------------------------------------------

    def _on_measurement(self, msg: BenchMeasurement) -> None:
        if msg.sample_index == self.last_index:
            # The lockstep bench offering the step again: someone missed its reference
            # (a late joiner), so send the references for it and the next step again.
            for index in (msg.sample_index, msg.sample_index + 1):
                if index in self.sent_msgs:
                    self.reference_pub.publish(self.sent_msgs[index])
            return
        t = seconds_from_stamp(msg.header.stamp)
        first = self.last_index is None
        self.last_index = msg.sample_index
        if first:
            self.next_time_s = t
            if self.autostart:
                self.scheduler.start_scenario(self.scenarios[self.autostart], t)
                self.get_logger().info(f'started {self.autostart} at step {msg.sample_index}')
            self._publish_reference(msg.sample_index)
        previous = self.sent.pop(msg.sample_index, None)
        self.sent_msgs.pop(msg.sample_index - 1, None)  # only the last two are offered again
        if previous is not None:
            self.scheduler.observe(previous, msg.output_torque_nm)
        self.next_time_s = t + self.dt_s
        self._publish_reference(msg.sample_index + 1)
        self._publish_gear_state()
        if self.shift_goal is not None and msg.sample_index % 20 == 0:
            self._publish_shift_feedback()

    def _publish_reference(self, index: int) -> None:
        t_s = self.next_time_s
        reference, events = self.scheduler.reference(t_s)
        self.sent[index] = reference
        if len(self.sent) > 100:  # steps never measured (realtime): forget them
            for old in [k for k in self.sent if k < index - 50]:
                del self.sent[old]
        msg = TorqueReference(sample_index=index, gear=reference.gear, derivatives_valid=True)
        msg.torque_nm, msg.torque_rate_nm_s, msg.torque_accel_nm_s2 = reference.torque
        (msg.clutch1_torque_nm, msg.clutch1_torque_rate_nm_s,
         msg.clutch1_torque_accel_nm_s2) = reference.clutch1
        (msg.clutch2_torque_nm, msg.clutch2_torque_rate_nm_s,
         msg.clutch2_torque_accel_nm_s2) = reference.clutch2
        msg.header.stamp = stamp_from_seconds(t_s)
        msg.header.frame_id = 'bench'
        self.reference_pub.publish(msg)
        self.sent_msgs[index] = msg
        if 'shift_done' in events:
            self.get_logger().info(f"shift done: {events['shift_done']}")
            self.shift_results_pub.publish(_shift_result(events['shift_done'], ShiftResult(),
                                                         stamp_from_seconds(t_s)))
            if self.shift_goal is not None:
                self.shift_goal[1].set_result(events['shift_done'])
        if 'scenario_done' in events:
            self.get_logger().info(f"scenario {events['scenario_done']} finished")

    def _publish_gear_state(self, force: bool = False) -> None:
        s = self.scheduler
        state = (s.state, s.gear, s.target_gear, s.shift is not None,
                 s.scenario.name if s.scenario else '')
        progress = s.progress(self.next_time_s)
        if not force and state == self._published_state and \
                int(progress * 20) == int(self._published_progress * 20):
            return
        self._published_state, self._published_progress = state, progress
        msg = GearState(state=state[0], gear=state[1], target_gear=state[2],
                        shift_active=state[3], shift_progress=progress, scenario=state[4])
        if state[3]:  # the driver ends the announcement after this, should this node die
            msg.shift_time_left_s = s.shift_time_left_s(self.next_time_s) + self.max_overlap_s
        # stamped with the sample clock; before the first sample there is none: the node's
        # clock (the latched first state was stamped 0)
        msg.header.stamp = stamp_from_seconds(self.next_time_s) if self.last_index is not None \
            else self.get_clock().now().to_msg()
        self.gear_pub.publish(msg)

    # --- scenarios -----------------------------------------------------------------------

    def _on_start_scenario(self, request, response):
        scenario = self.scenarios.get(request.scenario)
        response.accepted = False
        if scenario is None:
            response.message = (f'no scenario {request.scenario!r}; known: '
                                f'{sorted(self.scenarios)}')
        elif self.last_index is None:
            response.message = 'no measurements yet: the bench is not running'
        else:
            try:
                self.scheduler.start_scenario(scenario, self.next_time_s)
                response.accepted = True
                response.message = f'started {scenario.name}'
                response.duration_s = scenario.duration_s
                response.start_sample_index = self.last_index + 1  # next_time_s is its time
            except ScenarioError as exc:
                response.message = str(exc)
        self.get_logger().info(f'start_scenario {request.scenario}: {response.message}')
        return response

    def _on_stop_scenario(self, request, response):
        self.scheduler.stop_scenario(self.next_time_s)
        response.success, response.message = True, 'holding the present torque'
        return response

    # --- the Shift action ----------------------------------------------------------------

    def _on_goal(self, goal) -> GoalResponse:
        # Every goal is accepted: one that cannot run is aborted at once with the reason in
        # its result's message, where `ros2 action send_goal` shows it (a rejection carries
        # no reason to the caller).
        return GoalResponse.ACCEPT

    def _goal_problem(self, goal) -> str | None:
        """Why a shift goal cannot run now, or None."""
        if goal.target_gear not in (1, 2):
            return f'target_gear {goal.target_gear} is not 1 or 2'
        if goal.profile not in _PROFILE_NAMES:
            return f'profile {goal.profile} is not one of {sorted(_PROFILE_NAMES)} (Shift.action)'
        if not goal.handover_time_s > 0:
            return f'handover_time_s {goal.handover_time_s} must be positive'
        if self.last_index is None:
            return 'no measurements yet: the bench is not running'
        if self.scheduler.shift is not None:
            return f'busy: a shift to gear {self.scheduler.target_gear} is running'
        if self.scheduler.scenario is not None:
            return f'busy: scenario {self.scheduler.scenario.name} is running'
        if goal.target_gear == self.scheduler.gear:
            return f'gear {goal.target_gear} is engaged already'
        return None

    def _on_cancel(self, goal_handle) -> CancelResponse:
        self.scheduler.cancel_shift(self.next_time_s)
        return CancelResponse.ACCEPT

    def _publish_shift_feedback(self) -> None:
        handle, _ = self.shift_goal
        progress = self.scheduler.progress(self.next_time_s)
        phase = Shift.Feedback.PHASE_HANDOVER if progress < 1 else \
            Shift.Feedback.PHASE_RELEASE
        self._feedback(handle, phase, progress)

    def _feedback(self, goal_handle, phase: int, progress: float) -> None:
        """Shift feedback with the shares of the newest reference sent."""
        feedback = Shift.Feedback(phase=phase, progress=progress)
        if self.sent:
            reference = self.sent[max(self.sent)]
            feedback.clutch1_torque_nm = float(reference.clutch1[0])
            feedback.clutch2_torque_nm = float(reference.clutch2[0])
        goal_handle.publish_feedback(feedback)

    async def _execute_shift(self, goal_handle):
        goal = goal_handle.request
        result = Shift.Result(final_gear=self.scheduler.gear)
        problem = self._goal_problem(goal)
        if problem is None:
            try:
                self.scheduler.start_shift(goal.target_gear, goal.handover_time_s,
                                           _PROFILE_NAMES[goal.profile], self.next_time_s)
            except ScenarioError as exc:
                problem = str(exc)
        if problem is not None:
            self.get_logger().warn(f'shift goal to gear {goal.target_gear} aborted: {problem}')
            goal_handle.abort()
            result.success, result.message = False, problem
            return result
        # the shares as the shift starts: the off-going clutch still carries the torque
        self._feedback(goal_handle, Shift.Feedback.PHASE_PREPARE, 0.0)
        future = Future()
        self.shift_goal = (goal_handle, future)
        figures = await future
        self.shift_goal = None
        result = _shift_result(figures, Shift.Result())
        if figures['cancelled']:  # handed back: the original gear's clutch carries it again
            self._feedback(goal_handle, Shift.Feedback.PHASE_PREPARE, 0.0)
        else:
            self._feedback(goal_handle, Shift.Feedback.PHASE_RELEASE, 1.0)
            self._feedback(goal_handle, Shift.Feedback.PHASE_DONE, 1.0)
        if figures['cancelled']:
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result


def _shift_result(figures: dict, result, stamp=None):
    """A Shift.Result or ShiftResult (stamped) with the figures of a finished shift."""
    if stamp is not None:
        result.header.stamp, result.header.frame_id = stamp, 'bench'
    for key in ('shift_time_s', 'torque_dip_nm', 'torque_overshoot_nm',
                'torque_rate_rms_nm_s', 'torque_rate_peak_nm_s', 'slip_energy_j',
                'torque_hole_violations', 'tie_up_violations', 'final_gear'):
        setattr(result, key, type(getattr(result, key))(figures[key]))
    result.success = not figures['cancelled']
    result.message = 'cancelled: back in the original gear' if figures['cancelled'] else \
        'shift complete'
    return result


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros shift_scheduler`."""
    run_node(ShiftSchedulerNode, args)


if __name__ == '__main__':
    main()
