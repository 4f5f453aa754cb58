"""`composed`: its command line (the loop it runs is tested in test_control_loop.py)."""

import subprocess

import pytest
from helpers.processes import venv_executable

pytest.importorskip('rclpy')


@pytest.mark.parametrize(('arguments', 'message'), [
    (['--nodes', 'driver,nope'], "error: composed: --nodes: 'driver,nope': each of plant, "
     'driver, torque_controller, shift_scheduler, excitation, dmdc_identifier at most once'),
    (['--nodes', 'driver,driver'], "error: composed: --nodes: 'driver,driver': each of"),
    (['--nodes', 'driver', '--params', 'plant=p.yaml'],
     "error: composed: --params 'plant=p.yaml': expected NODE=FILE with NODE one of --nodes"),
    ([], 'error: composed: the following arguments are required: --nodes'),
])
def test_bad_arguments_get_one_line(arguments, message, ros_env):
    done = subprocess.run([str(venv_executable('mrfdct_ros', 'composed')), *arguments],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), done.stderr
