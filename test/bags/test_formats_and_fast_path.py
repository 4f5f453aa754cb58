"""Bag formats, and the vectorised decoder against rosbags' per-message decoding.

Formats: MCAP plain, zstd and lz4 chunks, sqlite3, old metadata, types only embedded.
"""

import shutil

import lz4.frame
import numpy as np
import pytest
import yaml
from helpers.bag_messages import T, header, measurement, stamp
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from mrfdct_ros.bags import make_typestore
from mrfdct_ros.bags.fast import decode_fields
from mrfdct_ros.bags.reader import BagError, read_series, segments_from_bags
from mrfdct_ros.bags.writer import BagWriter

N = 600
TS = make_typestore()
MEASUREMENT = 'mrfdct_interfaces/msg/BenchMeasurement'


def wrench(k):
    msg = T['geometry_msgs/msg/WrenchStamped'](header=header(1.0 + k * 1e-3), wrench=T[
        'geometry_msgs/msg/Wrench'](force=T['geometry_msgs/msg/Vector3'](x=k, y=0.0, z=0.0),
                                    torque=T['geometry_msgs/msg/Vector3'](
                                        x=0.0, y=0.0, z=30.0 + np.sin(k / 9.0))))
    msg.header.frame_id = 'shaft' + 'x' * (k % 3)  # three encoded sizes
    return msg


def joint_state(k):
    names = ['clutch1', 'clutch2'] if k % 2 else ['c1', 'clutch_number_two']  # same size,
    return T['sensor_msgs/msg/JointState'](                                    # other layout
        header=header(1.0 + k * 1e-3), name=names,
        position=np.array([0.0, 0.0]), velocity=np.array([]),
        effort=np.array([k * 0.5, 40.0 + np.cos(k / 7.0)]))


TOPICS = {
    '/bench/measurement': (MEASUREMENT, lambda k: measurement(
        k, 1.0 + k * 1e-3, 0.8 + 0.3 * np.sin(k / 11.0), 30.0 + 20.0 * np.sin(k / 13.0))),
    '/cmd': ('std_msgs/msg/Float64', lambda k: T['std_msgs/msg/Float64'](data=k * 0.25 - 3)),
    '/count': ('std_msgs/msg/Int32', lambda k: T['std_msgs/msg/Int32'](data=-k)),
    '/wrench': ('geometry_msgs/msg/WrenchStamped', wrench),
    '/joint_states': ('sensor_msgs/msg/JointState', joint_state),
}
FIELDS = {
    'current': '/bench/measurement:clutch1_current_a',
    'torque': '/bench/measurement:output_torque_nm',
    'index': '/bench/measurement:sample_index',
    'status': '/bench/measurement:status',
    'cmd': '/cmd:data',
    'count': '/count:data',
    'wrench_z': '/wrench:wrench.torque.z',
    'force_x': '/wrench:wrench.force.x',
    'effort1': '/joint_states:effort[1]',
    'effort0': '/joint_states:effort[0]',
}


def write_all(bag, compression='none'):
    with BagWriter(bag, compression=compression) as writer:
        for k in range(N):
            for topic, (msgtype, make) in TOPICS.items():
                writer.write(topic, msgtype, 10**9 + k * 10**6 + 7, make(k))


@pytest.fixture(scope='module')
def mixed_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp('mixed') / 'bag'
    write_all(bag)
    return bag


def test_fast_path_equals_rosbags_on_every_type(mixed_bag):
    for time_source in ('log', 'header'):
        fields = FIELDS if time_source == 'log' else {
            k: v for k, v in FIELDS.items() if not v.startswith(('/cmd', '/count'))}
        fast = read_series(mixed_bag, fields, time_source, fast=True)
        slow = read_series(mixed_bag, fields, time_source, fast=False)
        for channel in fields:
            np.testing.assert_array_equal(fast[channel][0], slow[channel][0])
            np.testing.assert_array_equal(fast[channel][1], slow[channel][1])
            assert len(fast[channel][1]) == N
    np.testing.assert_array_equal(fast['index'][1], np.arange(N))


def test_fixed_layouts_are_decoded_vectorised_and_the_rest_falls_back(mixed_bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([mixed_bag], default_typestore=TS) as reader:
        raws = {}
        for connection, _, raw in reader.messages():
            raws.setdefault(connection.topic, []).append(raw)
        typestore = reader.typestore
    decoded = decode_fields(raws['/bench/measurement'], MEASUREMENT, typestore,
                            {'t': 'output_torque_nm', 'sec': 'header.stamp.sec'})
    assert decoded is not None and len(decoded['t']) == N
    # three header sizes: three size classes, each vectorised
    assert decode_fields(raws['/wrench'], 'geometry_msgs/msg/WrenchStamped', typestore,
                         {'z': 'wrench.torque.z'}) is not None
    # one size, two layouts (names of other lengths): each layout vectorised on its own
    joint = decode_fields(raws['/joint_states'], 'sensor_msgs/msg/JointState', typestore,
                          {'e': 'effort[1]'})
    np.testing.assert_array_equal(joint['e'], 40.0 + np.cos(np.arange(N) / 7.0))
    # a layout per message is left to rosbags
    many = [TS.serialize_cdr(T['std_msgs/msg/String'](data='x' * k), 'std_msgs/msg/String')
            for k in range(100)]
    assert decode_fields(many, 'std_msgs/msg/String', TS, {}) is None
    big_endian = [bytes([0, 0, 0, 0]) + raw[4:] for raw in raws['/cmd']]
    assert decode_fields(big_endian, 'std_msgs/msg/Float64', typestore, {'d': 'data'}) is None


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_compressed_mcap_chunks(tmp_path, mixed_bag, compression):
    bag = tmp_path / compression
    if compression == 'zstd':
        write_all(bag, 'zstd')
    else:
        # ros2 bag can write lz4 chunks; rosbags' writer cannot, so swap its compressor in
        writer = BagWriter(bag, compression='zstd')
        with writer:
            storage = writer._writer.storage
            storage.compression, storage.compressor = 'lz4', lz4.frame.compress
            for k in range(N):
                writer.write('/cmd', 'std_msgs/msg/Float64', 10**9 + k * 10**6,
                             T['std_msgs/msg/Float64'](data=k * 0.25 - 3))
    data = (bag / f'{bag.name}.mcap').read_bytes()
    assert compression.encode() in data[:200_000]  # the chunk records name the codec
    assert (bag / f'{bag.name}.mcap').stat().st_size < \
        (mixed_bag / 'bag.mcap').stat().st_size / 2
    got = read_series(bag, {'cmd': '/cmd:data'}, 'log')
    np.testing.assert_array_equal(got['cmd'][1], np.arange(N) * 0.25 - 3)


def test_sqlite3_bag(tmp_path):
    bag = tmp_path / 'db3bag'
    with Writer(bag, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection('/bench/measurement', MEASUREMENT, typestore=TS)
        for k in range(N):
            message = TOPICS['/bench/measurement'][1](k)
            writer.write(connection, 10**9 + k * 10**6, TS.serialize_cdr(message, MEASUREMENT))
    assert list(bag.glob('*.db3'))
    segment = segments_from_bags([bag], {'torque_nm': FIELDS['torque']}, 0.001)[0]
    assert len(segment) == N


def downgrade(bag, version, drop=()):
    path = bag / 'metadata.yaml'
    data = yaml.safe_load(path.read_text())
    info = data['rosbag2_bagfile_information']
    info['version'] = version
    for key in drop:
        info.pop(key, None)
    for topic in info['topics_with_message_count']:
        topic['topic_metadata'].pop('type_description_hash', None)
        if version < 9:  # QoS profiles were a YAML string before Jazzy
            topic['topic_metadata']['offered_qos_profiles'] = ''
    path.write_text(yaml.safe_dump(data))


@pytest.mark.parametrize('version, distro', [(4, 'foxy'), (5, 'galactic/humble'), (6, 'humble'),
                                             (8, 'iron'), (9, 'jazzy')])
def test_metadata_of_every_distro_rosbags_reads(tmp_path, mixed_bag, version, distro):
    bag = tmp_path / f'v{version}'
    shutil.copytree(mixed_bag, bag)
    downgrade(bag, version, drop=('files', 'custom_data', 'ros_distro') if version < 8 else ())
    got = read_series(bag, {'cmd': '/cmd:data'}, 'log')
    assert len(got['cmd'][1]) == N, distro


@pytest.mark.parametrize('change, reason', [
    (lambda info: info.update(version=10), 'Rosbag2 version 10 not supported'),
    (lambda info: info.pop('topics_with_message_count'), 'topics_with_message_count'),
    (lambda info: info.update(storage_identifier='rosbag_v1'), "Storage plugin 'rosbag_v1'"),
])
def test_unreadable_metadata_is_named(tmp_path, mixed_bag, change, reason):
    bag = tmp_path / 'old'
    shutil.copytree(mixed_bag, bag)
    path = bag / 'metadata.yaml'
    data = yaml.safe_load(path.read_text())
    change(data['rosbag2_bagfile_information'])
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(BagError, match='cannot read bag') as info:
        read_series(bag, {'cmd': '/cmd:data'})
    assert str(bag) in str(info.value) and reason in str(info.value)


@pytest.mark.parametrize('text, reason', [
    ('rosbag2_bagfile_information:\n  version: 5\n  relative_file_paths: [\n',
     'metadata.yaml is not valid YAML at line 4, column 1: expected the node content'),
    ('\t\tfoo: [bar\n', 'metadata.yaml is not valid YAML at line 1, column 1: found character'),
    ('rosbag2_bagfile_information: 7\n', 'metadata.yaml does not have the rosbag2 layout'),
])
def test_corrupt_metadata_text_is_refused_in_one_line(tmp_path, mixed_bag, text, reason):
    bag = tmp_path / 'corrupt'
    shutil.copytree(mixed_bag, bag)
    (bag / 'metadata.yaml').write_text(text)
    with pytest.raises(BagError, match='cannot read bag') as info:
        read_series(bag, {'cmd': '/cmd:data'})
    message = str(info.value)
    assert reason in message and '\n' not in message and 'object is not' not in message
    # the same through mrfdct-identify: exit code 1 and one line
    import subprocess
    import sys
    from pathlib import Path
    result = subprocess.run([str(Path(sys.prefix) / 'bin' / 'mrfdct-identify'), str(bag),
                             '--spec', 'gear1_forward_best', '-o', str(tmp_path / 'm.yaml')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and result.stdout == ''
    assert result.stderr.count('\n') == 1 and reason in result.stderr


def test_a_custom_type_known_only_from_the_mcap_embedding(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(
        'std_msgs/Header header\nfloat64 clutch_torque_nm\nuint32[2] coil_counts\n',
        'vendor_bench/msg/ClutchSample'))
    assert 'vendor_bench/msg/ClutchSample' not in TS.types  # neither msg_defs nor Jazzy
    bag = tmp_path / 'vendor'
    msgtype = 'vendor_bench/msg/ClutchSample'
    cls = store.types[msgtype]
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/vendor/clutch', msgtype, typestore=store)
        for k in range(N):
            message = cls(header=store.types['std_msgs/msg/Header'](
                stamp=stamp(2.0 + k * 1e-3), frame_id='v'), clutch_torque_nm=k / 4.0,
                coil_counts=np.array([k, 2 * k], dtype=np.uint32))
            writer.write(connection, 10**9 + k, store.serialize_cdr(message, msgtype))
    fields = {'torque_nm': '/vendor/clutch:clutch_torque_nm',
              'counts': '/vendor/clutch:coil_counts[1]'}
    fast = read_series(bag, fields)
    slow = read_series(bag, fields, fast=False)
    np.testing.assert_array_equal(fast['torque_nm'][1], np.arange(N) / 4.0)
    np.testing.assert_array_equal(fast['counts'][1], 2 * np.arange(N))
    np.testing.assert_array_equal(fast['torque_nm'][0], slow['torque_nm'][0])


def test_progress_reaches_the_total_and_draws_a_bar_on_a_terminal(tmp_path, monkeypatch):
    import io

    from mrfdct_ros.bags import reader
    from mrfdct_ros.cli.identify import ProgressBar

    monkeypatch.setattr(reader, 'CHUNK_MESSAGES', 100)  # several chunks in a small bag
    bag = tmp_path / 'bag'
    write_all(bag)
    calls = []
    read_series(bag, {'cmd': '/cmd:data', 'z': '/wrench:wrench.torque.z'}, 'log',
                progress=lambda read, total: calls.append((read, total)))
    # Progress comes after every CHUNK_MESSAGES messages, or per MCAP chunk if those are larger.
    assert calls[-1] == (2 * N, 2 * N) and len(calls) >= 3
    assert [r for r, _ in calls] == sorted(r for r, _ in calls)

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr('mrfdct_ros.cli.identify.CHUNK_MESSAGES', 100)
    screen = Terminal()
    bar = ProgressBar(screen, width=10)
    for read, total in calls:
        bar(read, total)
    assert screen.getvalue().endswith('[##########] 100.0 %  1,200 / 1,200 messages\n')
    quiet = ProgressBar(io.StringIO())  # not a terminal: nothing drawn
    quiet(5, 1000)
    assert quiet.stream.getvalue() == ''
