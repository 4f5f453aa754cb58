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
    """Stop the ros2 daemon that this run's `ros2` commands started in its domain."""
    try:
        from ros2cli.node.daemon import shutdown_daemon
    except ImportError:  # no ros2 CLI: its tests skipped, no daemon was started
        return
    try:
        shutdown_daemon(None, timeout=10.0)
    except Exception as exc:  # noqa: BLE001 - cleanup after the run: report, do not fail it
        print(f'\nros2 daemon of domain {os.environ["ROS_DOMAIN_ID"]} not stopped: {exc}')
