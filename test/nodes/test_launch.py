"""`ros2 launch mrfdct_ros sim.launch.py` with the real launch tools (issue #13 item 3).

The graph comes up and talks; a Ctrl-C (SIGINT to the whole process group, so each node gets
it from the terminal and again from launch) ends every node cleanly, once the nodes run and
while they are still starting.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip('rclpy')

from helpers.graph import REPO, Graph  # noqa: E402
from helpers.ros2_cli import daemon_running, ros2  # noqa: E402
from mrfdct_interfaces.msg import BenchMeasurement, GearState  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402

from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS  # noqa: E402

# sim.launch.py: plant, driver, shift_scheduler, torque_controller, excitation, identifier
NODES = 6
# A params file for the launched plant: these tests need the graph talking, not fast. Free
# running, the six nodes took 1.3 cores for the whole of the ros2 tools test (123 CPU-s of
# its 68 s alone), the CPU the CLI start-ups and the other test sessions wait for; at 200
# steps/s beside the other sessions it still took 162 CPU-s in 125 s (2026-12-21).
PACED_PLANT = '/**/plant:\n  ros__parameters:\n    lockstep_max_steps_per_s: 50.0\n'
TALKING_SAMPLES = 100  # two seconds of the paced graph


def finish(proc: subprocess.Popen, deadline: float) -> str:
    """The whole output of proc once it ends; at the deadline SIGABRT (a faulthandler dump)."""
    try:
        return proc.communicate(timeout=max(1.0, deadline - time.monotonic()))[0]
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
    try:
        return proc.communicate(timeout=10)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


class Launch:
    """`ros2 launch` in a session of its own (as a terminal's job), output read on a thread."""

    def __init__(self, env, *args):
        self.lines: list[str] = []
        self.proc = subprocess.Popen([ros2(), 'launch', 'mrfdct_ros', *args],
                                     env=dict(env, AMENT_PREFIX_PATH=sys.prefix),
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, start_new_session=True)
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def count(self, text: str) -> int:
        return sum(text in line for line in list(self.lines))

    def wait_for(self, text: str, count: int, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while self.count(text) < count and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.count(text) >= count

    def ctrl_c(self, timeout: float = 60.0) -> str:
        """SIGINT to the process group, as a terminal's Ctrl-C; the whole output."""
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        hung = self.proc.poll() is None
        if hung:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        self.reader.join(timeout=10)
        output = ''.join(self.lines)
        assert not hung, f'ros2 launch still running {timeout} s after Ctrl-C:\n{output}'
        return output


def assert_every_node_finished_cleanly(launch, output):
    assert launch.proc.returncode == 0, output
    assert output.count('process has finished cleanly') == NODES, output
    bad = [line for line in output.splitlines()
           if 'ERROR' in line or 'Traceback' in line or 'exit code' in line]
    assert not bad, output


def parameter(g, node, name):
    client = g.node.create_client(GetParameters, f'{node}/get_parameters')
    return g.call(client, GetParameters.Request(names=[name])).values[0]


def test_sim_launch_with_its_arguments_talks_and_stops_cleanly_on_ctrl_c(ros_env, tmp_path):
    """#13 items 3 and 4: namespace, an edited config folder and a params file, no rebuild."""
    config = tmp_path / 'config'
    shutil.copytree(REPO / 'config', config)
    driver_yaml = config / 'driver.yaml'
    text = driver_yaml.read_text()
    assert 'diagnostics_period_s: 1.0' in text
    driver_yaml.write_text(text.replace('diagnostics_period_s: 1.0', 'diagnostics_period_s: 0.25'))
    params = tmp_path / 'params.yaml'
    params.write_text('/**/torque_controller:\n  ros__parameters:\n    mode: pid\n'
                      + PACED_PLANT)
    g = Graph(ros_env, tmp_path)
    launch = None
    try:
        samples, gear = [], []
        g.node.create_subscription(BenchMeasurement, '/rig/measurement',
                                   lambda m: samples.append(m.sample_index), STREAM_QOS)
        g.node.create_subscription(GearState, '/rig/gear_state', gear.append, LATCHED_QOS)
        launch = Launch(g.env, 'sim.launch.py', 'namespace:=rig', f'config_dir:={config}',
                        f'params_file:={params}', f'data_directory:={tmp_path / "data"}')
        talking = g.spin_until(lambda: len(samples) > TALKING_SAMPLES and gear, 90)
        if talking:
            assert parameter(g, '/rig/driver', 'diagnostics_period_s').double_value == 0.25
            assert parameter(g, '/rig/torque_controller', 'mode').string_value == 'pid'
            assert parameter(g, '/rig/dmdc_identifier', 'data_directory').string_value == \
                str(tmp_path / 'data')
        output = launch.ctrl_c()
        assert talking, output
        assert gear[-1].gear == 1
        assert_every_node_finished_cleanly(launch, output)
    finally:
        if launch is not None and launch.proc.poll() is None:
            os.killpg(launch.proc.pid, signal.SIGKILL)
        g.close()


def test_show_args_lists_the_launch_arguments(ros_env):
    done = subprocess.run([ros2(), 'launch', 'mrfdct_ros', 'bench.launch.py', '--show-args'],
                          env=dict(ros_env, AMENT_PREFIX_PATH=sys.prefix), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    for name in ('namespace', 'config_dir', 'params_file', 'data_directory', 'bench_address',
                 'bench_port', 'local_address', 'local_port'):
        assert f"'{name}':" in done.stdout, done.stdout


def test_a_ctrl_c_while_the_nodes_start_ends_them_cleanly(ros_env, tmp_path):
    """The SIGINT comes as the first node says it is ready.

    The others are still importing or creating theirs (2-3 s here). It ended them with a
    traceback and exit code -2.
    """
    g = Graph(ros_env, tmp_path)  # for its domain of its own
    launch = Launch(g.env, 'sim.launch.py')
    try:
        assert launch.wait_for('ready', 1, 90), ''.join(launch.lines)
        ready_at_ctrl_c = launch.count('ready')
        output = launch.ctrl_c()
        print(f'[figure] Ctrl-C with {ready_at_ctrl_c} of {NODES} nodes ready')
        assert ready_at_ctrl_c < NODES, 'every node was up already: nothing tested\n' + output
        assert_every_node_finished_cleanly(launch, output)
    finally:
        if launch.proc.poll() is None:
            os.killpg(launch.proc.pid, signal.SIGKILL)
        g.close()


def run_ros2(env, *args, timeout=60, launch=None):
    """A ros2 command's result; one that does not end fails with what it and launch printed."""
    try:
        return subprocess.run([ros2(), *args], env=dict(env, AMENT_PREFIX_PATH=sys.prefix),
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        printed = (exc.stdout or b'').decode(errors='replace')
        nodes = ''.join(launch.lines)[-6000:] if launch is not None else ''
        raise AssertionError(f"ros2 {' '.join(args)} did not end in {timeout} s. It printed:\n"
                             f"{printed[-3000:]}\nThe launched nodes printed:\n{nodes}") from None


def test_the_ros2_tools_work_on_the_launched_graph(ros_env, tmp_path):
    """#13's tests with the real tools on `ros2 launch mrfdct_ros sim.launch.py`.

    action send_goal of a shift and of Identify on a sample bag (with feedback), param set of
    an invalid value (refused with its reason), topic echo --once of every topic the package
    publishes, interface show of every interface.
    """
    g = Graph(ros_env, tmp_path)
    paced = tmp_path / 'paced.yaml'
    paced.write_text(PACED_PLANT)
    launch = Launch(g.env, 'sim.launch.py', f'params_file:={paced}')
    # the interface tools need no graph: they run while it starts (fourteen CLI start-ups one
    # after another took 14 s)
    cli_env = dict(g.env, AMENT_PREFIX_PATH=sys.prefix)
    listed_interfaces = subprocess.Popen([ros2(), 'interface', 'package', 'mrfdct_interfaces'],
                                         env=cli_env, stdout=subprocess.PIPE, text=True)
    interfaces = listed_interfaces.communicate(timeout=60)[0].split()
    echoes = {}
    shows = {name: subprocess.Popen([ros2(), 'interface', 'show', name], env=cli_env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in interfaces}
    try:
        samples = []
        g.node.create_subscription(BenchMeasurement, '/bench/measurement',
                                   lambda m: samples.append(m.sample_index), STREAM_QOS)
        assert g.spin_until(lambda: len(samples) > TALKING_SAMPLES, 90), ''.join(launch.lines)
        # every topic the package publishes under /bench, and the diagnostics: echo --once,
        # started first, so that the event topics (shift_results) get theirs from the shift
        expected = {'/bench/measurement', '/bench/current_command', '/bench/torque_reference',
                    '/bench/gear_state', '/bench/controller_state', '/bench/shift_results',
                    '/bench/models', '/diagnostics'}
        deadline = time.monotonic() + 60
        while True:  # a new participant discovers the graph over a few seconds
            listed = run_ros2(g.env, 'topic', 'list', '-v', '--no-daemon',
                              '--spin-time', '2').stdout
            published = listed.split('Subscribed topics:')[0]
            topics = {t: k for t, k in re.findall(r'\* (/\S+) \[(\S+)\]', published)
                      if t.startswith('/bench/') or t == '/diagnostics'}
            if expected <= set(topics) or time.monotonic() > deadline:
                break
        assert expected <= set(topics), listed
        readers = {t: g.node.count_subscribers(t) for t in topics}  # before the echoes
        # PYTHONFAULTHANDLER: an echo that does not end is sent SIGABRT, and prints where it hung
        echoes = {t: subprocess.Popen([ros2(), 'topic', 'echo', '--once', t, kind],
                                      env=dict(g.env, AMENT_PREFIX_PATH=sys.prefix,
                                               PYTHONFAULTHANDLER='1'),
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True) for t, kind in topics.items()}
        # the echoes subscribe (14 processes starting on 2 cores: seconds); shift_results
        # has no other reader, and its one message comes with the shift. The goal goes once
        # every echo is on the graph: sent during that discovery storm, its accept (a service
        # response, which Fast DDS drops when the caller's reader has not matched within the
        # profile's 5 s) was once lost, and the goal ran while the tool waited for it.
        # (an echo that has its message already may have left the graph again)
        assert g.spin_until(lambda: all(echoes[t].poll() is not None or
                                        g.node.count_subscribers(t) > readers[t]
                                        for t in topics), 60), \
            {t: (readers[t], g.node.count_subscribers(t)) for t in topics}
        g.spin_until(lambda: False, 2.0)  # and the scheduler matches them
        shift = run_ros2(g.env, 'action', 'send_goal', '--feedback', '/bench/shift',
                         'mrfdct_interfaces/action/Shift',
                         '{target_gear: 2, handover_time_s: 0.3, profile: 1}', timeout=120,
                         launch=launch)
        assert 'Goal accepted' in shift.stdout and 'success: true' in shift.stdout, shift.stdout
        assert 'phase: 1' in shift.stdout and 'Goal finished with status: SUCCEEDED' in \
            shift.stdout, shift.stdout
        bag = REPO / 'bags' / 'gear1_excitation'
        goal = (f"{{bag_paths: ['{bag}'], spec_yaml: 'spec: gear1_forward_paper', "
                f"output_directory: '{tmp_path / 'models'}'}}")
        identify = run_ros2(g.env, 'action', 'send_goal', '--feedback', '/bench/identify',
                            'mrfdct_interfaces/action/Identify', goal, timeout=180,
                            launch=launch)
        assert 'stage: reading' in identify.stdout and 'success: true' in identify.stdout, \
            identify.stdout + identify.stderr
        refused = run_ros2(g.env, 'param', 'set', '/bench/driver', 'torque_gain', '0.0')
        assert 'Setting parameter failed: torque_gain: 0.0 is outside' in refused.stderr, \
            refused.stdout + refused.stderr
        # param set and the echoes started a ros2 daemon in the background; g.close() stops it
        assert g.spin_until(lambda: daemon_running(g.domain_id), 30)
        silent, hung_after_printing = {}, {}
        deadline = time.monotonic() + 60
        for topic, echo in echoes.items():
            out = finish(echo, deadline)
            if '---' not in out:
                silent[topic] = f'exit code {echo.returncode}: {out[-300:]}'
            elif echo.returncode != 0:
                hung_after_printing[topic] = f'exit code {echo.returncode}: {out[-1500:]}'
        assert not silent, silent
        # One CI run (stop 37) had the measurement echo print its message and then not end in
        # 60 s: a hang of the tool's own exit (rclpy and Fast DDS tearing the reader down), not
        # of the topic. One such echo is shown, not failed; two are a pattern.
        for topic, tail in hung_after_printing.items():
            print(f'[note] ros2 topic echo --once {topic} printed its message but did not end '
                  f'cleanly; {tail}')
        assert len(hung_after_printing) <= 1, hung_after_printing
        print(f'[figure] ros2 topic echo --once answered on {len(topics)} topics: '
              f'{sorted(topics)}')
        assert len(interfaces) == 14, interfaces
        for name, show in shows.items():
            out, err = show.communicate(timeout=120)
            assert show.returncode == 0 and out.strip(), (name, err)
        output = launch.ctrl_c()
        assert_every_node_finished_cleanly(launch, output)
    finally:
        # a failure before the echoes ended left them running past the test (seen after one)
        for proc in [*shows.values(), *echoes.values()]:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        if launch.proc.poll() is None:
            os.killpg(launch.proc.pid, signal.SIGKILL)
        g.close()
    # a daemon left behind serves this domain's next user stale graph data for two hours
    assert not daemon_running(g.domain_id)
