"""UDP protocol v1: encoding, checksums, versions, sequence filtering."""

import pytest

from mrfdct_ros.driver import udp_protocol as proto


def test_round_trip_and_sizes():
    command = proto.Command(sequence=7, stamp_ns=123, clutch1_current_a=1.5,
                            clutch2_current_a=0.25, flags=proto.FLAG_SAFE_STATE)
    data = proto.encode_command(command)
    assert len(data) == proto.COMMAND_SIZE == 32
    assert proto.decode_command(data) == command
    feedback = proto.Feedback(9, 456, 1.0, 0.5, 42.0, 150.0, 0.0, 3)
    data = proto.encode_feedback(feedback)
    assert len(data) == proto.FEEDBACK_SIZE == 48
    assert proto.decode_feedback(data) == feedback


@pytest.mark.parametrize(('mangle', 'message'), [
    (lambda d: d[:-1], 'feedback: 47 bytes, expected 48'),
    (lambda d: d[:20] + bytes([d[20] ^ 1]) + d[21:], 'feedback: checksum mismatch'),
    (lambda d: proto._seal(b'MRFC' + d[4:-4]), "feedback: bad magic b'MRFC'"),
    (lambda d: proto._seal(d[:4] + bytes([2]) + d[5:-4]), 'protocol version 2'),
])
def test_bad_datagrams_are_named(mangle, message):
    data = proto.encode_feedback(proto.Feedback(1, 0, 0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(proto.ProtocolError, match=message.replace('(', r'\(')):
        proto.decode_feedback(mangle(data))


def test_sequence_filter_drops_old_and_counts_lost():
    f = proto.SequenceFilter()
    assert [f.accept(s) for s in (1, 2, 5, 4, 5, 6)] == [True, True, True, False, False, True]
    assert f.lost == 2 and f.dropped_old == 2
    f = proto.SequenceFilter()
    assert f.accept(0xFFFFFFFF) and f.accept(0)  # wraps around
