"""The chunk reader for indexed MCAP gives rosbags' messages in rosbags' order."""

import struct

import numpy as np
import pytest
import yaml
from helpers.bag_messages import T, measurement

from mrfdct_ros.bags import mcap_chunks
from mrfdct_ros.bags.reader import BagError, read_series
from mrfdct_ros.bags.writer import BagWriter

MEASUREMENT = 'mrfdct_interfaces/msg/BenchMeasurement'
FIELDS = {'torque': '/bench/measurement:output_torque_nm',
          'index': '/bench/measurement:sample_index'}


def bench_bag(path, n, compression='zstd', start=0, log_times=None):
    with BagWriter(path, compression=compression) as bag:
        for k in range(start, start + n):
            t_ns = 10**9 + k * 10**6 if log_times is None else log_times[k - start]
            bag.write('/bench/measurement', MEASUREMENT, t_ns,
                      measurement(k, 1.0 + k * 1e-3, np.sin(k / 50), 30 + np.cos(k / 70)))
            if k % 10 == 0:
                bag.write('/cmd', 'std_msgs/msg/Float64', t_ns + 1,
                          T['std_msgs/msg/Float64'](data=k / 10))


def assert_same_as_rosbags(bag, fields, time_source='header'):
    fast = read_series(bag, fields, time_source)
    slow = read_series(bag, fields, time_source, fast=False)
    for channel in fields:
        np.testing.assert_array_equal(fast[channel][0], slow[channel][0])
        np.testing.assert_array_equal(fast[channel][1], slow[channel][1])
    return fast


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_many_chunks_read_like_rosbags(tmp_path, compression):
    bag = tmp_path / 'bag'
    bench_bag(bag, 30_000, compression)
    (mcap,) = bag.glob('*.mcap')
    plan = mcap_chunks.plan([mcap], {'/bench/measurement'})
    assert plan is not None and len(plan.chunks) >= 3  # this reader, not the fallback
    got = assert_same_as_rosbags(bag, {**FIELDS, 'cmd': '/cmd:data'}, 'log')
    np.testing.assert_array_equal(got['index'][1], np.arange(30_000))
    assert_same_as_rosbags(mcap, FIELDS)  # a bare .mcap file too


def test_records_of_one_size_are_located_without_the_walk(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        for k in range(20_000):
            writer.write('/m', MEASUREMENT, k, measurement(k, k * 1e-3, 1.0, 2.0))
    (mcap,) = bag.glob('*.mcap')
    plan = mcap_chunks.plan([mcap], {'/m'})
    data = mcap.read_bytes()
    chunk = plan.chunks[1]  # a later chunk holds message records only
    name_size = struct.unpack_from('<I', data, chunk.offset + 37)[0]
    begin = chunk.offset + 41 + name_size + 8
    records = data[begin:begin + chunk.uncompressed_size]
    starts, lengths, ids, times = mcap_chunks._message_records(records)
    pos, walked = 0, []
    while pos < len(records):  # reference: the record-by-record walk
        op, length = struct.unpack_from('<BQ', records, pos)
        key, _, log_time = struct.unpack_from('<HIQ', records, pos + 9)
        walked.append((pos + 9, length, key, log_time))
        pos += 9 + length
    assert len(walked) > 1000
    assert np.array_equal(np.c_[starts, lengths, ids, times], np.array(walked))


def test_split_bag_of_two_files(tmp_path):
    first, second, bag = tmp_path / 'a', tmp_path / 'b', tmp_path / 'split'
    bench_bag(first, 4000)
    bench_bag(second, 4000, start=4000)
    bag.mkdir()
    meta = yaml.safe_load((first / 'metadata.yaml').read_text())
    other = yaml.safe_load((second / 'metadata.yaml').read_text())
    info, info2 = meta['rosbag2_bagfile_information'], other['rosbag2_bagfile_information']
    for source in (first, second):
        (source / f'{source.name}.mcap').rename(bag / f'{source.name}.mcap')
    info['relative_file_paths'] = ['a.mcap', 'b.mcap']
    info['files'] = info['files'] + [dict(f, path='b.mcap') for f in info2['files']]
    info['message_count'] += info2['message_count']
    info['duration']['nanoseconds'] = (info2['starting_time']['nanoseconds_since_epoch'] +
                                       info2['duration']['nanoseconds'] -
                                       info['starting_time']['nanoseconds_since_epoch'])
    for topic, topic2 in zip(info['topics_with_message_count'],
                             info2['topics_with_message_count'], strict=True):
        topic['message_count'] += topic2['message_count']
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    assert mcap_chunks.plan(mcap_chunks.mcap_files(bag), {'/bench/measurement'}) is not None
    got = assert_same_as_rosbags(bag, FIELDS)
    np.testing.assert_array_equal(got['index'][1], np.arange(8000))


def test_unsorted_log_times_are_sorted_as_rosbags_sorts_them(tmp_path):
    rng = np.random.default_rng(3)
    log_times = 10**9 + np.sort(rng.integers(0, 10**9, 20_000))
    log_times[100:200] = log_times[100:200][::-1]  # inside one chunk
    log_times[150] = log_times[151]                # a tie keeps the write order
    bag = tmp_path / 'bag'
    bench_bag(bag, 20_000, log_times=log_times.tolist())
    assert_same_as_rosbags(bag, FIELDS, 'log')
    # Chunks overlapping in time need rosbags' merge: the reader declines them.
    late = tmp_path / 'late'
    bench_bag(late, 20_000, log_times=rng.permutation(log_times).tolist())
    (mcap,) = late.glob('*.mcap')
    assert mcap_chunks.plan([mcap], {'/bench/measurement'}) is None
    assert_same_as_rosbags(late, FIELDS, 'log')


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_a_corrupt_chunk_is_named(tmp_path, compression):
    bag = tmp_path / 'bag'
    bench_bag(bag, 20_000, compression)
    (mcap,) = bag.glob('*.mcap')
    chunk = mcap_chunks.plan([mcap], {'/bench/measurement'}).chunks[1]
    data = bytearray(mcap.read_bytes())
    name_size = struct.unpack_from('<I', data, chunk.offset + 37)[0]
    records = chunk.offset + 41 + name_size + 8
    if compression == 'zstd':
        data[records:records + 4] = b'XXXX'  # not a zstd frame
    else:
        data[records + 1:records + 9] = struct.pack('<Q', 10**7)  # a record overrunning it
    mcap.write_bytes(bytes(data))
    for fast in (True, False):
        with pytest.raises(BagError, match=rf'{bag}: cannot read messages \('):
            read_series(bag, FIELDS, fast=fast)


def reference_mcap(path, compression, index_types=None):
    """A file from the MCAP project's own writer (CRCs, records repeated in the summary).

    Two topics of other sizes are interleaved in each chunk.
    """
    from mcap.writer import CompressionType, Writer

    options = {} if index_types is None else {'index_types': index_types}
    with path.open('wb') as stream:
        writer = Writer(stream, chunk_size=64 * 1024, compression=getattr(
            CompressionType, compression.upper()), **options)
        writer.start(profile='ros2', library='reference')
        double = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data')
        integer = writer.register_schema('std_msgs/msg/Int32', 'ros2msg', b'int32 data')
        cmd = writer.register_channel('/cmd', 'cdr', double)
        count = writer.register_channel('/count', 'cdr', integer)
        for k in range(20_000):
            t_ns = 10**9 + k * 10**6
            writer.add_message(cmd, t_ns, b'\0\1\0\0' + struct.pack('<d', k / 8), t_ns, k)
            if k % 3 == 0:
                writer.add_message(count, t_ns + 5, b'\0\1\0\0' + struct.pack('<i', -k),
                                   t_ns + 5, k)
        writer.finish()
    return path


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_files_of_the_reference_mcap_writer(tmp_path, compression):
    mcap = reference_mcap(tmp_path / 'reference.mcap', compression)
    plan = mcap_chunks.plan([mcap], {'/cmd', '/count'})
    assert plan is not None and len(plan.chunks) > 5
    fields = {'cmd': '/cmd:data', 'count': '/count:data'}
    got = assert_same_as_rosbags(mcap, fields, 'log')
    np.testing.assert_array_equal(got['cmd'][1], np.arange(20_000) / 8)
    np.testing.assert_array_equal(got['count'][1], -np.arange(0, 20_000, 3))


def test_a_chunk_failing_its_crc_is_named(tmp_path):
    mcap = reference_mcap(tmp_path / 'reference.mcap', 'none')
    chunk = mcap_chunks.plan([mcap], {'/cmd'}).chunks[2]
    data = bytearray(mcap.read_bytes())
    name_size = struct.unpack_from('<I', data, chunk.offset + 37)[0]
    value = chunk.offset + 41 + name_size + 8 + chunk.uncompressed_size // 2
    data[value] ^= 0xFF  # one byte of one message's value: only the CRC can tell
    mcap.write_bytes(bytes(data))
    for fast in (True, False):
        with pytest.raises(BagError, match=r'cannot read messages \(.*(checksum|CRC)'):
            read_series(mcap, {'cmd': '/cmd:data'}, 'log', fast=fast)


def test_chunks_without_a_message_index_and_files_without_an_index(tmp_path):
    from mcap.writer import IndexType

    # Chunk index only: each chunk may hold any channel, so all are read. (rosbags 0.11.9
    # picks chunks by their message index and so finds no messages in such a file.)
    mcap = reference_mcap(tmp_path / 'chunks.mcap', 'zstd', index_types=IndexType.CHUNK)
    plan = mcap_chunks.plan([mcap], {'/count'})
    assert plan is not None and all(len(c.channels) == 2 for c in plan.chunks)
    got = read_series(mcap, {'count': '/count:data', 'cmd': '/cmd:data'}, 'log')
    np.testing.assert_array_equal(got['count'][1], -np.arange(0, 20_000, 3))
    np.testing.assert_array_equal(got['cmd'][0], (10**9 + np.arange(20_000) * 10**6) * 1e-9)
    # No index at all: left to rosbags, which scans the file.
    bare = reference_mcap(tmp_path / 'bare.mcap', 'zstd', index_types=IndexType.NONE)
    assert mcap_chunks.plan([bare], {'/count'}) is None
    got = read_series(bare, {'count': '/count:data'}, 'log')
    np.testing.assert_array_equal(got['count'][1], -np.arange(0, 20_000, 3))
