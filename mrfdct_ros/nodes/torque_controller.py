"""Torque controller node: feedforward + PID (`ros2 run mrfdct_ros torque_controller`).

Subscribes measurement (BenchMeasurement), torque_reference (TorqueReference), models
(StateSpaceModel, transient-local: inverse models are hot-swapped after validation); publishes
current_command (ClutchCurrents, one per measurement, same sample_index) and controller_state.
The logic is mrfdct_ros.control.TorqueControlCore.
"""

from __future__ import annotations

import time

import numpy as np
from mrfdct_interfaces.msg import (
    BenchMeasurement,
    ClutchCurrents,
    ControllerState,
    StateSpaceModel,
    TorqueReference,
)
from rclpy.node import Node

from mrfdct_ros.control import ControllerConfig, PidGains, Reference, TorqueControlCore
from mrfdct_ros.control.torque_control import MODES
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.model import LinearModel
from mrfdct_ros.ident.model_msg import model_from_msg
from mrfdct_ros.nodes.common import (
    LATCHED_QOS,
    NEWEST_QOS,
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    declare_parameters,
    parameter_values,
    run_node,
    seconds_from_stamp,
)

__all__ = ['TorqueControllerNode', 'main']

# measurement status bits under which the driver overrides this controller's commands
_SAFE_STATE_BITS = (BenchMeasurement.STATUS_WATCHDOG | BenchMeasurement.STATUS_EMERGENCY_STOP |
                    BenchMeasurement.STATUS_TIE_UP | BenchMeasurement.STATUS_SENSOR_FAULT)
_MODE_CODES = {'feedforward': ControllerState.MODE_FEEDFORWARD_ONLY,
               'pid': ControllerState.MODE_PID_ONLY,
               'feedforward_pid': ControllerState.MODE_FEEDFORWARD_PID}


def _parameter_specs() -> dict[str, tuple]:
    specs = {
        'mode': ('feedforward_pid', f'one of {MODES}'),
        'enabled': (True, 'false: publish no commands (another source, e.g. the excitation '
                    'node, has the currents; the driver watchdog guards)'),
        'reset_on_enable': (False, 'true: PID starts from zero; false: bumpless'),
        'derivative_on': ('measurement', "'error' or 'measurement'", True),
        'i_max_a': (2.0, 'command clamp, A', True),
        'dt_nominal_s': (0.001, 'sample time, s', True),
        'dt_max_s': (0.05, 'largest dt taken from stamps, s', True),
        'stale_reference_s': (0.05, 'reference older than this (sample clock): command zero, s'),
        'stale_measurement_s': (1.0, 'no measurement for this long (wall): command zero, s'),
        'wait_for_reference': (True, "hold a measurement until its step's reference arrives "
                               '(lockstep: reproducible)'),
        'reference_wait_s': (1.0, 'longest such wait (wall), s'),
        'state_every_n': (1, 'publish controller_state every n-th step (1: every step)', True),
        'gear1_inverse_model': ('', 'inverse model file for gear 1 (clutch 1)'),
        'gear2_inverse_model': ('', 'inverse model file for gear 2 (clutch 2)'),
    }
    defaults = ControllerConfig().gains
    for gear in (1, 2):
        g = defaults[gear]
        specs.update({
            f'gear{gear}.kp': (g.kp, 'proportional gain, A/(N*m)'),
            f'gear{gear}.ki': (g.ki, 'integral gain, A/(N*m*s)'),
            f'gear{gear}.kd': (g.kd, 'derivative gain, A*s/(N*m)'),
            f'gear{gear}.derivative_filter_s': (g.derivative_filter_s, 'derivative filter, s'),
            f'gear{gear}.tracking_gain': (0.0, 'anti-windup back-calculation gain, 1/s '
                                          '(0: ki/kp)'),
        })
    return specs


def _gains(values: dict, gear: int) -> PidGains:
    tracking = float(values[f'gear{gear}.tracking_gain'])
    return PidGains(kp=float(values[f'gear{gear}.kp']), ki=float(values[f'gear{gear}.ki']),
                    kd=float(values[f'gear{gear}.kd']),
                    derivative_filter_s=float(values[f'gear{gear}.derivative_filter_s']),
                    tracking_gain=tracking if tracking > 0 else None)


def _validate(values: dict) -> str | None:
    if values['mode'] not in MODES:
        return f"mode: {values['mode']!r} is not one of {MODES}"
    if values['derivative_on'] not in ('error', 'measurement'):
        return f"derivative_on: {values['derivative_on']!r} is not 'error' or 'measurement'"
    if values['state_every_n'] < 1:
        return f"state_every_n: must be >= 1, got {values['state_every_n']}"
    for key in ('i_max_a', 'dt_nominal_s', 'dt_max_s', 'stale_reference_s',
                'stale_measurement_s', 'reference_wait_s'):
        if not values[key] > 0:
            return f'{key}: must be positive, got {values[key]}'
    for gear in (1, 2):
        tracking = values[f'gear{gear}.tracking_gain']
        if not (np.isfinite(tracking) and tracking >= 0):
            return (f'gear{gear}.tracking_gain: must be 0 (auto: ki/kp) or positive, '
                    f'got {tracking}')
        try:
            _gains(values, gear)
        except ValueError as exc:
            return f'gear{gear}.{exc}'
    return None


class TorqueControllerNode(Node):
    """Feedforward-PID torque controller."""

    def __init__(self, **node_options):
        """Declare parameters, load model files, wire topics."""
        super().__init__('torque_controller', allow_undeclared_parameters=True, **node_options)
        self._specs = _parameter_specs()
        self.core = None
        declare_parameters(self, self._specs, self._validate_and_apply)
        values = parameter_values(self, self._specs)
        config = ControllerConfig(mode=values['mode'], gains={1: _gains(values, 1),
                                                               2: _gains(values, 2)},
                                  derivative_on=values['derivative_on'],
                                  i_max_a=float(values['i_max_a']),
                                  dt_nominal_s=float(values['dt_nominal_s']),
                                  dt_max_s=float(values['dt_max_s']))
        self.core = TorqueControlCore(config)
        self.values = values
        for gear in (1, 2):
            path = values[f'gear{gear}_inverse_model']
            if path:
                error = self._load_model(gear, path)
                if error:
                    raise ValueError(error)
        self.references: dict[int, TorqueReference] = {}
        self.latest_reference: TorqueReference | None = None
        self.pending: BenchMeasurement | None = None
        self.reference_lost = False  # a wait for a reference ran out; cleared by a reference
        self.pending_since = 0.0
        self.last_measurement_wall = None
        self.last_index = -1
        self.last_commands = np.zeros(2)
        self.command_pub = self.create_publisher(ClutchCurrents, 'current_command',
                                                 RECORDED_STREAM_QOS)
        self.state_pub = self.create_publisher(ControllerState, 'controller_state',
                                               RECORDED_STREAM_QOS)
        # Depth 1: after a stall only the newest measurement is handled, never a queue of
        # stale ones (lockstep sends one at a time, so nothing is lost there).
        self.create_subscription(BenchMeasurement, 'measurement', self._on_measurement,
                                 NEWEST_QOS)
        self.dropped_measurements = 0
        self._last_control_s = None  # sample time of the latest controlled step
        self._drop_log_wall = -float('inf')
        self.create_subscription(TorqueReference, 'torque_reference', self._on_reference,
                                 STREAM_QOS)
        self.create_subscription(StateSpaceModel, 'models', self._on_model, LATCHED_QOS)
        self.create_timer(0.02, self._on_timer)
        self.get_logger().info(f"torque controller ready: mode {values['mode']}")

    def _load_model(self, gear: int, path: str) -> str | None:
        """Load and install an inverse model file; an error text, or None when installed."""
        try:
            model = LinearModel.load(path)
        except IdentificationError as exc:
            return f'gear{gear}_inverse_model: {exc}'
        error = self.core.set_model(gear, model)
        if error:
            return f'gear{gear}_inverse_model: {error}'
        self.get_logger().info(f'gear {gear} feedforward: {model.model_id} ({path})')
        return None

    def _validate_and_apply(self, values: dict) -> str | None:
        error = _validate(values)
        if error is None and self.core is not None:
            for gear in (1, 2):  # a live set of a model file loads it, or is refused
                path = values[f'gear{gear}_inverse_model']
                if path and path != self.values[f'gear{gear}_inverse_model']:
                    error = self._load_model(gear, path)
                    if error:
                        return error
            previous = self.values
            self.values = values
            if values['mode'] != previous['mode']:
                self.core.set_mode(values['mode'])
                self.core.pid.enable(float(self.last_commands[self.core.active_clutch - 1]))
            for gear in (1, 2):
                gains = _gains(values, gear)
                if gains != self.core.config.gains[gear]:
                    self.core.set_gains(gear, gains)
            if values['enabled'] and not previous['enabled']:
                if values['reset_on_enable']:
                    self.core.reset()
                else:  # bumpless: continue from the (zero) command applied while disabled
                    self.core.pid.enable(float(self.last_commands[self.core.active_clutch - 1]))
        return error

    # --- inputs --------------------------------------------------------------------------

    def _on_model(self, msg: StateSpaceModel) -> None:
        if msg.direction != StateSpaceModel.DIRECTION_INVERSE:
            return
        try:
            model = model_from_msg(msg)
        except IdentificationError as exc:
            self.get_logger().warn(f'model {msg.model_id!r} refused: {exc}')
            return
        error = self.core.set_model(int(msg.gear), model)
        if error:
            self.get_logger().warn(f'model refused, gear {msg.gear} keeps its model: {error}')
        else:
            self.get_logger().info(f'gear {msg.gear} feedforward now {model.model_id}')

    def _on_reference(self, msg: TorqueReference) -> None:
        self.reference_lost = False
        self.references[msg.sample_index] = msg
        self.latest_reference = msg
        if len(self.references) > 2000:
            for index in sorted(self.references)[:1000]:
                del self.references[index]
        if self.pending is not None and msg.sample_index >= self.pending.sample_index:
            pending, self.pending = self.pending, None
            self._control(pending)

    def _on_measurement(self, msg: BenchMeasurement) -> None:
        self.last_measurement_wall = time.monotonic()
        if msg.sample_index == self.last_index or \
                (self.pending is not None and msg.sample_index == self.pending.sample_index):
            return  # a lockstep step offered again: answered already, or waiting
        if self.latest_reference is None:
            # Nothing to track yet: stay silent, so a lockstep bench does not start before
            # the scheduler is connected (the driver stays disarmed, currents zero).
            return
        # After one wait ran out the scheduler is taken as gone: no more waiting (each step
        # would take reference_wait_s) until a reference arrives again. Nor while the driver
        # overrides this node (its safe state answers each step at once, so the plant runs
        # ahead of the scheduler): waiting would not end until reference_wait_s had passed,
        # with the bench in the safe state all that time.
        if self.values['wait_for_reference'] and not self.reference_lost and \
                not msg.status & _SAFE_STATE_BITS and \
                msg.sample_index not in self.references and \
                (self.latest_reference is None or
                 self.latest_reference.sample_index < msg.sample_index):
            if self.pending is None:  # the wait is timed from its first measurement
                self.pending_since = time.monotonic()
            self.pending = msg
            return
        self._control(msg)

    def _on_timer(self) -> None:
        now = time.monotonic()
        if self.pending is not None and now - self.pending_since > self.values['reference_wait_s']:
            pending, self.pending = self.pending, None
            self.reference_lost = True
            self.get_logger().warn(f"no torque reference for {self.values['reference_wait_s']}"
                                   ' s: going on without waiting for one')
            self._control(pending)  # the latest reference, until it is stale: then zero
        if self.last_measurement_wall is not None and \
                now - self.last_measurement_wall > self.values['stale_measurement_s'] and \
                self.values['enabled'] and np.any(self.last_commands != 0):
            self.get_logger().warn('measurements stopped: commanding zero current')
            # stamped with the step already answered: a lockstep plant must not take it as
            # the answer to a step this node has not seen
            self._publish_command(self.last_index, np.zeros(2), None)

    # --- control -------------------------------------------------------------------------

    def _reference_for(self, msg: BenchMeasurement) -> TorqueReference | None:
        ref = self.references.get(msg.sample_index)
        if ref is None and self.latest_reference is not None and \
                self.latest_reference.sample_index <= msg.sample_index:
            ref = self.latest_reference  # the usual miss: no newer reference has come yet
        elif ref is None:
            earlier = [k for k in self.references if k <= msg.sample_index]
            ref = self.references[max(earlier)] if earlier else None
        if ref is None:
            return None
        age = seconds_from_stamp(msg.header.stamp) - seconds_from_stamp(ref.header.stamp)
        return ref if age <= self.values['stale_reference_s'] else None

    def _control(self, msg: BenchMeasurement) -> None:
        if self.last_index >= 0 and msg.sample_index > self.last_index + 1:
            self.dropped_measurements += msg.sample_index - self.last_index - 1
            if time.monotonic() - self._drop_log_wall > 1.0:
                self._drop_log_wall = time.monotonic()
                self.get_logger().warn(
                    f'acting on the newest measurement: {self.dropped_measurements} older '
                    'ones skipped so far')
        self.last_index = msg.sample_index
        ref = self._reference_for(msg)
        t = seconds_from_stamp(msg.header.stamp)
        if not self.values['enabled']:
            self.last_commands = np.zeros(2)  # a bumpless enable starts from rest
            return
        if ref is None:
            self._publish_command(msg.sample_index, np.zeros(2), None, msg, ref)
            return
        reference = Reference(
            int(ref.gear) or 1, (ref.torque_nm, ref.torque_rate_nm_s, ref.torque_accel_nm_s2),
            (ref.clutch1_torque_nm, ref.clutch1_torque_rate_nm_s, ref.clutch1_torque_accel_nm_s2),
            (ref.clutch2_torque_nm, ref.clutch2_torque_rate_nm_s, ref.clutch2_torque_accel_nm_s2))
        if reference.clutch1[0] == 0.0 and reference.clutch2[0] == 0.0:
            reference.clutch1 = reference.clutch2 = None  # no split given: the gear's clutch
        # The driver did not apply this node's commands (its safe state), or samples were
        # missed for longer than dt_max_s (a stall): restart bumpless from the current that
        # really flows, rather than integrate the gap.
        gap = self._last_control_s is not None and t - self._last_control_s > \
            self.values['dt_max_s']
        applied = None
        if msg.status & _SAFE_STATE_BITS or gap:
            applied = float((msg.clutch1_current_a, msg.clutch2_current_a)[
                self.core.active_clutch - 1])
        self._last_control_s = t
        step = self.core.step(t, reference, msg.output_torque_nm, applied_a=applied)
        self._publish_command(msg.sample_index, step.commands, step, msg, ref)

    def _publish_command(self, index, commands, step, measurement=None, ref=None) -> None:
        self.last_commands = np.asarray(commands, dtype=float)
        command = ClutchCurrents(sample_index=int(index), clutch1_current_a=float(commands[0]),
                                 clutch2_current_a=float(commands[1]))
        if measurement is not None:
            command.header.stamp = measurement.header.stamp
        command.header.frame_id = 'bench'
        self.command_pub.publish(command)
        if int(index) % self.values['state_every_n']:
            return
        state = ControllerState(sample_index=int(index), mode=_MODE_CODES[self.values['mode']],
                                gear=int(self.core.active_clutch),
                                enabled=bool(self.values['enabled'] and step is not None),
                                clutch1_command_a=float(commands[0]),
                                clutch2_command_a=float(commands[1]))
        state.header.stamp = command.header.stamp
        if measurement is not None:
            state.measured_torque_nm = float(measurement.output_torque_nm)
        if ref is not None:
            state.reference_torque_nm = float(ref.torque_nm)
            state.error_nm = state.reference_torque_nm - state.measured_torque_nm
        if step is not None:
            state.clutch1_feedforward_a = float(step.feedforward[0])
            state.clutch2_feedforward_a = float(step.feedforward[1])
            state.p_term_a, state.i_term_a, state.d_term_a = step.p, step.i, step.d
            state.saturated = bool(step.saturated)
        ff = self.core.feedforward.get(self.core.active_clutch)
        state.model_id = ff.model.model_id if ff is not None else ''
        self.state_pub.publish(state)


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros torque_controller`."""
    run_node(TorqueControllerNode, args)


if __name__ == '__main__':
    main()
