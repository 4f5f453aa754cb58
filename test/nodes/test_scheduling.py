"""The optional real-time set-up of the loop threads (realtime_priority, cpu_affinity)."""

import os
import time
from pathlib import Path

import pytest
from helpers import processes
from helpers.graph import Graph, node_command

pytest.importorskip('rclpy')


def thread_scheduling(pid):
    """{thread id: (policy, rt priority, allowed CPUs)} of a process's threads."""
    threads = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        fields = (task / 'stat').read_text().rsplit(')', 1)[1].split()
        cpus = next(line.split(':')[1].strip() for line in (task / 'status').read_text()
                    .splitlines() if line.startswith('Cpus_allowed_list'))
        threads[int(task.name)] = (int(fields[38]), int(fields[37]), cpus)
    return threads


def test_the_loop_threads_get_fifo_priority_and_cpus_or_a_warning(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    try:
        # the udp backend has a second loop thread (the receive thread); no bench is needed
        proc = g.start('driver', 'driver', params_files=['driver.yaml'], params={
            'backend': 'udp', 'bench_port': 9, 'realtime_priority': 5,
            'cpu_affinity': "'0'"})  # quoted: a number would be an integer
        deadline = time.monotonic() + 30
        while processes.log_text(proc).count('thread: CPUs') < 2 and \
                'refused' not in processes.log_text(proc) and time.monotonic() < deadline:
            time.sleep(0.05)
        log = processes.log_text(proc)
        threads = thread_scheduling(proc.pid)
        fifo = [t for t, (policy, priority, _) in threads.items()
                if policy == os.SCHED_FIFO and priority == 5]
        if 'not permitted' in log:  # no CAP_SYS_NICE here: a warning, and it runs on
            assert not fifo and 'the normal scheduler is used' in log
        else:
            # the executor thread, the receive thread, and what the executor started since
            assert proc.pid in fifo and len(fifo) >= 2, (threads, log)
            assert 'udp_receive thread: SCHED_FIFO priority 5' in log
            assert all(threads[t][2] == '0' for t in fifo)
            # the threads started before (Fast DDS's) keep the normal scheduler and any CPU
            assert any(policy == 0 and cpus != '0' for policy, _, cpus in threads.values())
        assert proc.poll() is None, log
    finally:
        g.close()


def test_an_impossible_priority_is_refused_in_one_line(ros_env, tmp_path):
    import subprocess

    done = subprocess.run(node_command('driver', params={'realtime_priority': 99}),
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stdout.strip().splitlines() == [
        'error: driver: invalid parameters: realtime_priority: must be within 0..98, got 99']


def test_a_file_that_is_no_parameter_file_is_refused_in_one_line(ros_env):
    """#13 item 7: config/data/excitation.yaml as --params-file gave rcl's traceback."""
    import subprocess

    from helpers.graph import REPO

    command = [*node_command('excitation'), '--params-file',
               str(REPO / 'config/data/excitation.yaml')]
    done = subprocess.run(command, env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: Couldn't parse params file"), lines
    assert 'config/data/excitation.yaml' in lines[0] and 'ros__parameters' in lines[0]
    assert 'Traceback' not in done.stderr, done.stderr
