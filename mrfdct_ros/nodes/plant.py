"""Plant node: the simulated bench on the DDS graph (`ros2 run mrfdct_ros plant`).

Subscribes coil_drive (ClutchCurrents); publishes raw_measurement (BenchMeasurement), truth
(PlantTruth) and, in lockstep mode, /clock. Services ~/reset and ~/reload (std_srvs/Trigger).

Clock modes:
* realtime: the sample clock follows the wall clock. A timer advances the plant by as many
  steps as have fallen due with the latest command and publishes each of them, stamped
  origin + k * dt; if it falls more than max_catch_up_steps behind it advances the physics
  over the gap without publishing it and counts the skipped samples.
* lockstep: step k is published, then the plant waits for the coil_drive command with
  sample_index k and advances; if none comes within lockstep_timeout_s (wall time) it
  advances with the coils at zero (the bench controller's rule for stale commands) and counts
  a miss. Until the first command arrives it does not advance (it republishes step 0 every
  0.1 s), so a run starts the same however long discovery takes. lockstep_max_steps_per_s
  caps the pace (a step answered early waits), which changes no sample.
* realtime: no coil_drive command for command_timeout_s (wall) zeroes the coils, as the
  bench controller does (docs/udp_protocol.md). Only the newest command counts (a history of
  one), so commands queued behind a stall cannot keep the coils on after their source died.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields

import numpy as np
from builtin_interfaces.msg import Time
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents, PlantTruth
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from mrfdct_ros.nodes.common import (
    NEWEST_QOS,
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    Range,
    declare_parameters,
    parameter_values,
    run_node,
    stamp_from_seconds,
)
from mrfdct_ros.plant import (
    DEFAULT_PROFILE,
    PROFILES,
    BenchPlant,
    ParameterError,
    PlantParams,
    PlantProfile,
    plant_profile,
)
from mrfdct_ros.plant.params import PHYSICS_DESCRIPTIONS
from mrfdct_ros.plant.schedule import SampleSchedule

__all__ = ['PlantNode', 'main']

# lockstep, before the first command: how often step 0 is offered again, s
_OFFER_PERIOD_S = 0.1
# lockstep, waiting for a command: how often the waiting step is offered again, s
_ALIVE_PERIOD_S = 0.5
# realtime: a command answering a sample older than this when it is taken counts from that
# sample, not from its arrival (a command taken late, behind a stall of this process, must
# not keep the coils on), s
_COMMAND_AGE_LIMIT_S = 0.1

_PROFILE_DESCRIPTION = (
    'bench physics profile, one of ' + ', '.join(f'{p.name} ({p.summary})'
                                                 for p in PROFILES.values())
    + "; every physics.* parameter defaults to the profile's value and may be set over it")


def _parameter_specs(profile: PlantProfile) -> dict[str, tuple]:
    specs = {
        'profile': (profile.name, _PROFILE_DESCRIPTION, True),
        'clock_mode': ('lockstep', 'lockstep (reproducible, publishes /clock) or realtime', True),
        'lockstep_timeout_s': (5.0, "lockstep: wall time to wait for a step's command before "
                               'advancing it with the coils at zero (the bench rule), s'),
        'command_timeout_s': (0.05, 'realtime: the bench controller rule of '
                              'docs/udp_protocol.md: no coil_drive command for this long '
                              '(wall) drives the coils to zero, s'),
        'seed': (0, 'seed of every random draw (sensor noise), 0..2^32-1', Range(0, 2**32 - 1)),
        'publish_truth': (True, 'publish the ground-truth topic every step', True),
        'max_catch_up_steps': (50, 'realtime: most samples published in one timer tick'),
        'lockstep_hold_at_index': (-1, 'lockstep: do not advance past this step (-1: never). '
                                   'The plant waits there, offering the step every 0.5 s, and '
                                   'keeps the first command for it; a later value (or -1) '
                                   'releases it. Whoever sets up an experiment holds the '
                                   'bench meanwhile, so each experiment starts on a sample '
                                   'index, not on the wall clock'),
        'lockstep_max_steps_per_s': (0.0, 'lockstep: about this many steps per wall-clock '
                                     'second at most (0: as fast as the loop answers; 1000 at '
                                     'dt 1 ms is real time), to watch a run at a chosen pace or '
                                     'to leave the CPU to other work: a step answered early '
                                     'waits for its turn (the run is the same, only slower)',
                                     True, Range(0.0, 1e6)),
    }
    for f in fields(PlantParams):
        default = getattr(profile.params, f.name)
        specs[f'physics.{f.name}'] = (default, f'{PHYSICS_DESCRIPTIONS[f.name]} '
                                      '(docs/plant_calibration.md)')
    return specs


def _physics_from(values: dict) -> PlantParams:
    return PlantParams.from_mapping({k[len('physics.'):]: v for k, v in values.items()
                                     if k.startswith('physics.')},
                                    plant_profile(values['profile']).params)


def _validate(values: dict) -> str | None:
    if values['clock_mode'] not in ('lockstep', 'realtime'):
        return f"clock_mode: {values['clock_mode']!r} is not 'lockstep' or 'realtime'"
    if not values['lockstep_timeout_s'] > 0:
        return f"lockstep_timeout_s: must be positive, got {values['lockstep_timeout_s']}"
    if not (math.isfinite(values['command_timeout_s']) and values['command_timeout_s'] > 0):
        return f"command_timeout_s: must be positive, got {values['command_timeout_s']}"
    if values['lockstep_hold_at_index'] < -1:
        return (f"lockstep_hold_at_index: must be a step index or -1 (never), got "
                f"{values['lockstep_hold_at_index']}")
    if values['max_catch_up_steps'] < 1:
        return f"max_catch_up_steps: must be at least 1, got {values['max_catch_up_steps']}"
    try:
        _physics_from(values)
    except ParameterError as exc:
        return str(exc)
    return None


class PlantNode(Node):
    """The simulated MRFDCT bench."""

    def __init__(self, **node_options):
        """Declare parameters, build the plant, wire topics and services."""
        super().__init__('plant', allow_undeclared_parameters=True, **node_options)
        # The profile comes first: it gives every physics.* parameter its default.
        profile = self.declare_parameter('profile', DEFAULT_PROFILE, ParameterDescriptor(
            name='profile', type=ParameterType.PARAMETER_STRING, dynamic_typing=True,
            read_only=True, description=_PROFILE_DESCRIPTION)).value
        try:
            profile = plant_profile(profile)
        except ParameterError as exc:
            raise ValueError(f'plant: invalid parameters: {exc}') from None
        self._specs = _parameter_specs(profile)
        declare_parameters(self, self._specs, self._validate_and_apply)
        values = parameter_values(self, self._specs)
        self.lockstep = values['clock_mode'] == 'lockstep'
        self._build(values)
        self.measurement_pub = self.create_publisher(BenchMeasurement, 'raw_measurement',
                                                     RECORDED_STREAM_QOS)
        self.truth_pub = self.create_publisher(PlantTruth, 'truth', RECORDED_STREAM_QOS) \
            if values['publish_truth'] else None
        self.clock_pub = self.create_publisher(Clock, '/clock', STREAM_QOS) \
            if self.lockstep else None
        # lockstep must see every step's command; realtime acts on the newest only
        self.create_subscription(ClutchCurrents, 'coil_drive', self._on_command,
                                 STREAM_QOS if self.lockstep else NEWEST_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/reload', self._on_reload)
        if self.lockstep:
            period = min(max(self.timeout_s / 5.0, 0.001), 0.01)
            self.create_timer(period, self._on_lockstep_timer)
            if self.step_period_s > 0:
                self.create_timer(max(self.step_period_s, 0.001), self._on_pace_timer)
            self._publish()
        else:
            self.tick_timer = self.create_timer(self.plant.params.sample_time_s,
                                                self._on_realtime_tick)
        self.get_logger().info(
            f"plant ready: profile {profile.name}, {values['clock_mode']} mode, "
            f"dt {self.plant.params.sample_time_s} s, seed {values['seed']}")

    def _validate_and_apply(self, values: dict) -> str | None:
        error = _validate(values)
        if error is None:  # the lockstep timer releases a held step (not this callback)
            self.hold_at = int(values['lockstep_hold_at_index'])
        return error

    def _held(self) -> bool:
        return 0 <= self.hold_at <= self.plant.step_index

    def _build(self, values: dict) -> None:
        self.hold_at = int(values['lockstep_hold_at_index'])
        self.held_answer = None  # the first command for a held step, applied on release
        rate = float(values['lockstep_max_steps_per_s'])
        self.step_period_s = 1.0 / rate if rate > 0 else 0.0
        self.paced_answer = None  # a step's command that came before its pace allowed
        self.plant = BenchPlant(_physics_from(values), seed=int(values['seed']))
        self.timeout_s = float(values['lockstep_timeout_s'])
        self.command_timeout_s = float(values['command_timeout_s'])
        self.valid_until_wall = None  # realtime: when the held command goes stale (monotonic)
        self.held_command = np.zeros(2)
        self.started = False
        self.misses = 0
        self.stale = 0
        self.skipped = 0
        self.max_catch_up = int(values['max_catch_up_steps'])
        self._last_publish_wall = time.monotonic()
        self._step_wall = self._last_publish_wall  # lockstep: when the waiting step began
        self.schedule = SampleSchedule(self.plant.params.sample_time_s)  # realtime
        self._origin_stamp_ns = 0  # realtime: ROS time of step 0

    # --- stepping ------------------------------------------------------------------------

    def _sim_time_s(self) -> float:
        return self.plant.step_index * self.plant.params.sample_time_s

    def _publish(self) -> None:
        currents, torque, truth = self.plant.sample()
        k = self.plant.step_index
        if self.lockstep:
            stamp = stamp_from_seconds(self._sim_time_s())
        else:  # integer nanoseconds: a float of epoch seconds would blur the 1 ms steps
            ns = self._origin_stamp_ns + k * round(self.plant.params.sample_time_s * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        measurement = BenchMeasurement(
            sample_index=k, clutch1_current_a=float(currents[0]),
            clutch2_current_a=float(currents[1]), output_torque_nm=torque,
            input_speed_rad_s=self.plant.params.slip_speed_rad_s, output_speed_rad_s=0.0,
            status=BenchMeasurement.STATUS_OK)
        measurement.header.stamp = stamp
        measurement.header.frame_id = 'bench'
        self.measurement_pub.publish(measurement)
        if self.truth_pub is not None:
            truth_msg = PlantTruth(sample_index=k, **truth)
            truth_msg.header.stamp = stamp
            truth_msg.header.frame_id = 'bench'
            self.truth_pub.publish(truth_msg)
        if self.clock_pub is not None:  # after the measurement: the loop waits for that one
            self.clock_pub.publish(Clock(clock=stamp))
        self._last_publish_wall = time.monotonic()

    def _advance(self, command) -> None:
        self.plant.advance(command)
        self._step_wall = time.monotonic()
        self._publish()

    def _on_command(self, msg: ClutchCurrents) -> None:
        command = np.array([msg.clutch1_current_a, msg.clutch2_current_a])
        if not np.all(np.isfinite(command)):
            self.get_logger().warn(f'coil_drive {msg.sample_index}: non-finite current ignored')
            return
        if not self.lockstep:
            now = time.monotonic()
            answered = now
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if self.schedule.started and stamp_ns:
                answered = self.schedule.wall_time((stamp_ns - self._origin_stamp_ns) * 1e-9)
            self.held_command = command
            self.valid_until_wall = min(now, answered + _COMMAND_AGE_LIMIT_S) + \
                self.command_timeout_s
            return
        if msg.sample_index != self.plant.step_index:
            self.stale += 1  # a late duplicate or a command for another step
            return
        self.started = True
        if self._held():
            if self.held_answer is None:  # the first answer counts, as without a hold
                self.held_answer = command
            return
        if self.step_period_s > 0 and \
                time.monotonic() < self._step_wall + self.step_period_s:
            if self.paced_answer is None:  # the first answer counts, as without a pace
                self.paced_answer = command
            return
        self.held_command = command
        self._advance(command)

    def _on_pace_timer(self) -> None:
        # the timer ticks at the pace: a step answered early goes at the next tick (checking
        # the time here too would skip every other tick, the tick a little early or late)
        if self.paced_answer is not None:
            command, self.paced_answer = self.paced_answer, None
            if self._held():  # a hold set meanwhile: it keeps the answer, as without a pace
                if self.held_answer is None:
                    self.held_answer = command
                return
            self.held_command = command
            self._advance(command)

    def _on_lockstep_timer(self) -> None:
        now = time.monotonic()
        since_publish, waiting = now - self._last_publish_wall, now - self._step_wall
        if not self.started:
            # nobody is driving yet: offer step 0 again (for whoever joins), do not advance
            if since_publish >= min(self.timeout_s, _OFFER_PERIOD_S):
                self._publish()
            return
        if self.paced_answer is not None:
            return  # answered, waiting for its pace (_on_pace_timer): no miss
        if self.held_answer is not None and not self._held():
            command, self.held_answer = self.held_answer, None  # released
            self.held_command = command
            self._advance(command)
            return
        if self._held():
            if since_publish >= _ALIVE_PERIOD_S:  # held on purpose: alive, never a miss
                self._publish()
            return
        if waiting < self.timeout_s:
            # A long wait: offer the step again, which also tells the driver that this
            # plant is alive (it faults a plant silent for sim_feedback_timeout_s).
            if since_publish >= _ALIVE_PERIOD_S:
                self._publish()
            return
        self.misses += 1
        if self.misses in (1, 10, 100) or self.misses % 1000 == 0:
            self.get_logger().warn(
                f'step {self.plant.step_index}: no coil_drive command within '
                f'{self.timeout_s} s; coils driven to zero ({self.misses} misses so far)')
        self.held_command = np.zeros(2)  # the bench controller's rule for a stale command
        self._advance(self.held_command)

    def _on_realtime_tick(self) -> None:
        now = time.monotonic()
        if not self.schedule.started:
            late_s = self.schedule.start(now, self.tick_timer.time_until_next_call() * 1e-9)
            self._origin_stamp_ns = self.get_clock().now().nanoseconds - round(late_s * 1e9)
            self._publish()
            return
        # A 1 kHz timer in Python overruns; stepping by elapsed time keeps the sample clock
        # (and so every time constant and timeout downstream) true to the wall clock.
        first = self.plant.step_index
        due = self.schedule.due(now, first)
        if due <= 0:
            return
        # The bench controller's rule, step by step: no command for command_timeout_s zeroes
        # the coils from the step where it fell stale, also inside a catch-up after a stall.
        commands = np.repeat(self.held_command[None, :], due, axis=0)
        if self.valid_until_wall is not None and np.any(self.held_command != 0):
            fresh = self.schedule.steps_before(self.valid_until_wall, first)
            if fresh < due:
                commands[fresh:] = 0.0
                self.held_command = np.zeros(2)  # as the bench controller does
                self.get_logger().warn(f'no coil_drive command for {self.command_timeout_s} s: '
                                       'coils driven to zero')
        if due > self.max_catch_up:
            gap = due - self.max_catch_up
            self.plant.advance(commands[0])  # finishes the published step
            if gap > 1:
                self.plant.simulate(commands[1:gap])
            self.skipped += gap
            if self.skipped == gap or self.skipped // 1000 > (self.skipped - gap) // 1000:
                self.get_logger().warn(
                    f'realtime: {self.skipped} samples advanced but not published so far '
                    f'(fell {due} samples behind the wall clock)')
            commands = commands[gap:]
        for command in commands:
            self._advance(command)

    # --- services ------------------------------------------------------------------------

    def _on_reset(self, request, response):
        values = parameter_values(self, self._specs)
        error = _validate(values)
        if error:  # validated on set already; a request must never take the node down
            response.success, response.message = False, error
            return response
        try:
            self._build(values)
        except (ValueError, ParameterError) as exc:
            response.success, response.message = False, f'reset refused: {exc}'
            return response
        if self.lockstep:
            self._publish()
        response.success = True
        response.message = 'plant reset to rest at step 0'
        return response

    def _on_reload(self, request, response):
        values = parameter_values(self, self._specs)
        error = _validate(values)
        if error:
            response.success, response.message = False, error
            return response
        return self._on_reset(request, response)


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros plant`."""
    run_node(PlantNode, args)


if __name__ == '__main__':
    main()
