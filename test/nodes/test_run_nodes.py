"""run_nodes, the main() of every node process: how a process leaves once asked to stop."""

import ast
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip('rclpy')

from mrfdct_ros.nodes.common import TEARDOWN_LIMIT_S  # noqa: E402

# ros2 launch sends SIGTERM this long after its SIGINT, and SIGKILL 10 s after that
LAUNCH_SIGTERM_AFTER_S = 5.0

# A node of the real main() idiom whose teardown can be made to hang, as a driver's once did
# in CI (SIGINT, SIGTERM and then SIGKILL from launch, with nothing printed).
NODE_SCRIPT = textwrap.dedent("""
    import gc, os, sys, time
    from rclpy.node import Node
    from mrfdct_ros.nodes.common import run_nodes

    class Node_(Node):
        def __init__(self):
            super().__init__('teardown_probe')
            self.create_timer(0.01, self.tick)
            self.ticks = 0

        def tick(self):
            # ready once the executor spins: a SIGINT sent on a "ready" from the constructor
            # timed the rest of run_nodes' start-up with the teardown (likely how a loaded
            # fresh-clone run measured 5.53 s against 4.0 idle)
            self.ticks += 1
            if self.ticks == 1:
                print('ready', flush=True)

        def destroy_node(self):
            # the CPUs each thread may use while the nodes are torn down
            cpus = {frozenset(os.sched_getaffinity(int(t))) for t in os.listdir('/proc/self/task')}
            print('teardown cpus', sorted(sorted(c) for c in cpus), file=sys.stderr, flush=True)
            print('frozen objects', gc.get_freeze_count(), file=sys.stderr, flush=True)
            if sys.argv[1] == 'hang':
                time.sleep(120)
            return super().destroy_node()

    if sys.argv[1] == 'slow_exit':  # the interpreter's exit after the teardown, made slow
        import atexit
        atexit.register(time.sleep, float(sys.argv[2]))
    run_nodes([Node_])
""")


def _stop_after_start(env, mode, *extra):
    proc = subprocess.Popen([sys.executable, '-c', NODE_SCRIPT, mode, *extra], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'ready', proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        asked = time.monotonic()
        out, err = proc.communicate(timeout=30)
        return proc.returncode, time.monotonic() - asked, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_hung_teardown_prints_the_stacks_and_leaves_before_launch_escalates(ros_env):
    code, took, err = _stop_after_start(ros_env, 'hang')
    print(f'[figure] hung teardown: left {took:.2f} s after SIGINT with code {code}')
    assert code == 1, err
    assert TEARDOWN_LIMIT_S - 0.2 <= took < LAUNCH_SIGTERM_AFTER_S, (took, err)
    # the stack of the hang, to read in the launch log
    assert 'Timeout' in err and 'in destroy_node' in err and 'in run_nodes' in err, err


def test_a_slow_exit_after_the_teardown_is_a_clean_stop(ros_env):
    """The limit covers the teardown, not the interpreter's exit after it.

    Once under two CPU burners a launched node's exit took over 4 s after its nodes and
    rclpy were gone; the dump then showed no Python frame, and code 1 failed a clean stop.
    """
    slow_s = TEARDOWN_LIMIT_S + 0.5
    code, took, err = _stop_after_start(ros_env, 'slow_exit', str(slow_s))
    assert code == 0 and 'Timeout' not in err, err
    assert took >= slow_s, (took, err)


@pytest.fixture(scope='module')
def normal_stop(ros_env):
    """(exit code, seconds from SIGINT to exit, stderr) of a node with a normal teardown."""
    return _stop_after_start(ros_env, 'normal')


def test_a_normal_teardown_leaves_at_once_with_code_zero(normal_stop):
    code, took, err = normal_stop
    print(f'[figure] normal teardown: left {took:.2f} s after SIGINT')
    assert code == 0, err
    assert took < TEARDOWN_LIMIT_S, (took, err)
    assert 'Traceback' not in err and 'Timeout' not in err, err


def test_the_teardown_runs_on_one_cpu(normal_stop):
    """Every thread (DDS's too) on one CPU: the Fast DDS #6513 workaround (common.py)."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip('one CPU only: nothing to show')
    code, _, err = normal_stop
    assert code == 0, err
    cpus = ast.literal_eval(err.split('teardown cpus ', 1)[1].splitlines()[0])
    assert len(cpus) == 1 and len(cpus[0]) == 1, err


def test_the_objects_alive_after_start_up_are_left_out_of_collections(normal_stop):
    """gc.freeze() once the nodes are up: a full collection scans only what came later.

    The start-up's objects (rclpy, numpy, the nodes) were 38 000-48 000 in the 1 kHz nodes,
    and a full collection over them paused a node 20-90 ms (probes of every node process in
    a run of the graph tests and of bench_lockstep.py).
    """
    code, _, err = normal_stop
    assert code == 0, err
    frozen = int(err.split('frozen objects ', 1)[1].split()[0])
    assert frozen > 10_000, err
