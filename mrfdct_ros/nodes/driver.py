"""Driver node: the only path to the coils (`ros2 run mrfdct_ros driver`).

Subscribes current_command (ClutchCurrents), emergency_stop (std_msgs/Bool, transient-local;
latched until ~/reset), gear_state (GearState: shift_active allows both clutches). Publishes
measurement (calibrated BenchMeasurement with status bits) and /diagnostics. Backends:
* sim: raw_measurement from the plant in, coil_drive to the plant out, one command per step
  (in lockstep, the safe state is driven by answering each measurement itself).
* udp: the bench controller protocol of docs/udp_protocol.md: feedback is read and published
  as it arrives (a receive thread), a command datagram goes out as the controller's command
  arrives, and a timer resends the current output when none went out for keepalive_period_s.
At start-up the e-stop state is unknown until a latched emergency_stop arrives or
estop_startup_hold_s has passed: until then nothing is measured or commanded (a lockstep plant
waits at its first step); later, a matched latched publisher whose state is still on its way
counts as an asserted e-stop (driver/estop_watch.py).
All limits, the watchdog, the tie-up interlock and plausibility live in driver/safety.py.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents, GearState
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import qos_policy_name_from_kind
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from mrfdct_ros.driver import LatchedEstopWatch, SafetyConfig, SafetySupervisor
from mrfdct_ros.driver import udp_protocol as proto
from mrfdct_ros.driver.udp_link import UdpLink
from mrfdct_ros.nodes.common import (
    LATCHED_QOS,
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    Range,
    apply_scheduling,
    declare_parameters,
    parameter_values,
    run_node,
    seconds_from_stamp,
    stamp_from_seconds,
)

__all__ = ['DriverNode', 'main']

_CALIBRATION = {
    'current_gain': (1.0, 'measured current = gain * raw + offset; finite, 0.001..1000 in '
                     'magnitude (a zero gain would hide the sensor)'),
    'current_offset_a': (0.0, 'current calibration offset, A; finite, within '
                         '+-current_plausible_a'),
    'torque_gain': (1.0, 'measured torque = gain * raw + offset; finite, 0.001..1000 in '
                    'magnitude (a zero gain would hide the sensor)'),
    'torque_offset_nm': (0.0, 'torque calibration offset, N*m; finite, within '
                         '+-torque_limit_nm'),
}
_GAIN_RANGE = (1e-3, 1e3)
# The topics that can move or stop the coils: an offer the driver cannot hear is reported.
_SAFETY_TOPICS = ('current_command', 'emergency_stop', 'gear_state')
_UDP = {
    'bench_address': ('127.0.0.1', 'bench controller IP address (udp backend)', True),
    'bench_port': (5600, 'bench controller UDP port (udp backend)', True, Range(0, 65535)),
    'local_address': ('127.0.0.1', 'local address to bind (udp backend)', True),
    'local_port': (0, 'local UDP port, 0 = any (udp backend)', True, Range(0, 65535)),
    'command_rate_hz': (1000.0, 'udp: the bench loop rate; at most max_datagrams_per_tick '
                        'datagrams are read per period, Hz', True),
    'keepalive_period_s': (0.005, 'udp: commands go out as they arrive; when none has for '
                           'this long, the current output (the last command through the '
                           'limits, or the ramp to zero) is sent again; 0.0005..0.05 (within '
                           "the bench controller's own watchdog), s", True,
                           Range(0.0005, 0.05)),
    'max_datagrams_per_tick': (32, 'udp: most datagrams read per command period; the rest '
                               'wait (a flood cannot starve the commands)', True,
                               Range(1, 10000)),
}


def _parameter_specs() -> dict[str, tuple]:
    specs = {'backend': ('sim', 'sim (plant topics) or udp (bench controller)', True),
             'diagnostics_period_s': (1.0, 'period of /diagnostics, s', True),
             'lockstep_command_timeout_s': (
                 2.0, 'sim: wall time a measured step may wait for its command before the '
                 'driver treats the controller as silent, s'),
             'command_index_window': (
                 1000, 'a command must carry the sample_index of one of the latest this many '
                 'measurements (or the next one); others come from a source that does not '
                 'close the loop and are refused, samples', True, Range(1, 10**7)),
             'sim_feedback_timeout_s': (
                 1.5, 'sim: wall time without a plant sample (a lockstep plant offers a '
                 'waiting step again every 0.5 s) after which a feedback fault latches, while '
                 'armed (the sample clock stops with the plant), s'),
             'estop_startup_hold_s': (
                 1.0, 'wall time after start-up for a latched emergency_stop to arrive over '
                 'discovery; until one does (or this has passed), the e-stop state is unknown: '
                 'no measurement is published, no command accepted and the coils get zero; '
                 '0 = no wait, s', True, Range(0.0, 30.0)),
             'estop_state_max_wait_s': (
                 5.0, 'a matched latched emergency_stop publisher whose state has not arrived '
                 'counts as an asserted e-stop (not latched) for at most this long, s', True,
                 Range(0.1, 60.0))}
    # the coil ceiling is hardware: read-only, so no live set can raise the limits past it
    specs.update({f.name: (f.default, f'safety: {f.name} (unit in the name)',
                           f.name == 'coil_max_current_a')
                  for f in fields(SafetyConfig)})
    specs.update(_CALIBRATION)
    specs.update(_UDP)
    return specs


def _locked(method):
    """Run a method under the node's lock: the udp receive thread shares the supervisor."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self.lock:
            return method(self, *args, **kwargs)
    return wrapper


def _safety_config(values: dict) -> SafetyConfig:
    return SafetyConfig(**{f.name: float(values[f.name]) for f in fields(SafetyConfig)})


def _validate(values: dict) -> str | None:
    if values['backend'] not in ('sim', 'udp'):
        return f"backend: {values['backend']!r} is not 'sim' or 'udp'"
    try:
        config = _safety_config(values)
    except (ValueError, TypeError) as exc:
        return str(exc)
    for key in _CALIBRATION:
        if not math.isfinite(values[key]):
            return f'{key}: must be finite, got {values[key]}'
    for key in ('current_gain', 'torque_gain'):
        if not _GAIN_RANGE[0] <= abs(values[key]) <= _GAIN_RANGE[1]:
            return (f'{key}: {values[key]} is outside {_GAIN_RANGE[0]}..{_GAIN_RANGE[1]} in '
                    'magnitude (a zero gain would hide the sensor)')
    if abs(values['current_offset_a']) >= config.current_plausible_a:
        return (f"current_offset_a: {values['current_offset_a']} A is not within "
                f'+-current_plausible_a ({config.current_plausible_a} A)')
    if abs(values['torque_offset_nm']) >= config.torque_limit_nm:
        return (f"torque_offset_nm: {values['torque_offset_nm']} N*m is not within "
                f'+-torque_limit_nm ({config.torque_limit_nm} N*m)')
    for key in ('lockstep_command_timeout_s', 'sim_feedback_timeout_s'):
        if not (math.isfinite(values[key]) and values[key] > 0):
            return f'{key}: must be positive and finite, got {values[key]}'
    if not values['command_rate_hz'] > 0:
        return 'command_rate_hz: must be positive'
    return None


class DriverNode(Node):
    """Current driver with its safety supervisor."""

    def __init__(self, **node_options):
        """Declare parameters, build the supervisor and the backend."""
        super().__init__('driver', allow_undeclared_parameters=True, **node_options)
        self.lock = threading.Lock()
        self.link: UdpLink | None = None
        self._specs = _parameter_specs()
        declare_parameters(self, self._specs, self._validate_and_apply)
        values = parameter_values(self, self._specs)
        self.backend = values['backend']
        self.supervisor = SafetySupervisor(_safety_config(values))
        self.calibration = {k: float(values[k]) for k in _CALIBRATION}
        self.counts = {'commands': 0, 'measurements': 0, 'duplicates': 0, 'udp_bad': 0,
                       'foreign_commands': 0, 'command_conflicts': 0, 'held_commands': 0}
        self._bad_logged_at = -float('inf')  # time.monotonic() of the last bad-datagram line
        self.command_window = int(values['command_index_window'])
        self.latest_measurement_index: int | None = None
        self._last_command = (None, 0.0, 0.0)  # (sample_index, clutch1, clutch2)
        self._source_marks = (0, 0)  # counts at the last diagnostics
        self._source_log_wall = -float('inf')
        self._rate_mark = (time.monotonic(), 0, 0)
        self._rates = (0.0, 0.0)
        self.last_index = None
        self.last_sample_s = None
        self.last_sample_wall = None  # sim: wall time of the latest plant sample
        self.qos_incompatible: dict[str, str] = {}  # topic -> what was offered
        self._shift_expiries = 0
        # A driver must not drive the coils before it could have heard a latched e-stop: the
        # latched sample arrives only once discovery has matched its publisher.
        self.estop_watch = LatchedEstopWatch(time.monotonic(),
                                             float(values['estop_startup_hold_s']),
                                             float(values['estop_state_max_wait_s']))
        self.supervisor.set_estop_unknown(self.estop_watch.holding)
        self._started = False  # the start-up wait for the e-stop state is over
        self._held_raw: BenchMeasurement | None = None  # sim: the step waiting meanwhile
        self.measurement_pub = self.create_publisher(BenchMeasurement, 'measurement',
                                                     RECORDED_STREAM_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(ClutchCurrents, 'current_command', self._on_command, STREAM_QOS,
                                 event_callbacks=self._safety_events('current_command'))
        # E-stop from any reliable publisher: a latched one (heard at start-up too) and a
        # volatile one such as `ros2 topic pub`, which a transient-local reader cannot match.
        # Only the volatile reader reports offers it cannot hear (best-effort ones).
        self.create_subscription(Bool, 'emergency_stop', self._on_latched_estop, LATCHED_QOS,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     incompatible_qos=lambda _: None,
                                     matched=self._on_latched_estop_matched,
                                     use_default_callbacks=False))
        self.create_subscription(Bool, 'emergency_stop', self._on_estop, STREAM_QOS,
                                 event_callbacks=self._safety_events('emergency_stop'))
        self.create_subscription(GearState, 'gear_state', self._on_gear_state, LATCHED_QOS,
                                 event_callbacks=self._safety_events(
                                     'gear_state', matched=self._on_gear_state_matched))
        self.create_service(Trigger, '~/reset', self._on_reset)
        if self.backend == 'sim':
            self.coil_pub = self.create_publisher(ClutchCurrents, 'coil_drive', STREAM_QOS)
            self.create_subscription(BenchMeasurement, 'raw_measurement', self._on_raw,
                                     STREAM_QOS)
            self.hardware_id = 'sim'
            self.pending_since = None  # wall time the latest step started waiting
            self.command_wait_s = float(values['lockstep_command_timeout_s'])
            self.sim_feedback_timeout_s = float(values['sim_feedback_timeout_s'])
            self.create_timer(min(self.command_wait_s / 5.0, 0.02), self._on_silence_check)
        else:
            self._open_udp(values)
        self.create_timer(float(values['diagnostics_period_s']), self._publish_diagnostics)
        self.get_logger().info(f'driver ready: {self.hardware_id} backend')

    def _safety_events(self, topic: str, matched=None) -> SubscriptionEventCallbacks:
        def incompatible(event) -> None:
            policy = qos_policy_name_from_kind(event.last_policy_kind)
            self.qos_incompatible[topic] = f'{policy} ({event.total_count} offers)'
            self.get_logger().error(
                f'{self.resolve_topic_name(topic)}: a publisher offers incompatible QoS '
                f'({policy}); its messages cannot reach the driver')
        return SubscriptionEventCallbacks(incompatible_qos=incompatible, matched=matched)

    def _validate_and_apply(self, values: dict) -> str | None:
        error = _validate(values)
        if error is None and hasattr(self, 'supervisor'):
            with self.lock:
                self.supervisor.config = _safety_config(values)
                self.calibration = {k: float(values[k]) for k in _CALIBRATION}
        return error

    # --- inputs --------------------------------------------------------------------------

    def _now_s(self) -> float:
        """The sample clock: the latest measurement's time (wall clock before any)."""
        if self.backend == 'sim' and self.last_sample_s is not None:
            return self.last_sample_s
        return time.monotonic()

    def _source_problem(self, text: str) -> None:
        if time.monotonic() - self._source_log_wall > 1.0:  # at most once a second
            self._source_log_wall = time.monotonic()
            self.get_logger().error(text)

    @_locked
    def _on_command(self, msg: ClutchCurrents) -> None:
        if self._starting():
            self.counts['held_commands'] += 1
            return
        # One closed loop drives the coils: a command answers a recent measurement. Anything
        # else (a second publisher, `ros2 topic pub`) is refused and reported.
        latest, k = self.latest_measurement_index, msg.sample_index
        if latest is None or not latest - self.command_window <= k <= latest + 1:
            self.counts['foreign_commands'] += 1
            self._source_problem(
                f'current_command for sample {k} refused: not one of the latest '
                f'{self.command_window} measurements (latest {latest}); a second command '
                f'source? ({self.counts["foreign_commands"]} refused so far)')
            return
        index, c1, c2 = self._last_command
        # A zero for the sample answered last is the safe state, not a second source: the
        # controller sends one when its measurements stop (stamped with that sample).
        safe_stop = msg.clutch1_current_a == 0.0 and msg.clutch2_current_a == 0.0
        if k == index and not safe_stop and \
                (msg.clutch1_current_a, msg.clutch2_current_a) != (c1, c2):
            self.counts['command_conflicts'] += 1
            self._source_problem(
                f'two different current commands for sample {k}: more than one command '
                f'source ({self.counts["command_conflicts"]} conflicts so far)')
        self._last_command = (k, msg.clutch1_current_a, msg.clutch2_current_a)
        self.counts['commands'] += 1
        now = self._now_s()
        self.supervisor.command(now, msg.clutch1_current_a, msg.clutch2_current_a)
        if self.backend == 'sim' and not self.supervisor.safe_state:
            if msg.sample_index == self.last_index:  # the answer to the waiting step
                self.pending_since = None
            self._drive(now, msg.sample_index)
        elif self.backend == 'udp':
            self._send_command(now, answers=k)

    @_locked
    def _on_latched_estop_matched(self, event) -> None:
        self._estop_event(self.estop_watch.publisher_matched(time.monotonic(),
                                                             event.current_count))

    @_locked
    def _on_latched_estop(self, msg: Bool) -> None:
        self._set_estop(msg)  # first: a start-up that this ends must not command
        self._estop_event(self.estop_watch.sample(time.monotonic()))

    @_locked
    def _on_estop(self, msg: Bool) -> None:
        self._set_estop(msg)
        if msg.data:  # a volatile release says nothing about latched publishers
            self._estop_event(self.estop_watch.asserted())

    def _set_estop(self, msg: Bool) -> None:
        was_latched = 'emergency_stop' in self.supervisor.latched
        self.supervisor.set_emergency_stop(msg.data)
        if msg.data and not was_latched:
            self.get_logger().error('emergency stop asserted: currents to zero, latched')

    def _starting(self) -> bool:
        """True while the start-up wait for the e-stop state lasts (advanced to now)."""
        if self._started and not self.estop_watch.awaiting:
            return False  # the 1 kHz path: nothing to advance until a publisher matches
        self._estop_event(self.estop_watch.update(time.monotonic()))
        return self.estop_watch.starting

    def _estop_event(self, event: str | None) -> None:
        self.supervisor.set_estop_unknown(self.estop_watch.holding)
        if event is None:
            return
        if self.estop_watch.starting or self._started:  # a wait abandoned later on
            self.get_logger().warn(event)
            return
        self._started = True
        self.get_logger().info(f'e-stop state known ({event}): measurements and commands flow')
        held, self._held_raw = self._held_raw, None
        if held is not None:  # the lockstep plant waits at this step: offer it now
            self._handle_raw(held)

    @_locked
    def _on_gear_state(self, msg: GearState) -> None:
        self.supervisor.set_shift_active(msg.shift_active, self._now_s(),
                                         msg.shift_time_left_s)

    @_locked
    def _on_gear_state_matched(self, event) -> None:
        if event.current_count == 0 and self.supervisor.shift_active:
            self.supervisor.end_shift()
            self.get_logger().error('gear_state publisher lost during a shift: the shift '
                                    'announcement ends (tie-up interlock active again)')

    def _output(self, now: float):
        """The supervisor's output, with what changed on the way logged."""
        was_watchdog = self.supervisor.watchdog_active
        before = set(self.supervisor.latched)
        out = self.supervisor.output(now)
        if self.supervisor.watchdog_active and not was_watchdog:
            self.get_logger().warn(
                f'watchdog: no current command for {self.supervisor.config.watchdog_timeout_s}'
                ' s; ramping both currents to zero')
        if self.supervisor.shift_expiries != self._shift_expiries:
            self._shift_expiries = self.supervisor.shift_expiries
            self.get_logger().error('shift announcement expired (no renewal from the '
                                    'scheduler): tie-up interlock active again')
        for kind in set(self.supervisor.latched) - before:
            self.get_logger().error(f'fault latched: {self.supervisor.latched[kind]}')
        return out

    def _calibrated(self, i1: float, i2: float, torque: float) -> tuple[float, float, float]:
        c = self.calibration
        return (c['current_gain'] * i1 + c['current_offset_a'],
                c['current_gain'] * i2 + c['current_offset_a'],
                c['torque_gain'] * torque + c['torque_offset_nm'])

    def _measurement(self, stamp, index, i1, i2, torque, speed_in, speed_out,
                     repeat: bool = False) -> BenchMeasurement:
        """The calibrated measurement message, after the supervisor has seen the sample."""
        if not repeat:
            self.counts['measurements'] += 1
        i1, i2, torque = self._calibrated(i1, i2, torque)
        was_faulted = set(self.supervisor.latched)
        self.supervisor.measurement(seconds_from_stamp(stamp) if self.backend == 'sim'
                                    else time.monotonic(), i1, i2, torque)
        for kind in set(self.supervisor.latched) - was_faulted:
            self.get_logger().error(f'fault latched: {self.supervisor.latched[kind]}')
        self.latest_measurement_index = index
        msg = BenchMeasurement(sample_index=index, clutch1_current_a=i1, clutch2_current_a=i2,
                               output_torque_nm=torque, input_speed_rad_s=speed_in,
                               output_speed_rad_s=speed_out, status=self.supervisor.status())
        msg.header.stamp = stamp
        msg.header.frame_id = 'bench'
        return msg

    # --- sim backend ---------------------------------------------------------------------

    @_locked
    def _on_raw(self, msg: BenchMeasurement) -> None:
        if self._starting():
            self._held_raw = msg
            return
        self._handle_raw(msg)

    def _handle_raw(self, msg: BenchMeasurement) -> None:
        if msg.sample_index == self.last_index:
            # The lockstep plant offering a step again (nobody answered it yet): pass it on
            # so that a controller that joined late sees it too.
            self.counts['duplicates'] += 1
            self.last_sample_wall = time.monotonic()
            self.measurement_pub.publish(self._measurement(
                msg.header.stamp, msg.sample_index, msg.clutch1_current_a,
                msg.clutch2_current_a, msg.output_torque_nm, msg.input_speed_rad_s,
                msg.output_speed_rad_s, repeat=True))
            if self.supervisor.safe_state and self.supervisor.armed:
                self._drive(self._now_s(), msg.sample_index)
            return
        self.last_index = msg.sample_index
        self.last_sample_s = seconds_from_stamp(msg.header.stamp)
        self.last_sample_wall = time.monotonic()
        self.measurement_pub.publish(self._measurement(
            msg.header.stamp, msg.sample_index, msg.clutch1_current_a, msg.clutch2_current_a,
            msg.output_torque_nm, msg.input_speed_rad_s, msg.output_speed_rad_s))
        now = self.last_sample_s
        cfg = self.supervisor.config
        stale = self.supervisor.armed and now - self.supervisor.last_command_s > \
            cfg.watchdog_timeout_s
        if self.supervisor.safe_state or stale:
            self._drive(now, msg.sample_index)
        elif self.supervisor.armed:
            self.pending_since = time.monotonic()

    @_locked
    def _on_silence_check(self) -> None:
        if self._starting():
            return
        # The sample clock stops with the plant, so a dead plant is seen on wall time only
        # (a live lockstep plant offers a waiting step again every 0.5 s). Checked while
        # armed only: a disarmed driver commands nothing.
        if self.supervisor.armed and self.last_sample_wall is not None and \
                time.monotonic() - self.last_sample_wall > self.sim_feedback_timeout_s and \
                'feedback' not in self.supervisor.latched:
            self.supervisor.latch('feedback', f'no plant sample for '
                                  f'{time.monotonic() - self.last_sample_wall:.3f} s wall '
                                  f'(limit {self.sim_feedback_timeout_s} s)')
            self.get_logger().error(f"fault latched: {self.supervisor.latched['feedback']}")
        # A lockstep plant waits for every step, so a silent controller freezes the sample
        # clock; wall time tells the driver to take over with the safe state.
        if self.pending_since is None or \
                time.monotonic() - self.pending_since < self.command_wait_s:
            return
        self.pending_since = None
        self.supervisor.last_command_s = -float('inf')  # the sample-clock watchdog trips now
        self._drive(self._now_s(), self.last_index)

    def _drive(self, now: float, index: int) -> None:
        out = self._output(now)
        msg = ClutchCurrents(sample_index=index, clutch1_current_a=float(out[0]),
                             clutch2_current_a=float(out[1]))
        msg.header.stamp = stamp_from_seconds(now)
        self.coil_pub.publish(msg)

    # --- udp backend ---------------------------------------------------------------------

    def _open_udp(self, values: dict) -> None:
        self.bench = (values['bench_address'], int(values['bench_port']))
        self.sequence = 0
        self.feedback_filter = proto.SequenceFilter()
        self.bench_status = 0  # status field of the latest accepted feedback
        self.hardware_id = f'udp:{self.bench[0]}:{self.bench[1]}'
        self.keepalive_period_s = float(values['keepalive_period_s'])
        self.link = UdpLink((values['local_address'], int(values['local_port'])), self.bench,
                            1.0 / float(values['command_rate_hz']),
                            int(values['max_datagrams_per_tick']),
                            self._on_datagram, self._on_udp_error,
                            on_thread_start=lambda: apply_scheduling(self))
        self.create_timer(self.keepalive_period_s / 2, self._on_udp_tick)
        self.link.start()

    def destroy_node(self):
        """Stop the udp receive thread before the publishers go."""
        if self.link is not None:
            self.link.close()
        return super().destroy_node()

    def _on_udp_error(self, exc: OSError) -> None:
        self.counts['udp_bad'] += 1
        self._log_bad('udp', exc)

    def _log_bad(self, what: str, exc: Exception) -> None:
        # At most a line a second: under a flood (16 000 datagrams/s read) a log call per
        # datagram more than doubled the receive thread's time, and with it its hold on the
        # interpreter lock that the command path needs.
        now = time.monotonic()
        if now - self._bad_logged_at >= 1.0:
            self._bad_logged_at = now
            self.get_logger().debug(f"{what}: {exc} ({self.counts['udp_bad']} bad so far)")

    def _on_datagram(self, data: bytes) -> None:
        # The receive thread: publish the sample at once, the controller answers it. The
        # publish (the longest part) runs outside the lock, so a command is not held up.
        with self.lock:
            msg = None if self._starting() else self._feedback_measurement(data)
        if msg is not None:
            self.measurement_pub.publish(msg)

    def _feedback_measurement(self, data: bytes) -> BenchMeasurement | None:
        try:
            feedback = proto.decode_feedback(data)
        except proto.ProtocolError as exc:
            self.counts['udp_bad'] += 1
            self._log_bad('dropped datagram', exc)
            return None
        resyncs = self.feedback_filter.resyncs
        if not self.feedback_filter.accept(feedback.sequence):
            return None
        if self.feedback_filter.resyncs != resyncs:
            self.get_logger().warn(
                f'udp: resynchronised to feedback sequence {feedback.sequence} after '
                f'{proto.SequenceFilter.RESYNC_RUN} consecutive datagrams older than the '
                'last accepted one')
        if feedback.status != self.bench_status:
            self.get_logger().warn(f'bench controller status 0x{feedback.status:08x}'
                                   if feedback.status else 'bench controller status ok')
            self.bench_status = feedback.status
        return self._measurement(self.get_clock().now().to_msg(), feedback.sequence,
                                 feedback.clutch1_current_a, feedback.clutch2_current_a,
                                 feedback.output_torque_nm, feedback.input_speed_rad_s,
                                 feedback.output_speed_rad_s)

    @_locked
    def _on_udp_tick(self) -> None:
        # The watchdog, the feedback-silence check and the keep-alive: commands normally go
        # out as they arrive (_on_command); keepalive_period_s without one sends the current
        # output again (the last command through the limits, or the ramp to zero).
        now = time.monotonic()
        self._starting()  # the e-stop wait advances on time too
        # Before the bench's first answer the driver is waiting for it, which is no fault:
        # the silence clock starts with the first valid feedback.
        before = set(self.supervisor.latched)
        stall = self.supervisor.check_feedback(now)
        if stall is not None:
            self.get_logger().warn(f'driver stalled for {stall:.3f} s (not scheduled, or a DDS '
                                   'write blocked): feedback silence is counted from now')
        for kind in set(self.supervisor.latched) - before:
            self.get_logger().error(f'fault latched: {self.supervisor.latched[kind]}')
        if now - self.link.sent_at >= self.keepalive_period_s:
            self._send_command(now, answers=None)

    def _send_command(self, now: float, answers: int | None) -> None:
        out = self._output(now)
        self.sequence += 1
        flags = proto.FLAG_SAFE_STATE if self.supervisor.safe_state else 0
        if answers is not None:
            flags |= proto.FLAG_ANSWERS
        self.link.send(proto.encode_command(proto.Command(
            sequence=self.sequence, stamp_ns=time.monotonic_ns(),
            clutch1_current_a=float(out[0]), clutch2_current_a=float(out[1]), flags=flags,
            answers=(answers or 0) & 0xFFFF)))

    # --- services, diagnostics -----------------------------------------------------------

    @_locked
    def _on_reset(self, request, response):
        response.success, response.message = self.supervisor.reset()
        if self.backend == 'udp':
            self.feedback_filter = proto.SequenceFilter()
        self.get_logger().info(f'reset: {response.message}')
        return response

    @_locked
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
        elif self.qos_incompatible:
            level = DiagnosticStatus.ERROR
            message = 'incompatible QoS offered on ' + ', '.join(sorted(self.qos_incompatible))
        elif self.estop_watch.starting:
            level = DiagnosticStatus.WARN
            message = 'start-up: waiting for a latched emergency_stop (coils at zero)'
        elif self.estop_watch.awaiting:
            level = DiagnosticStatus.WARN
            message = ('a latched emergency_stop publisher has not delivered its state yet: '
                       'counted as asserted')
        elif sup.watchdog_active:
            level, message = DiagnosticStatus.WARN, 'watchdog: no fresh current command'
        else:
            level, message = DiagnosticStatus.OK, 'ok' if sup.armed else 'idle (no command yet)'
        foreign = self.counts['foreign_commands'] - self._source_marks[0]
        conflicts = self.counts['command_conflicts'] - self._source_marks[1]
        self._source_marks = (self.counts['foreign_commands'], self.counts['command_conflicts'])
        if level == DiagnosticStatus.OK and (foreign or conflicts):
            level = DiagnosticStatus.WARN
            message = (f'more than one command source: {foreign} commands refused, '
                       f'{conflicts} conflicting since the last report')
        if level == DiagnosticStatus.OK and self.backend == 'udp' and self.bench_status:
            level = DiagnosticStatus.WARN
            message = f'bench controller reports status 0x{self.bench_status:08x}'
        if level == DiagnosticStatus.OK and self.backend == 'udp' and sup.last_feedback_s is None:
            message = f'waiting for the bench controller at {self.bench[0]}:{self.bench[1]}'
        values = {'backend': self.backend, 'command_rate_hz': f'{rates[0]:.1f}',
                  'measurement_rate_hz': f'{rates[1]:.1f}',
                  'output_a': f'{sup.output_a[0]:.4f},{sup.output_a[1]:.4f}',
                  'faults': ','.join(sorted(sup.latched)) or 'none',
                  'watchdog_trips': str(sup.watchdog_trips), 'status_bits': str(sup.status()),
                  'estop_state_known': str(not self.estop_watch.holding).lower(),
                  'estop_waits_abandoned': str(self.estop_watch.gave_up),
                  'shift_active': str(sup.shift_active).lower(),
                  'shift_expiries': str(sup.shift_expiries),
                  'qos_incompatible': '; '.join(f'{k}: {v}' for k, v in
                                                sorted(self.qos_incompatible.items())) or 'none',
                  **{k: str(v) for k, v in self.counts.items()}}
        if self.backend == 'udp':
            values.update(udp_lost=str(self.feedback_filter.lost),
                          udp_reordered=str(self.feedback_filter.dropped_old),
                          udp_resyncs=str(self.feedback_filter.resyncs),
                          bench_status=f'0x{self.bench_status:08x}',
                          stalls=str(sup.stalls), longest_stall_s=f'{sup.longest_stall_s:.3f}')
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
