"""Fill any generated ROS message with distinct values, compare messages, convert to rosbags."""

import array
import dataclasses
import importlib

import numpy as np

MESSAGE_NAMES = [
    'BenchMeasurement', 'ClutchCurrents', 'ControllerState', 'GearState', 'ModelFit',
    'PlantTruth', 'ShiftResult', 'StateSpaceModel', 'TorqueReference',
]
ACTION_NAMES = ['Identify', 'Shift']

_INTS = {'uint8': 255, 'int8': 127, 'uint16': 65535, 'int16': 32767, 'uint32': 2**32 - 1,
         'int32': 2**31 - 1, 'uint64': 2**64 - 1, 'int64': 2**63 - 1, 'octet': 255, 'char': 255}


_DTYPES = {'double': np.float64, 'float': np.float32, 'boolean': np.bool_, 'octet': np.uint8,
           'uint8': np.uint8, 'int8': np.int8, 'uint16': np.uint16, 'int16': np.int16,
           'uint32': np.uint32, 'int32': np.int32, 'uint64': np.uint64, 'int64': np.int64}


def all_interface_types():
    """(type name, rclpy class) of every message and action part of mrfdct_interfaces."""
    msg = importlib.import_module('mrfdct_interfaces.msg')
    action = importlib.import_module('mrfdct_interfaces.action')
    types = [(f'mrfdct_interfaces/msg/{n}', getattr(msg, n)) for n in MESSAGE_NAMES]
    for name in ACTION_NAMES:
        cls = getattr(action, name)
        for part in ('Goal', 'Result', 'Feedback'):
            types.append((f'mrfdct_interfaces/action/{name}_{part}', getattr(cls, part)))
    return types


def _message_class(type_string):
    package, name = type_string.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _value(type_string, seed):
    if type_string == 'double' or type_string == 'float':
        return seed * 1.25 + 0.5 if type_string == 'double' else float(np.float32(seed + 0.5))
    if type_string == 'boolean':
        return seed % 2 == 1
    if type_string == 'string':
        return f'value-{seed}-\u00b5'
    if type_string in _INTS:
        return (seed * 7 + 1) % (_INTS[type_string] + 1)
    return fill(_message_class(type_string)(), seed)


def fill(message, seed=1):
    """Set every field of a message (recursively) to a value derived from seed."""
    for index, (name, type_string) in enumerate(message.get_fields_and_field_types().items()):
        field_seed = seed * 31 + index
        if type_string.startswith('sequence<'):
            inner = type_string[len('sequence<'):-1].split(',')[0]
            values = [_value(inner, field_seed + k) for k in range(3)]
            setattr(message, name, values)
        else:
            setattr(message, name, _value(type_string, field_seed))
    return message


def to_plain(message):
    """Return a message as nested dicts and lists, to compare rclpy and rosbags values."""
    if hasattr(message, 'get_fields_and_field_types'):
        return {k: to_plain(getattr(message, k)) for k in message.get_fields_and_field_types()}
    if dataclasses.is_dataclass(message):
        # rosbags classes list constants (upper case) and __msgtype__ among their fields.
        return {f.name: to_plain(getattr(message, f.name)) for f in dataclasses.fields(message)
                if not f.name.isupper() and not f.name.startswith('__')}
    if isinstance(message, (list, tuple, array.array, np.ndarray)):
        return [to_plain(v) for v in message]
    if isinstance(message, np.generic):
        return message.item()
    return message


def to_rosbags(message, typestore, type_name):
    """Build the rosbags object with the same values as an rclpy message."""
    cls = typestore.types[type_name]
    kwargs = {}
    for (name, type_string), (_, field) in zip(
            message.get_fields_and_field_types().items(),
            _rosbags_fields(typestore, type_name), strict=True):
        value = getattr(message, name)
        kwargs[name] = _convert(value, type_string, field, typestore)
    return cls(**kwargs)


def _rosbags_fields(typestore, type_name):
    return typestore.fielddefs[type_name][1]


def _nested_name(type_string):
    package, name = type_string.split('/')
    return f'{package}/msg/{name}'


def _convert(value, type_string, field, typestore):
    if type_string.startswith('sequence<'):
        inner = type_string[len('sequence<'):-1].split(',')[0]
        if '/' in inner:
            return [to_rosbags(v, typestore, _nested_name(inner)) for v in value]
        if inner == 'string':
            return list(value)
        return np.asarray(value, dtype=_DTYPES[inner])
    if '/' in type_string:
        return to_rosbags(value, typestore, _nested_name(type_string))
    return value
