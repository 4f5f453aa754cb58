"""Node setups shared by the demo and launch/, and the launch files themselves."""

import ast
import importlib.util
from pathlib import Path

import pytest

from mrfdct_ros.demo.setups import bench_setup, sim_setup
from mrfdct_ros.paths import find_data

REPO = Path(__file__).resolve().parents[2]


def test_setups_name_installed_executables_and_shipped_config():
    from test_install_layout import declared_console_scripts

    scripts = set(declared_console_scripts())
    for setup in (sim_setup(), bench_setup()):
        for entry in setup:
            assert entry.executable in scripts
            for name in entry.config_files:
                assert find_data(f'config/{name}').is_file()
    sim = [e.executable for e in sim_setup()]
    bench = [e.executable for e in bench_setup()]
    assert sim == ['plant', 'driver', 'shift_scheduler', 'torque_controller', 'excitation',
                   'dmdc_identifier']
    assert 'plant' not in bench and set(bench) == set(sim) - {'plant'}
    assert next(e for e in bench_setup() if e.executable == 'driver').params == \
        {'backend': 'udp'}


def launched_nodes(module, **values):
    """The Node actions a launch file's description gives for the argument values."""
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.utilities import perform_substitutions

    from launch import LaunchContext

    description = module.generate_launch_description()
    arguments = {e.name: e for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    context = LaunchContext()
    for name, argument in arguments.items():
        context.launch_configurations[name] = values.get(
            name, perform_substitutions(context, argument.default_value))
    opaque = [e for e in description.entities if isinstance(e, OpaqueFunction)]
    assert len(opaque) == 1
    return arguments, opaque[0].execute(context)


def load_launch_file(name):
    path = REPO / 'launch' / f'{name}.launch.py'
    spec = importlib.util.spec_from_file_location(f'{name}_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize('name, setup', [('sim', sim_setup), ('bench', bench_setup)])
def test_launch_files_describe_the_setup(name, setup):
    pytest.importorskip('launch_ros', reason='ros2 launch is not installable from PyPI')
    arguments, nodes = launched_nodes(load_launch_file(name))
    assert [n.node_executable for n in nodes] == [e.executable for e in setup()]
    assert {n.node_package for n in nodes} == {'mrfdct_ros'}
    assert {'namespace', 'config_dir', 'params_file', 'data_directory'} <= set(arguments)
    if name == 'sim':  # the plant profile is a launch argument, with its choices
        assert arguments['plant_profile'].choices == ['hysteretic', 'paper_bench']
        assert arguments['plant_profile'].default_value[0].text == 'paper_bench'
    else:
        assert {'bench_address', 'bench_port', 'local_address', 'local_port'} <= set(arguments)


def test_bench_launch_arguments_override_the_driver_config_only_where_given():
    assert next(e for e in bench_setup() if e.executable == 'driver').params == \
        {'backend': 'udp'}  # config/driver.yaml's address and ports
    driver = next(e for e in bench_setup(bench_address='192.168.10.5', bench_port='5005')
                  if e.executable == 'driver')
    assert driver.params == {'backend': 'udp', 'bench_address': '192.168.10.5',
                             'bench_port': 5005}
    with pytest.raises(ValueError, match="bench_port: 'x' is not a port number"):
        bench_setup(bench_port='x')
    pytest.importorskip('launch_ros', reason='ros2 launch is not installable from PyPI')
    with pytest.raises(FileNotFoundError, match='config_dir: .*/nowhere/driver.yaml does not'):
        launched_nodes(load_launch_file('bench'), config_dir='/nowhere')


@pytest.mark.parametrize('name', ['sim', 'bench'])
def test_launch_files_are_built_from_the_setups(name):
    # Runs without ros2 launch: the file must hand its setup to launch_description().
    tree = ast.parse((REPO / 'launch' / f'{name}.launch.py').read_text())
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call) and
             getattr(node.func, 'id', None) == 'launch_description']
    assert len(calls) == 1 and calls[0].args[0].id == f'{name}_setup'
    from ament_index_python.packages import get_package_share_directory

    installed = Path(get_package_share_directory('mrfdct_ros')) / 'launch' / f'{name}.launch.py'
    assert installed.read_text() == (REPO / 'launch' / f'{name}.launch.py').read_text()
