"""Which nodes make up a setup, with which config files: one list for the demo and launch/.

A setup is a list of NodeLaunch entries. The demo starts each as `ros2 run` would; the
launch files in launch/ turn the same entries into launch_ros Node actions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mrfdct_ros.paths import find_data

__all__ = ['COMMON_ARGUMENTS', 'NAMESPACE', 'NodeLaunch', 'bench_setup', 'launch_description',
           'sim_setup']

NAMESPACE = 'bench'


@dataclass(frozen=True)
class NodeLaunch:
    """One node of a setup: executable, config files (share/mrfdct_ros/config), overrides."""

    executable: str
    config_files: tuple[str, ...] = ()
    params: dict = field(default_factory=dict)
    # launch arguments handed on as the node's parameters of the same name, where given
    launch_arguments: tuple[str, ...] = ()


def sim_setup(plant_profile: str | None = None) -> list[NodeLaunch]:
    """The simulated bench: plant and sim driver plus everything a real bench runs.

    plant_profile overrides config/plant.yaml's profile.
    """
    plant = {'profile': plant_profile} if plant_profile else {}
    return [NodeLaunch('plant', ('plant.yaml',), plant),
            NodeLaunch('driver', ('driver.yaml',))] + _control_nodes()


def bench_setup(bench_address: str = '', bench_port: str | int = '', local_address: str = '',
                local_port: str | int = '') -> list[NodeLaunch]:
    """The real bench: the driver talks to the bench controller over UDP; no plant.

    The addresses and ports override config/driver.yaml's where given (not empty).
    """
    driver = {'backend': 'udp'}
    for name, value in (('bench_address', bench_address), ('local_address', local_address)):
        if value:
            driver[name] = str(value)
    for name, value in (('bench_port', bench_port), ('local_port', local_port)):
        if value != '':
            try:
                driver[name] = int(value)
            except ValueError:
                raise ValueError(f'{name}: {value!r} is not a port number') from None
    return [NodeLaunch('driver', ('driver.yaml',), driver)] + _control_nodes()


def _control_nodes() -> list[NodeLaunch]:
    return [NodeLaunch('shift_scheduler', ('scheduler.yaml',)),
            NodeLaunch('torque_controller', ('controller.yaml',)),
            # the excitation node starts silent: the controller has the currents
            NodeLaunch('excitation', (), {'enabled': False}),
            NodeLaunch('dmdc_identifier', launch_arguments=('data_directory',))]


# Arguments of every launch file: (name, default, description)
COMMON_ARGUMENTS = (
    ('namespace', NAMESPACE, 'namespace of every node (topics, services, actions under it)'),
    ('config_dir', '', "folder with the nodes' parameter files (plant.yaml, driver.yaml, "
                       'controller.yaml, scheduler.yaml), e.g. an edited copy of config/; '
                       'empty: the installed share/mrfdct_ros/config'),
    ('params_file', '', 'one more parameter file, applied to every node after its own '
                        '(sections by node name, e.g. driver:, or /** for all)'),
    ('data_directory', '', "the identifier's folder for relative bag, model and output "
                           "paths; empty: its working directory (this shell's)"),
)


def launch_description(setup: Callable[..., list[NodeLaunch]], arguments=()):
    """A launch.LaunchDescription: COMMON_ARGUMENTS and the file's own, then the nodes.

    arguments: DeclareLaunchArgument actions whose names are keywords of setup; the nodes
    are built when launch knows the values (`ros2 launch ... --show-args` lists them all).
    """
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from launch import LaunchDescription

    arguments = list(arguments)
    common = [DeclareLaunchArgument(name, default_value=default, description=text)
              for name, default, text in COMMON_ARGUMENTS]

    def nodes(context):
        values = context.launch_configurations
        return _nodes(setup(**{a.name: values[a.name] for a in arguments}), values)

    return LaunchDescription(common + arguments + [OpaqueFunction(function=nodes)])


def _nodes(setup: list[NodeLaunch], values: dict):
    from launch_ros.actions import Node

    config_dir, params_file = values['config_dir'], values['params_file']

    def config(name):
        if not config_dir:
            return str(find_data(f'config/{name}'))
        path = Path(config_dir).expanduser().resolve() / name
        if not path.is_file():
            raise FileNotFoundError(f'config_dir: {path} does not exist')
        return str(path)

    extra = []
    if params_file:
        path = Path(params_file).expanduser().resolve()
        if not path.is_file():
            raise FileNotFoundError(f'params_file: {path} does not exist')
        extra = [str(path)]
    def params(entry):
        given = {name: values[name] for name in entry.launch_arguments if values[name]}
        return [{**entry.params, **given}] if entry.params or given else []

    return [Node(package='mrfdct_ros', executable=entry.executable,
                 namespace=values['namespace'], output='screen',
                 parameters=[config(name) for name in entry.config_files] + extra + params(entry))
            for entry in setup]
