"""Bag reading and writing without a ROS install (rosbags), typed from msg_defs."""

from mrfdct_ros.bags.typestore import (
    INTERFACE_PACKAGE,
    find_msg_defs,
    interface_definitions,
    make_typestore,
)

__all__ = ['INTERFACE_PACKAGE', 'find_msg_defs', 'interface_definitions', 'make_typestore']
