"""Bags written with our writer are read back by field path; bad input is named."""

import numpy as np
import pytest
from helpers.bag_messages import T, header, measurement

from mrfdct_ros.bags import make_typestore
from mrfdct_ros.bags.reader import BagError, FieldPath, read_series, segments_from_bags
from mrfdct_ros.bags.writer import BagWriter
from mrfdct_ros.ident import ModelSpec, Segment, fit_model
from mrfdct_ros.ident.store import SegmentStore
from mrfdct_ros.plant import BenchPlant

DT = 0.001
TS = make_typestore()


def write_plant_bag(path, n=20_000, gap_at=None):
    current = 1.0 + 0.6 * np.sin(np.arange(n) * DT * 2 * np.pi * 1.3) + \
        0.3 * np.sin(np.arange(n) * DT * 2 * np.pi * 4.1)
    trace = BenchPlant(seed=4).simulate(np.c_[current, np.zeros(n)])
    with BagWriter(path) as bag:
        for k in range(n):
            if gap_at is not None and gap_at[0] <= k < gap_at[1]:
                continue
            t = 100.0 + k * DT
            bag.write('/bench/measurement', 'mrfdct_interfaces/msg/BenchMeasurement',
                      int(t * 1e9) + 12345, measurement(k, t, trace.measured_current_a[k, 0],
                                                        trace.measured_torque_nm[k]))
    return trace


def test_field_paths_parse_and_name_bad_steps():
    path = FieldPath.parse('/joint_states:effort[1]')
    assert path.topic == '/joint_states' and path.steps == (('effort', 1),)
    assert FieldPath.parse('/w:wrench.torque.z').steps == (('wrench', None), ('torque', None),
                                                           ('z', None))
    with pytest.raises(BagError, match='expected /topic:field'):
        FieldPath.parse('no_topic')
    with pytest.raises(BagError, match=r"'torque\[x\]' is not a field name"):
        FieldPath.parse('/w:torque[x]')


def test_round_trip_identifies_the_same_model_as_the_data_itself(tmp_path):
    trace = write_plant_bag(tmp_path / 'run')
    fields = {'clutch1_current_a': '/bench/measurement:clutch1_current_a',
              'output_torque_nm': '/bench/measurement:output_torque_nm'}
    (segment,) = segments_from_bags(tmp_path / 'run', fields, DT)
    assert segment.t0_s == pytest.approx(100.0) and len(segment) == 20_000
    assert np.allclose(segment.channels['output_torque_nm'], trace.measured_torque_nm,
                       atol=1e-9)
    spec = ModelSpec(name='g1', states=['output_torque_nm'],
                     inputs=[{'channel': 'clutch1_current_a'}])
    direct = Segment('direct', DT, {'clutch1_current_a': trace.measured_current_a[:, 0],
                                    'output_torque_nm': trace.measured_torque_nm})
    from_bag, from_data = fit_model(spec, [segment]), fit_model(spec, [direct])
    assert np.allclose(from_bag.a, from_data.a, rtol=1e-9)
    assert np.allclose(from_bag.b, from_data.b, rtol=1e-9)
    # a bare .mcap file reads the same
    (mcap,) = (tmp_path / 'run').glob('*.mcap')
    assert len(segments_from_bags(mcap, fields, DT)[0]) == 20_000


def test_stored_segments_equal_the_in_memory_ones(tmp_path):
    """Two topics at different rates with gaps: resampled into a store, read back the same."""
    with BagWriter(tmp_path / 'two') as bag:
        for k in range(30_000):
            if 9000 <= k < 9050:
                continue
            t = 5.0 + k * DT
            bag.write('/bench/measurement', 'mrfdct_interfaces/msg/BenchMeasurement',
                      int(t * 1e9), measurement(k, t, np.sin(t), np.cos(3 * t)))
            if k % 2 == 0 and not 20_000 <= k < 20_100:
                bag.write('/cmd', 'std_msgs/msg/Float64', int(t * 1e9) + 300_000,
                          T['std_msgs/msg/Float64'](data=t**2))
    fields = {'i': '/bench/measurement:clutch1_current_a', 'y': '/bench/measurement:'
              'output_torque_nm', 'u': '/cmd:data'}
    in_memory = segments_from_bags(tmp_path / 'two', fields, DT, time_source='log')
    with SegmentStore(tmp_path) as store:
        stored = segments_from_bags(tmp_path / 'two', fields, DT, time_source='log',
                                    store=store)
        assert [s.name for s in stored] == [s.name for s in in_memory] == \
            ['two#0', 'two#1', 'two#2']
        for a, b in zip(stored, in_memory, strict=True):
            assert a.t0_s == b.t0_s and len(a) == len(b) > 5000
            loaded = a.load()
            for channel in fields:
                assert np.array_equal(loaded.channels[channel], b.channels[channel])
            assert a.slice(100, 200).t0_s == pytest.approx(b.t0_s + 0.1)


def test_repeated_stamps_keep_the_first_sample(tmp_path):
    with BagWriter(tmp_path / 'repeats') as bag:
        for k, t in enumerate([0.0, 0.0, 0.0, 0.001, 0.002, 0.003]):
            bag.write('/m', 'mrfdct_interfaces/msg/BenchMeasurement', k,
                      measurement(k, t, float(k), 10.0))
    (segment,) = segments_from_bags(tmp_path / 'repeats', {'i': '/m:clutch1_current_a'}, DT)
    assert segment.channels['i'].tolist() == [0.0, 3.0, 4.0, 5.0]


def test_log_time_and_gaps_split_segments(tmp_path):
    write_plant_bag(tmp_path / 'gappy', n=6000, gap_at=(3000, 3100))
    fields = {'torque': '/bench/measurement:output_torque_nm'}
    segments = segments_from_bags(tmp_path / 'gappy', fields, DT, time_source='log')
    assert [len(s) for s in segments] == [3000, 2900]
    assert segments[0].t0_s == pytest.approx(100.0 + 12345e-9)


def test_standard_types_through_field_mapping(tmp_path):
    with BagWriter(tmp_path / 'foreign') as bag:
        for k in range(3000):
            t = k * DT
            bag.write('/cmd', 'std_msgs/msg/Float64', int(t * 1e9),
                      T['std_msgs/msg/Float64'](data=np.sin(t)))
            wrench = T['geometry_msgs/msg/WrenchStamped'](
                header=header(t), wrench=T['geometry_msgs/msg/Wrench'](
                    force=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                    torque=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=2 * np.sin(t))))
            bag.write('/wrench', 'geometry_msgs/msg/WrenchStamped', int(t * 1e9), wrench)
    series = read_series(tmp_path / 'foreign', {'u': '/cmd:data',
                                                'y': '/wrench:wrench.torque.z'}, 'log')
    assert np.allclose(series['y'][1], 2 * series['u'][1])


@pytest.mark.parametrize('spelling', ['synthetic', '/synthetic'])
def test_topics_are_found_with_or_without_their_leading_slash(tmp_path, spelling):
    """rosbag2_cpp's Writer records a topic given as 'synthetic' under that very name."""
    with BagWriter(tmp_path / 'cpp_style') as bag:
        for k in range(200):
            bag.write('synthetic', 'std_msgs/msg/Float64', 10**9 + k * 10**6,
                      T['std_msgs/msg/Float64'](data=k * 0.5))
            bag.write('/slashed', 'std_msgs/msg/Float64', 10**9 + k * 10**6,
                      T['std_msgs/msg/Float64'](data=-k * 0.5))
    series = read_series(tmp_path / 'cpp_style', {'x': f'{spelling}:data',
                                                  'y': 'slashed:data'}, 'log')
    assert np.array_equal(series['x'][1], np.arange(200) * 0.5)
    assert np.array_equal(series['y'][1], -np.arange(200) * 0.5)
    with pytest.raises(BagError, match=r"no topic /other .*topics: \['/slashed', 'synthetic'\]"):
        read_series(tmp_path / 'cpp_style', {'x': '/other:data'}, 'log')


@pytest.mark.parametrize(('fields', 'time_source', 'message'), [
    ({'x': '/nope:data'}, 'header',
     r"no topic /nope \(channel x\); topics: \['/bench/measurement'\]"),
    ({'x': '/bench/measurement:torque'}, 'header', r"no field 'torque' in .*fields: \['header'"),
    ({'x': '/bench/measurement:header.frame_id'}, 'header', 'str is not a number'),
    ({'x': '/bench/measurement:header'}, 'bogus', "time_source: 'bogus'"),
])
def test_bad_requests_are_named(tmp_path, fields, time_source, message):
    write_plant_bag(tmp_path / 'run', n=100)
    with pytest.raises(BagError, match=message):
        read_series(tmp_path / 'run', fields, time_source)


def test_bad_bags_are_named(tmp_path):
    with pytest.raises(BagError, match='bag not found'):
        read_series(tmp_path / 'missing', {'x': '/a:data'})
    write_plant_bag(tmp_path / 'run', n=2000)
    (mcap,) = (tmp_path / 'run').glob('*.mcap')
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match=r'broken\.mcap: cannot read'):
        read_series(broken, {'x': '/bench/measurement:output_torque_nm'})
    with BagWriter(tmp_path / 'empty') as bag:
        bag._writer.add_connection('/bench/measurement', 'mrfdct_interfaces/msg/BenchMeasurement',
                                   typestore=TS)
    with pytest.raises(BagError, match='has no messages'):
        read_series(tmp_path / 'empty', {'x': '/bench/measurement:output_torque_nm'})
    with pytest.raises(FileExistsError, match='never overwritten'):
        BagWriter(tmp_path / 'run')


def test_nan_and_non_monotonic_stamps_are_named(tmp_path):
    with BagWriter(tmp_path / 'bad') as bag:
        for k, t in enumerate([0.0, 0.001, 0.002, 0.0015, 0.003]):
            bag.write('/m', 'mrfdct_interfaces/msg/BenchMeasurement', k,
                      measurement(k, t, 1.0, float('nan') if k == 4 else 10.0))
    fields = {'i': '/m:clutch1_current_a'}
    with pytest.raises(BagError, match='timestamps go backwards at message 3'):
        segments_from_bags(tmp_path / 'bad', fields, DT)
    with pytest.raises(BagError, match=r'non-finite value at t = 0\.003000 s \(message 4\)'):
        segments_from_bags(tmp_path / 'bad', {'t': '/m:output_torque_nm'}, DT)
