"""A rosbags typestore with the standard ROS 2 Jazzy types plus mrfdct_interfaces from msg_defs.

The same .msg/.srv/.action text that rosidl builds into the interface package is parsed here
at run time, so bags written by our tools and bags recorded on a ROS 2 system agree to the byte.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from mrfdct_ros.paths import find_data

__all__ = ['INTERFACE_PACKAGE', 'find_msg_defs', 'interface_definitions', 'make_typestore']

INTERFACE_PACKAGE = 'mrfdct_interfaces'

# An interface file splits into sections at lines holding only '---'.
_SECTION_SPLIT = re.compile(r'^---[ \t]*$', re.MULTILINE)
# Services are not recorded in bags, so only messages and the action parts are registered.
_SECTION_SUFFIXES = {
    'msg': ('',),
    'action': ('_Goal', '_Result', '_Feedback'),
}


def find_msg_defs() -> Path:
    """Return the msg_defs folder: the source tree's, else the installed share/ copy."""
    return find_data('msg_defs/msg').parent


def interface_definitions(msg_defs: Path | None = None) -> dict[str, str]:
    """Map each type name (e.g. 'mrfdct_interfaces/action/Shift_Goal') to its message text.

    Actions are split into their goal/result/feedback messages, named as rosidl names them.
    """
    root = Path(msg_defs) if msg_defs is not None else find_msg_defs()
    definitions: dict[str, str] = {}
    for kind, suffixes in _SECTION_SUFFIXES.items():
        for path in sorted((root / kind).glob(f'*.{kind}')):
            sections = _SECTION_SPLIT.split(path.read_text())
            if len(sections) != len(suffixes):
                raise ValueError(
                    f'{path}: expected {len(suffixes)} section(s) separated by ---, '
                    f'found {len(sections)}')
            for suffix, text in zip(suffixes, sections, strict=True):
                definitions[f'{INTERFACE_PACKAGE}/{kind}/{path.stem}{suffix}'] = text
    if not definitions:
        raise FileNotFoundError(f'{root}: no .msg, .srv or .action files')
    return definitions


@lru_cache(maxsize=4)
def make_typestore(msg_defs: Path | None = None) -> Typestore:
    """Return a ROS 2 Jazzy typestore with every mrfdct_interfaces type registered."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name, text in interface_definitions(msg_defs).items():
        types.update(get_types_from_msg(text, name))
    typestore.register(types)
    return typestore
