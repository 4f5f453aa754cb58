"""What a live capture keeps of a sample-indexed stream (mrfdct_ros.bags.capture)."""

import pytest
from builtin_interfaces.msg import Time
from mrfdct_interfaces.msg import BenchMeasurement, ControllerState, TorqueReference
from rclpy.serialization import serialize_message

from mrfdct_ros.bags.capture import CaptureWindow, RecentIndices, SampleHoles
from mrfdct_ros.bags.cdr_layout import header_sample_index


@pytest.mark.parametrize('frame_id', ['', 'b', 'bench', 'a_longer_frame_id'])
@pytest.mark.parametrize('msg_type', [BenchMeasurement, TorqueReference, ControllerState])
def test_the_sample_index_is_read_from_the_cdr_bytes(msg_type, frame_id):
    for index in (0, 1, 1000, 2**40 + 7):
        msg = msg_type(sample_index=index)
        msg.header.frame_id = frame_id
        msg.header.stamp = Time(sec=12, nanosec=345)
        assert header_sample_index(serialize_message(msg)) == index


def test_the_window_is_inclusive_and_open_where_zero():
    assert [k for k in range(10) if CaptureWindow(3, 5).contains(k)] == [3, 4, 5]
    assert [k for k in range(10) if CaptureWindow(7, 0).contains(k)] == [7, 8, 9]
    assert all(CaptureWindow().contains(k) for k in range(10)) and not CaptureWindow()
    with pytest.raises(ValueError, match='last_sample_index 2 is before first_sample_index 5'):
        CaptureWindow(5, 2)


def test_a_sample_offered_again_is_kept_once_but_a_reset_is_recorded():
    recent = RecentIndices()
    # a stream, a waiting step offered twice, the scheduler re-sending k and k + 1
    offered = [10, 11, 12, 12, 12, 13, 12, 13, 14, 0, 1, 2]
    assert [k for k in offered if recent.add(k)] == [10, 11, 12, 13, 14, 0, 1, 2]


def holes_of(indices):
    holes = SampleHoles()
    for index in indices:
        holes.add(index)
    return holes


def test_the_samples_missing_from_a_stream_of_one_per_sample_are_counted():
    dense = holes_of([*range(100, 500), *range(533, 900), *range(905, 1000)])
    assert dense.missing() == 33 + 5 and dense.holes == [(499, 33), (899, 5)]
    assert dense.describe() == '38 samples missing in 2 holes, the first after sample 499'
    assert holes_of(range(0, 30)).describe() == ''
    one = holes_of([*range(0, 20), *range(21, 40)])
    assert one.describe() == '1 sample missing in 1 hole, the first after sample 19'


def test_sparse_streams_and_resets_have_no_holes():
    assert holes_of(range(0, 5000, 50)).missing() == 0   # a controller state every 50
    # gear states: on change and on the wall clock, now and then at consecutive samples
    assert holes_of([0, 1, 700, 701, 702, 1500, 2600, 2601]).missing() == 0
    assert holes_of([*range(500, 600), *range(0, 100)]).missing() == 0  # a plant reset
    # a hole in a stream too short to tell it is one per sample
    assert holes_of([0, 1, 2, 3, 10, 11, 12]).missing() == 0
