"""The install prefix has the layout `ros2 run` and ament_index_python expect."""

import ast
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ament_index = pytest.importorskip('ament_index_python.packages')


def declared_console_scripts():
    """Names in setup.py's CONSOLE_SCRIPTS list, read without running setup()."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                getattr(t, 'id', None) == 'CONSOLE_SCRIPTS' for t in node.targets):
            return [ast.literal_eval(e).split('=')[0].strip() for e in node.value.elts]
    raise AssertionError('setup.py defines no CONSOLE_SCRIPTS list')


@pytest.mark.parametrize('package', ['mrfdct_ros', 'mrfdct_interfaces'])
def test_ament_index_finds_package(package):
    prefix = Path(ament_index.get_package_prefix(package))
    assert prefix == Path(sys.prefix)
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
    assert (Path(ament_index.get_package_share_directory(package)) / 'package.xml').is_file()


def test_share_holds_package_xml_config_and_definitions():
    share = Path(ament_index.get_package_share_directory('mrfdct_ros'))
    assert (share / 'package.xml').read_text() == (REPO / 'package.xml').read_text()
    sources = sorted((REPO / 'config').glob('*.yaml')) + \
        sorted((REPO / 'config' / 'data').glob('*.yaml'))
    assert len(sources) == 4 + 3  # four nodes' parameter files; specs, scenarios, programs
    for source in sources:
        installed = share / source.relative_to(REPO)
        assert installed.read_text() == source.read_text()
    for kind in ('msg', 'srv', 'action'):
        for source in sorted((REPO / 'msg_defs' / kind).glob(f'*.{kind}')):
            assert (share / 'msg_defs' / kind / source.name).read_text() == source.read_text()


def test_every_console_script_is_an_executable_under_lib_package():
    lib = Path(ament_index.get_package_prefix('mrfdct_ros')) / 'lib' / 'mrfdct_ros'
    names = declared_console_scripts()
    for name in names:
        path = lib / name
        assert path.is_file(), f'{name} is declared in setup.py but {path} does not exist'
        assert os.access(path, os.X_OK), f'{path} is not executable'
    if lib.is_dir():
        # Nothing stale left behind from a removed entry point.
        assert sorted(p.name for p in lib.iterdir()) == sorted(names)


def test_interface_package_imports_from_the_venv():
    import mrfdct_interfaces.msg

    assert Path(mrfdct_interfaces.msg.__file__).is_relative_to(sys.prefix)
