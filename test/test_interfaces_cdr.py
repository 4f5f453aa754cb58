"""The rosbags typestore built from msg_defs and rclpy's generated types agree to the byte."""

import numpy as np
import pytest
from helpers.interface_values import all_interface_types, fill, to_plain, to_rosbags
from rclpy.serialization import deserialize_message, serialize_message

from mrfdct_ros.bags import interface_definitions, make_typestore
from mrfdct_ros.bags.cdr_layout import message_end, padding_mask

TYPES = all_interface_types()


def assert_same_encoding(rosbags_bytes, rclpy_bytes, type_name, typestore):
    """Equal in every byte that carries data.

    Fast CDR leaves alignment padding uninitialised and rclpy's buffer may run a few bytes
    past the last field (its size estimate); rosbags writes zero padding and stops at the end.
    """
    end = message_end(rclpy_bytes, type_name, typestore)
    assert len(rosbags_bytes) == end
    data = ~padding_mask(rclpy_bytes, type_name, typestore)[:end]
    ours = np.frombuffer(rosbags_bytes, np.uint8)
    theirs = np.frombuffer(rclpy_bytes, np.uint8)[:end]
    assert np.array_equal(ours[data], theirs[data])
    assert not ours[~data].any()


@pytest.fixture(scope='module')
def typestore():
    return make_typestore()


def test_every_generated_type_is_registered(typestore):
    registered = {name for name in typestore.types if name.startswith('mrfdct_interfaces/')}
    assert registered == {name for name, _ in TYPES}


@pytest.mark.parametrize(('type_name', 'cls'), TYPES, ids=[n for n, _ in TYPES])
@pytest.mark.parametrize('seed', [0, 3])
def test_rosbags_cdr_equals_rclpy_cdr(typestore, type_name, cls, seed):
    message = fill(cls(), seed)
    rclpy_bytes = serialize_message(message)
    rosbags_message = to_rosbags(message, typestore, type_name)
    rosbags_bytes = bytes(typestore.serialize_cdr(rosbags_message, type_name))
    assert_same_encoding(rosbags_bytes, rclpy_bytes, type_name, typestore)
    end = message_end(rclpy_bytes, type_name, typestore)
    decoded = typestore.deserialize_cdr(rclpy_bytes[:end], type_name)
    assert to_plain(decoded) == to_plain(message)
    assert to_plain(deserialize_message(rclpy_bytes, cls)) == to_plain(message)


def test_default_messages_round_trip(typestore):
    for type_name, cls in TYPES:
        raw = serialize_message(cls())
        end = message_end(raw, type_name, typestore)
        decoded = typestore.deserialize_cdr(raw[:end], type_name)
        again = bytes(typestore.serialize_cdr(decoded, type_name))
        assert_same_encoding(again, raw, type_name, typestore)


def test_padding_mask_finds_the_padding_of_a_known_layout(typestore):
    # header: Time (8) + frame_id '' (4 + 1) -> 3 bytes of padding before uint64 sample_index.
    from mrfdct_interfaces.msg import ClutchCurrents

    raw = serialize_message(ClutchCurrents())
    mask = padding_mask(raw, 'mrfdct_interfaces/msg/ClutchCurrents', typestore)
    assert len(raw) == 4 + 8 + 5 + 3 + 8 + 8 + 8
    assert np.flatnonzero(mask).tolist() == [17, 18, 19]
    with pytest.raises(ValueError, match='truncated'):
        padding_mask(raw[:20], 'mrfdct_interfaces/msg/ClutchCurrents', typestore)


def test_malformed_definition_names_the_file(tmp_path):
    (tmp_path / 'msg').mkdir()
    (tmp_path / 'action').mkdir()
    (tmp_path / 'action' / 'Broken.action').write_text('uint8 a\n---\nuint8 b\n')
    with pytest.raises(ValueError, match=r'Broken\.action: expected 3 section'):
        interface_definitions(tmp_path)
