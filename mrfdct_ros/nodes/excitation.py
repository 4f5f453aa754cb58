"""Excitation node: open-loop current programs (`ros2 run mrfdct_ros excitation`).

Subscribes measurement (BenchMeasurement); publishes current_command (ClutchCurrents, one per
measurement, same sample_index) while enabled: the running program's currents, zero when
idle. Services ~/start_program (StartScenario: a program name from program_file) and
~/stop_program (Trigger). Disable the torque controller while this node has the currents, and
this node (enabled: false) while the controller has them. The signals are
mrfdct_ros.ident.excitation.
"""

from __future__ import annotations

import numpy as np
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents
from mrfdct_interfaces.srv import StartScenario
from rclpy.node import Node
from std_srvs.srv import Trigger

from mrfdct_ros.ident.excitation import ProgramError, load_programs
from mrfdct_ros.nodes.common import (
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    declare_parameters,
    parameter_values,
    run_node,
)
from mrfdct_ros.paths import find_data

__all__ = ['ExcitationNode', 'main']


def _parameter_specs() -> dict[str, tuple]:
    return {
        'program_file': ('', 'programs YAML; empty: share/mrfdct_ros/config/data/excitation.yaml',
                         True),
        'enabled': (True, 'publish commands (zero when idle); false: silent'),
        'dt_s': (0.001, 'sample time, s', True),
    }


def _validate(values: dict) -> str | None:
    if not values['dt_s'] > 0:
        return f"dt_s: must be positive, got {values['dt_s']}"
    return None


class ExcitationNode(Node):
    """Plays current programs, one command per measured sample."""

    def __init__(self, **node_options):
        """Declare parameters, load the programs, wire topics and services."""
        super().__init__('excitation', allow_undeclared_parameters=True, **node_options)
        self._specs = _parameter_specs()
        declare_parameters(self, self._specs, self._validate_and_apply)
        values = parameter_values(self, self._specs)  # the first validation set self.enabled
        path = values['program_file'] or str(find_data('config/data/excitation.yaml'))
        try:
            self.programs = load_programs(path, float(values['dt_s']))
        except ProgramError as exc:
            raise ValueError(str(exc)) from None
        self.program = None       # the running CurrentProgram
        self.start_index = None   # sample index of its first sample
        self.last_index = None
        self.command_pub = self.create_publisher(ClutchCurrents, 'current_command',
                                                 RECORDED_STREAM_QOS)
        self.create_subscription(BenchMeasurement, 'measurement', self._on_measurement,
                                 STREAM_QOS)
        self.create_service(StartScenario, '~/start_program', self._on_start)
        self.create_service(Trigger, '~/stop_program', self._on_stop)
        self.get_logger().info(f'excitation ready: {len(self.programs)} programs from {path}')

    def _validate_and_apply(self, values: dict) -> str | None:
        error = _validate(values)
        if error is None:
            self.enabled = bool(values['enabled'])  # read on every sample: kept, not looked up
        return error

    def _on_measurement(self, msg: BenchMeasurement) -> None:
        if msg.sample_index == self.last_index:
            return  # a lockstep step offered again: it was answered already
        self.last_index = msg.sample_index
        commands = np.zeros(2)
        if self.program is not None:
            k = msg.sample_index - self.start_index
            if 0 <= k < len(self.program.currents_a):
                commands = self.program.currents_a[k]
            elif k >= len(self.program.currents_a):
                self.get_logger().info(f'program {self.program.name} finished at step '
                                       f'{msg.sample_index}')
                self.program = None
        if not self.enabled:
            return
        command = ClutchCurrents(sample_index=msg.sample_index,
                                 clutch1_current_a=float(commands[0]),
                                 clutch2_current_a=float(commands[1]))
        command.header.stamp = msg.header.stamp
        command.header.frame_id = 'bench'
        self.command_pub.publish(command)

    def _on_start(self, request, response):
        program = self.programs.get(request.scenario)
        response.accepted = False
        if program is None:
            response.message = f'no program {request.scenario!r}; known: {sorted(self.programs)}'
        elif self.program is not None:
            response.message = f'program {self.program.name} is running'
        elif not self.enabled:
            response.message = 'excitation is disabled (enabled: false)'
        elif self.last_index is None:
            response.message = 'no measurements yet: the bench is not running'
        else:
            self.program, self.start_index = program, self.last_index + 1
            response.accepted = True
            response.start_sample_index = self.start_index
            response.duration_s = program.duration_s
            response.message = f'started {program.name}'
            self.get_logger().info(f'{response.message} ({program.duration_s} s, clutch '
                                   f'{program.clutch})')
        return response

    def _on_stop(self, request, response):
        response.success = self.program is not None
        response.message = f'stopped {self.program.name}' if self.program else 'no program runs'
        self.program = None
        return response


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros excitation`."""
    run_node(ExcitationNode, args)


if __name__ == '__main__':
    main()
