"""Files: where the installed data is (config, msg_defs), and writing a file atomically.

The data is found with or without a ROS install.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import tempfile
from pathlib import Path

__all__ = ['data_directories', 'find_data', 'owner_tag', 'remove_abandoned',
           'write_text_atomic']

_SOURCE_TREE = Path(__file__).resolve().parents[1]


def data_directories() -> list[Path]:
    """Candidates in order: the source tree, share/ of this prefix, the ament index's."""
    candidates = [_SOURCE_TREE, Path(sys.prefix) / 'share' / 'mrfdct_ros']
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('mrfdct_ros')))
    except Exception:  # noqa: BLE001  (no ament index: not a ROS install, fall through)
        pass
    return candidates


def find_data(relative: str) -> Path:
    """First existing <candidate>/<relative>; FileNotFoundError lists where it looked."""
    candidates = [c / relative for c in data_directories()]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f'{relative} not found; looked in: '
                            + ', '.join(str(c) for c in candidates))


def owner_tag() -> str:
    """'<host>-<pid>-': names temporary files so that a later run can tell they are orphans."""
    return f"{socket.gethostname().replace('-', '_')}-{os.getpid()}-"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_abandoned(directory: str | os.PathLike, prefix: str) -> list[Path]:
    """Remove <prefix><owner_tag()>* entries whose owner process is gone; return them.

    Only entries made on this host by a process that no longer exists count as abandoned
    (a killed run); anything else, a live run's files included, is left alone.
    """
    directory, host = Path(directory), socket.gethostname().replace('-', '_')
    removed = []
    try:
        entries = list(directory.glob(f'{prefix}{host}-*-*'))
    except OSError:
        return removed
    for entry in entries:
        pid = entry.name[len(prefix) + len(host) + 1:].split('-', 1)[0]
        if not pid.isdigit() or _pid_alive(int(pid)):
            continue
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
            removed.append(entry)
        except OSError:
            pass
    return removed


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write text to path through a temporary file in its folder renamed into place.

    Readers never see half a file, and a failed write leaves nothing behind; the temporary
    files of writers that were killed on the way are removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_abandoned(path.parent, f'.{path.name}.')
    handle, temporary = tempfile.mkstemp(prefix=f'.{path.name}.{owner_tag()}',
                                         dir=path.parent)
    try:
        with os.fdopen(handle, 'w') as stream:
            stream.write(text)
        os.chmod(temporary, 0o644)  # mkstemp makes it private; these files are for reading
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
