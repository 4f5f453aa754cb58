"""Which nodes make up a setup, with which config files: one list for the demo and launch/.

A setup is a list of NodeLaunch entries. The demo starts each as `ros2 run` would; the
launch files in launch/ turn the same entries into launch_ros Node actions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mrfdct_ros.paths import find_data

__all__ = ['NAMESPACE', 'NodeLaunch', 'bench_setup', 'launch_description', 'sim_setup']

NAMESPACE = 'bench'


@dataclass(frozen=True)
class NodeLaunch:
    """One node of a setup: executable, config files (share/mrfdct_ros/config), overrides."""

    executable: str
    config_files: tuple[str, ...] = ()
    params: dict = field(default_factory=dict)


def sim_setup(plant_profile=None) -> list[NodeLaunch]:
    """The simulated bench: plant and sim driver plus everything a real bench runs.

    plant_profile (a name, or a launch substitution) overrides config/plant.yaml's profile.
    """
    plant = {'profile': plant_profile} if plant_profile is not None else {}
    return [NodeLaunch('plant', ('plant.yaml',), plant),
            NodeLaunch('driver', ('driver.yaml',))] + _control_nodes()


def bench_setup() -> list[NodeLaunch]:
    """The real bench: the driver talks to the bench controller over UDP; no plant."""
    return [NodeLaunch('driver', ('driver.yaml',), {'backend': 'udp'})] + _control_nodes()


def _control_nodes() -> list[NodeLaunch]:
    return [NodeLaunch('shift_scheduler', ('scheduler.yaml',)),
            NodeLaunch('torque_controller', ('controller.yaml',)),
            # the excitation node starts silent: the controller has the currents
            NodeLaunch('excitation', (), {'enabled': False}),
            NodeLaunch('dmdc_identifier')]


def launch_description(setup: list[NodeLaunch], arguments=()):
    """A launch.LaunchDescription: the arguments, then a launch_ros Node per entry."""
    from launch_ros.actions import Node

    from launch import LaunchDescription

    return LaunchDescription(list(arguments) + [
        Node(package='mrfdct_ros', executable=entry.executable, namespace=NAMESPACE,
             output='screen',
             parameters=[str(find_data(f'config/{name}')) for name in entry.config_files] +
             ([entry.params] if entry.params else []))
        for entry in setup])
