"""mrfdct-demo's command line: which processes it starts, and bad arguments in one line."""

import subprocess

import pytest
import yaml
from helpers.processes import venv_executable

from mrfdct_ros.demo.cli import node_commands
from mrfdct_ros.demo.study import Study

STUDY_NODES = {'plant', 'driver', 'shift_scheduler', 'torque_controller', 'excitation',
               'dmdc_identifier'}


def hosted(command):
    return command[command.index('--nodes') + 1].split(',')


def study(tmp_path):
    made = Study(tmp_path)
    made.prepare()
    return made


def test_every_node_is_a_process_of_its_own_by_default(tmp_path):
    commands = node_commands(study(tmp_path))
    assert set(commands) == STUDY_NODES
    assert all('composed' not in command[0] for command in commands.values())


@pytest.mark.parametrize('compose', [('plant', 'driver'),
                                     ('plant', 'driver', 'shift_scheduler', 'torque_controller')])
def test_the_composed_nodes_share_one_process_and_the_others_keep_theirs(tmp_path, compose):
    commands = node_commands(study(tmp_path), compose)
    assert set(commands) == STUDY_NODES - set(compose) | {'composed'}
    assert commands['composed'][0].endswith('lib/mrfdct_ros/composed')
    assert sorted(hosted(commands['composed'])) == sorted(compose)
    # each hosted node keeps the demo's own overrides, in a file of its own
    command = commands['composed']
    files = dict(command[k + 1].split('=', 1) for k, arg in enumerate(command)
                 if arg == '--params' and command[k + 1].endswith('_overrides.yaml'))
    plant = yaml.safe_load(open(files['plant']))['/**']['ros__parameters']
    assert plant['clock_mode'] == 'lockstep' and plant['lockstep_hold_at_index'] == 500
    driver = yaml.safe_load(open(files['driver']))['/**']['ros__parameters']
    assert 'clock_mode' not in driver


@pytest.mark.parametrize(('arguments', 'message'), [
    (['--compose', 'plant,nope'], "error: mrfdct-demo: argument --compose: 'plant,nope': "
     'each of plant, driver, shift_scheduler, torque_controller at most once'),
    (['--compose', 'driver,driver'], "error: mrfdct-demo: argument --compose: 'driver,driver'"),
    (['--composed', '--compose', 'plant'],
     'error: mrfdct-demo: argument --compose: not allowed with argument --composed'),
    (['--plant', 'nope'], "error: mrfdct-demo: argument --plant: invalid choice: 'nope'"),
])
def test_bad_arguments_get_one_line(arguments, message, ros_env, tmp_path):
    # an output folder that cannot be made: a demo that took bad arguments for good ones
    # stops there (code 1) before it starts any node
    blocked = tmp_path / 'a_file'
    blocked.write_text('')
    done = subprocess.run([str(venv_executable('mrfdct_ros', 'mrfdct-demo')), *arguments,
                           '--out', str(blocked / 'out')], env=ros_env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), done.stderr
