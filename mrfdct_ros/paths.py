"""Where the package's installed data (config, msg_defs) is, with or without a ROS install."""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ['data_directories', 'find_data']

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
