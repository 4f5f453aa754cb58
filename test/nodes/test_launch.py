"""`ros2 launch mrfdct_ros sim.launch.py` with the real launch tools (issue #13 item 3).

The graph comes up and talks; a Ctrl-C (SIGINT to the whole process group, so each node gets
it from the terminal and again from launch) ends every node cleanly, once the nodes run and
while they are still starting.
"""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip('rclpy')

from helpers.graph import Graph  # noqa: E402
from helpers.ros2_cli import ros2  # noqa: E402
from mrfdct_interfaces.msg import BenchMeasurement, GearState  # noqa: E402

from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS  # noqa: E402

# sim.launch.py: plant, driver, shift_scheduler, torque_controller, excitation, identifier
NODES = 6


class Launch:
    """`ros2 launch` in a session of its own (as a terminal's job), output read on a thread."""

    def __init__(self, env, *args):
        self.lines: list[str] = []
        self.proc = subprocess.Popen([ros2(), 'launch', 'mrfdct_ros', 'sim.launch.py', *args],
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
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.reader.join(timeout=10)
        return ''.join(self.lines)


def assert_every_node_finished_cleanly(launch, output):
    assert launch.proc.returncode == 0, output
    assert output.count('process has finished cleanly') == NODES, output
    bad = [line for line in output.splitlines()
           if 'ERROR' in line or 'Traceback' in line or 'exit code' in line]
    assert not bad, output


def test_sim_launch_comes_up_talks_and_stops_cleanly_on_ctrl_c(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    launch = None
    try:
        samples, gear = [], []
        g.node.create_subscription(BenchMeasurement, '/bench/measurement',
                                   lambda m: samples.append(m.sample_index), STREAM_QOS)
        g.node.create_subscription(GearState, '/bench/gear_state', gear.append, LATCHED_QOS)
        launch = Launch(g.env)
        talking = g.spin_until(lambda: len(samples) > 500 and gear, 90)
        output = launch.ctrl_c()
        assert talking, output
        assert gear[-1].gear == 1
        assert_every_node_finished_cleanly(launch, output)
    finally:
        if launch is not None and launch.proc.poll() is None:
            os.killpg(launch.proc.pid, signal.SIGKILL)
        g.close()


def test_a_ctrl_c_while_the_nodes_start_ends_them_cleanly(ros_env, tmp_path):
    """The SIGINT comes as the first node says it is ready.

    The others are still importing or creating theirs (2-3 s here). It ended them with a
    traceback and exit code -2.
    """
    g = Graph(ros_env, tmp_path)  # for its domain of its own
    launch = Launch(g.env)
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
