"""Test session set-up: DDS stays on loopback, one reserved ROS domain per run."""

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))

# Set before anything imports rclpy: discovery on this machine only.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)


def _reserve_domain():
    """Hold a ROS domain id no other run on this machine holds, for the whole session."""
    from domain_coordinator import domain_id

    start = int(os.environ.get('ROS_DOMAIN_ID', '1')) - 1

    class _From:
        def __init__(self):
            self.value = start

        def __call__(self):
            self.value += 1  # ROS_DOMAIN_ID first, then the next ones (1..100)
            return ((self.value - 1) % 100) + 1

    context = domain_id(_From())
    os.environ['ROS_DOMAIN_ID'] = str(context.__enter__())
    return context


_DOMAIN = _reserve_domain()


@pytest.fixture(scope='session')
def ros_env():
    """Environment for child processes: the reserved domain and localhost discovery."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def pytest_sessionfinish(session, exitstatus):
    """Stop a ros2 daemon that `ros2` commands in the session's own domain started.

    Each Graph stops the one of its own domain when it closes.
    """
    from helpers.ros2_cli import stop_daemon

    try:
        stop_daemon(int(os.environ['ROS_DOMAIN_ID']))
    except Exception as exc:  # noqa: BLE001 - cleanup after the run: report, do not fail it
        print(f'\nros2 daemon of domain {os.environ["ROS_DOMAIN_ID"]} not stopped: {exc}')
