"""The package's process helpers (start as `ros2 run` does, stop with SIGINT), for tests."""

from mrfdct_ros.demo.processes import (
    composed_command,
    log_text,
    node_command,
    start,
    stop,
    stop_all,
    venv_executable,
)

__all__ = ['composed_command', 'log_text', 'node_command', 'start', 'stop', 'stop_all',
           'venv_executable']
