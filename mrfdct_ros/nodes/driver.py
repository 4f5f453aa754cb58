"""Driver node: the only path to the coils (`ros2 run mrfdct_ros driver`).

Subscribes current_command (ClutchCurrents), emergency_stop (std_msgs/Bool, transient-local;
latched until ~/reset), gear_state (GearState: shift_active allows both clutches). Publishes
measurement (calibrated BenchMeasurement with status bits) and /diagnostics. Backends:
* sim: raw_measurement from the plant in, coil_drive to the plant out, one command per step
  (in lockstep, the safe state is driven by answering each measurement itself).
* udp: the bench controller protocol of docs/udp_protocol.md at command_rate_hz.
All limits, the watchdog, the tie-up interlock and plausibility live in driver/safety.py.
"""

from __future__ import annotations

import socket
import time
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents, GearState
from rclpy.node import Node
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from mrfdct_ros.driver import SafetyConfig, SafetySupervisor
from mrfdct_ros.driver import udp_protocol as proto
from mrfdct_ros.nodes.common import (
    LATCHED_QOS,
    STREAM_QOS,
    declare_parameters,
    parameter_values,
    run_node,
    seconds_from_stamp,
    stamp_from_seconds,
)

__all__ = ['DriverNode', 'main']

_CALIBRATION = {
    'current_gain': (1.0, 'measured current = gain * raw + offset'),
    'current_offset_a': (0.0, 'current calibration offset, A'),
    'torque_gain': (1.0, 'measured torque = gain * raw + offset'),
    'torque_offset_nm': (0.0, 'torque calibration offset, N*m'),
}
_UDP = {
    'bench_address': ('127.0.0.1', 'bench controller IP address (udp backend)', True),
    'bench_port': (5600, 'bench controller UDP port (udp backend)', True),
    'local_address': ('127.0.0.1', 'local address to bind (udp backend)', True),
    'local_port': (0, 'local UDP port, 0 = any (udp backend)', True),
    'command_rate_hz': (1000.0, 'command datagram rate (udp backend), Hz', True),
}


def _parameter_specs() -> dict[str, tuple]:
    specs = {'backend': ('sim', 'sim (plant topics) or udp (bench controller)', True),
             'diagnostics_period_s': (1.0, 'period of /diagnostics, s', True),
             'lockstep_command_timeout_s': (
                 0.25, 'sim: wall time a measured step may wait for its command before the '
                 'driver treats the controller as silent, s')}
    specs.update({f.name: (f.default, f'safety: {f.name} (unit in the name)')
                  for f in fields(SafetyConfig)})
    specs.update(_CALIBRATION)
    specs.update(_UDP)
    return specs


def _safety_config(values: dict) -> SafetyConfig:
    return SafetyConfig(**{f.name: float(values[f.name]) for f in fields(SafetyConfig)})


def _validate(values: dict) -> str | None:
    if values['backend'] not in ('sim', 'udp'):
        return f"backend: {values['backend']!r} is not 'sim' or 'udp'"
    try:
        _safety_config(values)
    except ValueError as exc:
        return str(exc)
    if not values['lockstep_command_timeout_s'] > 0:
        return 'lockstep_command_timeout_s: must be positive'
    if not values['command_rate_hz'] > 0:
        return 'command_rate_hz: must be positive'
    if not 0 <= values['bench_port'] < 65536 or not 0 <= values['local_port'] < 65536:
        return 'bench_port/local_port: must be 0..65535'
    return None


class DriverNode(Node):
    """Current driver with its safety supervisor."""

    def __init__(self):
        """Declare parameters, build the supervisor and the backend."""
        super().__init__('driver')
        self._specs = _parameter_specs()
        declare_parameters(self, self._specs, self._validate_and_apply)
        values = parameter_values(self, self._specs)
        self.backend = values['backend']
        self.supervisor = SafetySupervisor(_safety_config(values))
        self.calibration = {k: float(values[k]) for k in _CALIBRATION}
        self.counts = {'commands': 0, 'measurements': 0, 'duplicates': 0, 'udp_bad': 0}
        self._rate_mark = (time.monotonic(), 0, 0)
        self._rates = (0.0, 0.0)
        self.last_index = None
        self.last_sample_s = None
        self.measurement_pub = self.create_publisher(BenchMeasurement, 'measurement', STREAM_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(ClutchCurrents, 'current_command', self._on_command, STREAM_QOS)
        self.create_subscription(Bool, 'emergency_stop', self._on_estop, LATCHED_QOS)
        self.create_subscription(GearState, 'gear_state', self._on_gear_state, LATCHED_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        if self.backend == 'sim':
            self.coil_pub = self.create_publisher(ClutchCurrents, 'coil_drive', STREAM_QOS)
            self.create_subscription(BenchMeasurement, 'raw_measurement', self._on_raw,
                                     STREAM_QOS)
            self.hardware_id = 'sim'
            self.pending_since = None  # wall time the latest step started waiting
            self.command_wait_s = float(values['lockstep_command_timeout_s'])
            self.create_timer(min(self.command_wait_s / 5.0, 0.02), self._on_silence_check)
        else:
            self._open_udp(values)
        self.create_timer(float(values['diagnostics_period_s']), self._publish_diagnostics)
        self.get_logger().info(f'driver ready: {self.hardware_id} backend')

    def _validate_and_apply(self, values: dict) -> str | None:
        error = _validate(values)
        if error is None and hasattr(self, 'supervisor'):
            self.supervisor.config = _safety_config(values)
            self.calibration = {k: float(values[k]) for k in _CALIBRATION}
        return error

    # --- inputs --------------------------------------------------------------------------

    def _now_s(self) -> float:
        """The sample clock: the latest measurement's time (wall clock before any)."""
        if self.backend == 'sim' and self.last_sample_s is not None:
            return self.last_sample_s
        return time.monotonic()

    def _on_command(self, msg: ClutchCurrents) -> None:
        self.counts['commands'] += 1
        now = self._now_s()
        self.supervisor.command(now, msg.clutch1_current_a, msg.clutch2_current_a)
        if self.backend == 'sim' and not self.supervisor.safe_state:
            self.pending_since = None
            self._drive(now, msg.sample_index)

    def _on_estop(self, msg: Bool) -> None:
        self.supervisor.set_emergency_stop(msg.data)
        if msg.data:
            self.get_logger().error('emergency stop asserted: currents to zero, latched')

    def _on_gear_state(self, msg: GearState) -> None:
        self.supervisor.set_shift_active(msg.shift_active)

    def _calibrated(self, i1: float, i2: float, torque: float) -> tuple[float, float, float]:
        c = self.calibration
        return (c['current_gain'] * i1 + c['current_offset_a'],
                c['current_gain'] * i2 + c['current_offset_a'],
                c['torque_gain'] * torque + c['torque_offset_nm'])

    def _publish_measurement(self, stamp, index, i1, i2, torque, speed_in, speed_out,
                             repeat: bool = False) -> None:
        if not repeat:
            self.counts['measurements'] += 1
        i1, i2, torque = self._calibrated(i1, i2, torque)
        was_faulted = set(self.supervisor.latched)
        self.supervisor.measurement(seconds_from_stamp(stamp) if self.backend == 'sim'
                                    else time.monotonic(), i1, i2, torque)
        for kind in set(self.supervisor.latched) - was_faulted:
            self.get_logger().error(f'fault latched: {self.supervisor.latched[kind]}')
        msg = BenchMeasurement(sample_index=index, clutch1_current_a=i1, clutch2_current_a=i2,
                               output_torque_nm=torque, input_speed_rad_s=speed_in,
                               output_speed_rad_s=speed_out, status=self.supervisor.status())
        msg.header.stamp = stamp
        msg.header.frame_id = 'bench'
        self.measurement_pub.publish(msg)

    # --- sim backend ---------------------------------------------------------------------

    def _on_raw(self, msg: BenchMeasurement) -> None:
        if msg.sample_index == self.last_index:
            # The lockstep plant offering a step again (nobody answered it yet): pass it on
            # so that a controller that joined late sees it too.
            self.counts['duplicates'] += 1
            self._publish_measurement(msg.header.stamp, msg.sample_index,
                                      msg.clutch1_current_a, msg.clutch2_current_a,
                                      msg.output_torque_nm, msg.input_speed_rad_s,
                                      msg.output_speed_rad_s, repeat=True)
            if self.supervisor.safe_state and self.supervisor.armed:
                self._drive(self._now_s(), msg.sample_index)
            return
        self.last_index = msg.sample_index
        self.last_sample_s = seconds_from_stamp(msg.header.stamp)
        self._publish_measurement(msg.header.stamp, msg.sample_index, msg.clutch1_current_a,
                                  msg.clutch2_current_a, msg.output_torque_nm,
                                  msg.input_speed_rad_s, msg.output_speed_rad_s)
        now = self.last_sample_s
        cfg = self.supervisor.config
        stale = self.supervisor.armed and now - self.supervisor.last_command_s > \
            cfg.watchdog_timeout_s
        if self.supervisor.safe_state or stale:
            self._drive(now, msg.sample_index)
        elif self.supervisor.armed:
            self.pending_since = time.monotonic()

    def _on_silence_check(self) -> None:
        # A lockstep plant waits for every step, so a silent controller freezes the sample
        # clock; wall time tells the driver to take over with the safe state.
        if self.pending_since is None or \
                time.monotonic() - self.pending_since < self.command_wait_s:
            return
        self.pending_since = None
        self.supervisor.last_command_s = -float('inf')  # the sample-clock watchdog trips now
        self._drive(self._now_s(), self.last_index)

    def _drive(self, now: float, index: int) -> None:
        was_watchdog = self.supervisor.watchdog_active
        out = self.supervisor.output(now)
        if self.supervisor.watchdog_active and not was_watchdog:
            self.get_logger().warn(
                f'watchdog: no current command for {self.supervisor.config.watchdog_timeout_s}'
                ' s; ramping both currents to zero')
        msg = ClutchCurrents(sample_index=index, clutch1_current_a=float(out[0]),
                             clutch2_current_a=float(out[1]))
        msg.header.stamp = stamp_from_seconds(now)
        self.coil_pub.publish(msg)

    # --- udp backend ---------------------------------------------------------------------

    def _open_udp(self, values: dict) -> None:
        self.bench = (values['bench_address'], int(values['bench_port']))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((values['local_address'], int(values['local_port'])))
        self.sock.setblocking(False)
        self.sequence = 0
        self.feedback_filter = proto.SequenceFilter()
        self.hardware_id = f'udp:{self.bench[0]}:{self.bench[1]}'
        self.create_timer(1.0 / float(values['command_rate_hz']), self._on_udp_tick)

    def _on_udp_tick(self) -> None:
        now = time.monotonic()
        while True:
            try:
                data = self.sock.recv(256)
            except BlockingIOError:
                break
            except OSError as exc:  # e.g. ICMP port unreachable reported on the socket
                self.counts['udp_bad'] += 1
                self.get_logger().debug(f'udp receive: {exc}')
                break
            try:
                feedback = proto.decode_feedback(data)
            except proto.ProtocolError as exc:
                self.counts['udp_bad'] += 1
                self.get_logger().debug(f'dropped datagram: {exc}')
                continue
            if not self.feedback_filter.accept(feedback.sequence):
                continue
            self._publish_measurement(self.get_clock().now().to_msg(), feedback.sequence,
                                      feedback.clutch1_current_a, feedback.clutch2_current_a,
                                      feedback.output_torque_nm, feedback.input_speed_rad_s,
                                      feedback.output_speed_rad_s)
        if self.supervisor.last_feedback_s is None:
            self.supervisor.last_feedback_s = now  # the silence clock starts with sending
        before = set(self.supervisor.latched)
        self.supervisor.check_feedback(now)
        for kind in set(self.supervisor.latched) - before:
            self.get_logger().error(f'fault latched: {self.supervisor.latched[kind]}')
        out = self.supervisor.output(now)
        self.sequence += 1
        datagram = proto.encode_command(proto.Command(
            sequence=self.sequence, stamp_ns=time.monotonic_ns(),
            clutch1_current_a=float(out[0]), clutch2_current_a=float(out[1]),
            flags=proto.FLAG_SAFE_STATE if self.supervisor.safe_state else 0))
        try:
            self.sock.sendto(datagram, self.bench)
        except OSError as exc:
            self.counts['udp_bad'] += 1
            self.get_logger().debug(f'udp send: {exc}')

    # --- services, diagnostics -----------------------------------------------------------

    def _on_reset(self, request, response):
        response.success, response.message = self.supervisor.reset()
        if self.backend == 'udp':
            self.feedback_filter = proto.SequenceFilter()
        self.get_logger().info(f'reset: {response.message}')
        return response

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        mark_t, mark_c, mark_m = self._rate_mark
        elapsed = max(now - mark_t, 1e-9)
        rates = ((self.counts['commands'] - mark_c) / elapsed,
                 (self.counts['measurements'] - mark_m) / elapsed)
        self._rate_mark = (now, self.counts['commands'], self.counts['measurements'])
        sup = self.supervisor
        if sup.latched:
            level, message = DiagnosticStatus.ERROR, '; '.join(sup.latched.values())
        elif sup.watchdog_active:
            level, message = DiagnosticStatus.WARN, 'watchdog: no fresh current command'
        else:
            level, message = DiagnosticStatus.OK, 'ok' if sup.armed else 'idle (no command yet)'
        values = {'backend': self.backend, 'command_rate_hz': f'{rates[0]:.1f}',
                  'measurement_rate_hz': f'{rates[1]:.1f}',
                  'output_a': f'{sup.output_a[0]:.4f},{sup.output_a[1]:.4f}',
                  'faults': ','.join(sorted(sup.latched)) or 'none',
                  'watchdog_trips': str(sup.watchdog_trips), 'status_bits': str(sup.status()),
                  **{k: str(v) for k, v in self.counts.items()}}
        if self.backend == 'udp':
            values.update(udp_lost=str(self.feedback_filter.lost),
                          udp_reordered=str(self.feedback_filter.dropped_old))
        status = DiagnosticStatus(level=level, name='mrfdct_ros: driver', message=message,
                                  hardware_id=self.hardware_id,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros driver`."""
    run_node(DriverNode, args)


if __name__ == '__main__':
    main()
