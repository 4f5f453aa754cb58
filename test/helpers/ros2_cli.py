"""The real `ros2` command (vendored Jazzy ros2cli, installed by `make test`), or a skip."""

import shutil
import sys
from pathlib import Path

import pytest

__all__ = ['ros2']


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
