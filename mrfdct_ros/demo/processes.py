"""Start node processes the way `ros2 run` does (lib/<package>/<exe>), and stop them cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ['composed_command', 'log_text', 'node_command', 'start', 'stop', 'stop_all',
           'venv_executable']


def venv_executable(package, name):
    """Path of lib/<package>/<name> in the install prefix (what `ros2 run` executes)."""
    return Path(sys.prefix) / 'lib' / package / name


def start(command, env, log_path):
    """Start a process in its own session with output to log_path."""
    log = open(log_path, 'wb')  # noqa: SIM115  (closed in stop())
    proc = subprocess.Popen(
        [str(c) for c in command], env=env, stdout=log, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, start_new_session=True)
    proc.log = log
    proc.log_path = log_path
    return proc


def stop(proc, timeout=10.0):
    """SIGINT (as Ctrl-C would), then SIGKILL; return the exit code."""
    return stop_all([proc], timeout)[0]


def stop_all(procs, timeout=10.0) -> list[int]:
    """stop() for several processes at once: SIGINT to all, then wait; their exit codes.

    Each node takes about a quarter of a second to leave; one after the other, a graph of
    six took a second and a half.
    """
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + timeout
    for proc in procs:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.log.close()
    return [proc.returncode for proc in procs]


def log_text(proc):
    """Everything the process printed so far."""
    if not proc.log.closed:
        proc.log.flush()
    return Path(proc.log_path).read_text(errors='replace')


def node_command(executable: str, namespace: str = '/bench', params_files=(),
                 params: dict | None = None) -> list[str]:
    """Command line of lib/mrfdct_ros/<executable> --ros-args ... (as `ros2 run` builds it)."""
    command = [str(venv_executable('mrfdct_ros', executable)), '--ros-args',
               '-r', f'__ns:={namespace}']
    for path in params_files:
        command += ['--params-file', str(path)]
    for name, value in (params or {}).items():
        command += ['-p', f'{name}:={value}']
    return command


def composed_command(nodes: dict[str, tuple], params_dir: Path,
                     namespace: str = '/bench') -> list[str]:
    """Command line of lib/mrfdct_ros/composed hosting {node: (params files, overrides)}.

    Each node's overrides go to a YAML file of its own in params_dir, so that no node sees
    another's parameters.
    """
    import yaml

    command = [str(venv_executable('mrfdct_ros', 'composed')), '--nodes', ','.join(nodes)]
    for node, (files, params) in nodes.items():
        command += [a for path in files for a in ('--params', f'{node}={path}')]
        if params:
            path = Path(params_dir) / f'{node}_overrides.yaml'
            path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
                k: str(v) if isinstance(v, Path) else v for k, v in params.items()}}}))
            command += ['--params', f'{node}={path}']
    return command + ['--ros-args', '-r', f'__ns:={namespace}']
