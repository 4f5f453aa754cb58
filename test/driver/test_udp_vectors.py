"""The wire format against docs/udp_protocol.md's test vectors, not against the codec."""

import re
from pathlib import Path

import pytest
from helpers.fake_bench import ReceivedCommand, feedback_datagram, parse_command

from mrfdct_ros.driver import udp_protocol as proto

DOC = Path(__file__).resolve().parents[2] / 'docs' / 'udp_protocol.md'

COMMAND_FIELDS = {'sequence': 0x01020304, 'stamp_ns': 1234567890123, 'clutch1_current_a': 1.25,
                  'clutch2_current_a': 0.5, 'flags': 3, 'answers': 0xBEEF}
FEEDBACK_FIELDS = {'sequence': 0xA0B0C0D0, 'stamp_ns': 9876543210, 'clutch1_current_a': 1.25,
                   'clutch2_current_a': 0.5, 'output_torque_nm': 42.0,
                   'input_speed_rad_s': 150.0, 'output_speed_rad_s': -3.5, 'status': 5}


def vector(kind: str) -> bytes:
    """The `kind:` line of the document's test vectors."""
    found = re.findall(rf'^{kind}: ([0-9a-f ]+)$', DOC.read_text(), flags=re.MULTILINE)
    assert len(found) == 1, f'{DOC}: expected one "{kind}:" vector, found {len(found)}'
    return bytes.fromhex(found[0])


def stated_crc(kind: str) -> int:
    """The CRC-32 the document states in the vector's description."""
    text = DOC.read_text().split('## Test vectors')[1]
    heading = {'command': 'Command:', 'feedback': 'Feedback:'}[kind]
    return int(re.search(r'CRC-32\s+0x([0-9A-F]{8})', text.split(heading)[1]).group(1), 16)


def crc32_bitwise(data: bytes) -> int:
    """CRC-32 bit by bit: reflected polynomial 0xEDB88320, init and final xor 0xFFFFFFFF."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc ^ 0xFFFFFFFF


@pytest.mark.parametrize(('kind', 'size'), [('command', 32), ('feedback', 48)])
def test_the_vectors_carry_the_stated_crc_little_endian(kind, size):
    data = vector(kind)
    assert len(data) == size
    assert crc32_bitwise(data[:-4]) == stated_crc(kind)
    assert data[-4:] == stated_crc(kind).to_bytes(4, 'little')
    assert crc32_bitwise(b'123456789') == 0xCBF43926  # the standard check value


def test_the_driver_encodes_and_decodes_the_command_vector():
    assert proto.encode_command(proto.Command(**COMMAND_FIELDS)) == vector('command')
    assert proto.decode_command(vector('command')) == proto.Command(**COMMAND_FIELDS)


def test_the_driver_encodes_and_decodes_the_feedback_vector():
    assert proto.encode_feedback(proto.Feedback(**FEEDBACK_FIELDS)) == vector('feedback')
    assert proto.decode_feedback(vector('feedback')) == proto.Feedback(**FEEDBACK_FIELDS)


def test_the_fake_bench_speaks_the_vectors():
    assert parse_command(vector('command')) == ReceivedCommand(**COMMAND_FIELDS)
    fields = FEEDBACK_FIELDS
    assert feedback_datagram(fields['sequence'], fields['stamp_ns'], fields['clutch1_current_a'],
                             fields['clutch2_current_a'], fields['output_torque_nm'],
                             fields['input_speed_rad_s'], fields['output_speed_rad_s'],
                             status=fields['status']) == vector('feedback')


@pytest.mark.parametrize('kind', ['command', 'feedback'])
def test_one_flipped_bit_anywhere_is_refused(kind):
    decode = {'command': proto.decode_command, 'feedback': proto.decode_feedback}[kind]
    data = vector(kind)
    for bit in range(0, len(data) * 8, 7):
        mangled = bytearray(data)
        mangled[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(proto.ProtocolError):
            decode(bytes(mangled))
