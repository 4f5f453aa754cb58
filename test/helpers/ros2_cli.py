"""The real `ros2` command (vendored Jazzy ros2cli, installed by `make test`), or a skip."""

import os
import shutil
import sys
from pathlib import Path
from unittest import mock

import pytest

__all__ = ['daemon_running', 'ros2', 'stop_daemon']


def ros2() -> str:
    """Path of the ros2 executable: the venv's, else one on PATH; skips the test if neither."""
    venv = Path(sys.prefix) / 'bin' / 'ros2'
    if venv.exists():
        return str(venv)
    found = shutil.which('ros2')
    if found is None:
        pytest.skip('the real ros2 CLI is not installed (make test installs it from '
                    '../shared/vendor/ros2-jazzy-cli, which is not there)')
    return found


def _in_domain(domain_id):
    """ROS_DOMAIN_ID set for the block: ros2cli finds a domain's daemon from it alone."""
    return mock.patch.dict(os.environ, {'ROS_DOMAIN_ID': str(domain_id)})


def daemon_running(domain_id: int) -> bool:
    """Whether a ros2 daemon answers for domain_id (False where the CLI is not installed)."""
    try:
        from ros2cli.node.daemon import is_daemon_running
    except ImportError:
        return False
    with _in_domain(domain_id):
        return is_daemon_running(None)


def stop_daemon(domain_id: int, timeout: float = 10.0) -> bool:
    """Stop the ros2 daemon of domain_id if one runs; True if one was stopped.

    `ros2 topic echo`, `param set` and the other verbs that may use the daemon start one in
    the background, and it outlives them by two hours. Raises if it does not stop in time.
    """
    try:
        from ros2cli.node.daemon import shutdown_daemon
    except ImportError:
        return False
    with _in_domain(domain_id):
        return shutdown_daemon(None, timeout=timeout)
