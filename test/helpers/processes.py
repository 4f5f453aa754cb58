"""The package's process helpers (start as `ros2 run` does, stop with SIGINT), for tests."""

from mrfdct_ros.demo.processes import log_text, node_command, start, stop, venv_executable

__all__ = ['log_text', 'node_command', 'start', 'stop', 'venv_executable']
