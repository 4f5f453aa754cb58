"""UDP protocol v1: encoding, checksums, versions, sequence filtering."""

import pytest

from mrfdct_ros.driver import udp_protocol as proto


def test_round_trip_and_sizes():
    command = proto.Command(sequence=7, stamp_ns=123, clutch1_current_a=1.5,
                            clutch2_current_a=0.25, flags=proto.FLAG_SAFE_STATE)
    data = proto.encode_command(command)
    assert len(data) == proto.COMMAND_SIZE == 32
    assert proto.decode_command(data) == command
    # the answered feedback's sequence, low 16 bits at offset 6 (docs/udp_protocol.md)
    answering = proto.Command(sequence=8, stamp_ns=124, clutch1_current_a=1.5,
                              clutch2_current_a=0.25, flags=proto.FLAG_ANSWERS,
                              answers=0x1_BEEF & 0xFFFF)
    data = proto.encode_command(answering)
    assert data[5] == 2 and data[6:8] == (0xBEEF).to_bytes(2, 'little')
    assert proto.decode_command(data) == answering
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


def test_sequence_filter_resynchronises_after_a_run_of_old_datagrams_in_sequence():
    from mrfdct_ros.driver.udp_protocol import SequenceFilter

    f = SequenceFilter()
    assert f.accept(100) and f.accept(100 + 2**31 - 1)  # a stray far ahead, still "new"
    refused = [f.accept(101 + k) for k in range(SequenceFilter.RESYNC_RUN - 1)]
    assert not any(refused) and f.resyncs == 0
    assert f.accept(100 + SequenceFilter.RESYNC_RUN) and f.resyncs == 1  # the 20th resyncs
    assert f.accept(101 + SequenceFilter.RESYNC_RUN)
    # reordered singles never resync: each old one is followed by accepted new ones
    g = SequenceFilter()
    for k in range(0, 200, 2):
        assert g.accept(k + 1)
        assert not g.accept(k)
    assert g.resyncs == 0 and g.dropped_old == 100
    # old datagrams that do not follow one another never resync either
    h = SequenceFilter()
    h.accept(1000)
    assert not any(h.accept(k * 7 % 900) for k in range(100)) and h.resyncs == 0


def test_sequence_filter_counts_exactly_and_halves_the_ring_at_2_31():
    from mrfdct_ros.driver.udp_protocol import SequenceFilter

    f = SequenceFilter()
    assert (f.last, f.accepted, f.dropped_old, f.lost, f.resyncs) == (None, 0, 0, 0, 0)
    assert f.accept(7) and (f.last, f.accepted, f.lost) == (7, 1, 0)  # the first is no loss
    assert f.accept(7 + 0x7FFFFFFF)  # 2^31 - 1 ahead: still new, all between lost
    assert f.lost == 0x7FFFFFFE and f.accepted == 2
    assert not f.accept(7 + 0x7FFFFFFF + 0x80000000)  # exactly 2^31 ahead: old
    assert not f.accept(7 + 0x7FFFFFFF)               # a duplicate: old
    assert f.dropped_old == 2 and f.accepted == 2 and f.last == 7 + 0x7FFFFFFF
    w = SequenceFilter()
    assert w.accept(0xFFFFFFFE) and w.accept(0x00000001)  # across the wrap: 2 lost
    assert w.lost == 2 and w.last == 1


def test_a_resync_loses_nothing_and_an_accepted_datagram_ends_a_refused_run():
    from mrfdct_ros.driver.udp_protocol import SequenceFilter

    run = SequenceFilter.RESYNC_RUN
    f = SequenceFilter()
    f.accept(5000)
    for k in range(run - 1):  # a restarted bench counting from 0: old, but in sequence
        assert not f.accept(k)
    assert f.accept(run - 1) and f.resyncs == 1 and f.last == run - 1
    assert f.lost == 0 and f.dropped_old == run
    assert f.accept(run) and f.lost == 0
    g = SequenceFilter()
    g.accept(5000)
    for k in range(run - 1):
        assert not g.accept(k)
    assert g.accept(5001)  # the old bench answers again: the refused run is over
    for k in range(run - 1, 2 * run - 2):  # 19 more in sequence do not resync on their own
        assert not g.accept(k)
    assert g.resyncs == 0
    assert g.accept(2 * run - 2) and g.resyncs == 1  # the 20th of the new run does


def test_a_bad_datagram_is_named_by_its_kind():
    from mrfdct_ros.driver.udp_protocol import (
        COMMAND_SIZE,
        FEEDBACK_SIZE,
        ProtocolError,
        decode_command,
        decode_feedback,
    )

    with pytest.raises(ProtocolError, match=f'^command: 3 bytes, expected {COMMAND_SIZE}$'):
        decode_command(b'abc')
    with pytest.raises(ProtocolError, match=f'^feedback: 3 bytes, expected {FEEDBACK_SIZE}$'):
        decode_feedback(b'abc')


def test_every_resync_is_counted():
    from mrfdct_ros.driver.udp_protocol import SequenceFilter

    f = SequenceFilter()
    f.accept(10_000)
    for restart in (1, 2):  # the bench restarts twice, counting from 0 each time
        for k in range(SequenceFilter.RESYNC_RUN):
            f.accept(k)
        assert f.resyncs == restart
