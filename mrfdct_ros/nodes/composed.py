r"""Several nodes in one process and one executor (`ros2 run mrfdct_ros composed`).

Composition, the ROS 2 way of saving the process hops of a loop: the nodes are the same
classes as their own executables, talk over the same topics (Fast DDS delivers within the
process without a transport), and keep their names, parameters and services. Separate
processes stay the default; this is the option for a loop that must be cheaper per sample.

    ros2 run mrfdct_ros composed --nodes driver,torque_controller,shift_scheduler \
        --params driver=driver.yaml --params torque_controller=controller.yaml \
        --ros-args -r __ns:=/bench

Each `--params NODE=FILE` goes to that node only (a `/**` file is then safe); the arguments
after --ros-args (remaps, `-p`, `--params-file`) go to every node.
"""

from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from mrfdct_ros.nodes.common import run_nodes

__all__ = ['NODE_CLASSES', 'main']


def _classes() -> dict:
    from mrfdct_ros.nodes.dmdc_identifier import DmdcIdentifierNode
    from mrfdct_ros.nodes.driver import DriverNode
    from mrfdct_ros.nodes.excitation import ExcitationNode
    from mrfdct_ros.nodes.plant import PlantNode
    from mrfdct_ros.nodes.shift_scheduler import ShiftSchedulerNode
    from mrfdct_ros.nodes.torque_controller import TorqueControllerNode
    return {'plant': PlantNode, 'driver': DriverNode, 'torque_controller': TorqueControllerNode,
            'shift_scheduler': ShiftSchedulerNode, 'excitation': ExcitationNode,
            'dmdc_identifier': DmdcIdentifierNode}


NODE_CLASSES = ('plant', 'driver', 'torque_controller', 'shift_scheduler', 'excitation',
                'dmdc_identifier')


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        self.exit(2, f'error: composed: {message}\n')


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros composed`."""
    argv = sys.argv if args is None else args
    parser = _Parser(prog='composed', description=__doc__.splitlines()[0])
    parser.add_argument('--nodes', required=True,
                        help=f'comma-separated, from: {", ".join(NODE_CLASSES)}')
    parser.add_argument('--params', action='append', default=[], metavar='NODE=FILE',
                        help='a parameters file for one node (repeatable)')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    names = [n.strip() for n in options.nodes.split(',') if n.strip()]
    unknown = [n for n in names if n not in NODE_CLASSES]
    if unknown or not names or len(set(names)) != len(names):
        parser.error(f'--nodes: {options.nodes!r}: each of {", ".join(NODE_CLASSES)} at most '
                     'once')
    files: dict[str, list[str]] = {}
    for item in options.params:
        node, _, path = item.partition('=')
        if node not in names or not path:
            parser.error(f'--params {item!r}: expected NODE=FILE with NODE one of --nodes')
        files.setdefault(node, []).append(path)
    classes = _classes()

    def factory(name):
        extra = [a for path in files.get(name, []) for a in ('--params-file', path)]
        return lambda: classes[name](cli_args=['--ros-args', *extra] if extra else None)
    run_nodes([factory(name) for name in names], argv)


if __name__ == '__main__':
    main()
