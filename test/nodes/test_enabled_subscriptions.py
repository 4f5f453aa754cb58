"""A disabled torque controller or excitation node takes no measurements (#14, #16)."""

import pytest
from helpers.graph import Graph

rclpy = pytest.importorskip('rclpy')
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents, TorqueReference  # noqa: E402
from mrfdct_interfaces.srv import StartScenario  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from mrfdct_ros.nodes.common import (  # noqa: E402
    RECORDED_STREAM_QOS,
    STREAM_QOS,
    stamp_from_seconds,
)


def _measurement(index):
    msg = BenchMeasurement(sample_index=index, output_torque_nm=5.0)
    msg.header.stamp = stamp_from_seconds(index * 0.001)
    return msg


def _set_enabled(g, node, enabled):
    client = g.node.create_client(SetParameters, f'/bench/{node}/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(name='enabled', value=ParameterValue(
        type=ParameterType.PARAMETER_BOOL, bool_value=enabled))])
    assert g.call(client, request).results[0].successful


def test_a_disabled_node_is_no_reader_of_the_measurements(ros_env, tmp_path):
    """Each reader in another process costs the 1 kHz publisher a write per sample.

    The publisher here is the test's own, in the driver's place: its matched readers are the
    figure. A node enabled again takes a program start only from a sample it has seen since;
    the controller, enabled, knows the step before its newest reference as answered, so a
    lockstep step offered again is not controlled twice (runs repeat to the bit).
    """
    g = Graph(ros_env, tmp_path)
    try:
        g.start('torque_controller', 'torque_controller', params_files=['controller.yaml'],
                params={'enabled': False})
        g.start('excitation', 'excitation', params={'enabled': False})
        measurements = g.node.create_publisher(BenchMeasurement, '/bench/measurement',
                                               RECORDED_STREAM_QOS)
        commands = []
        g.node.create_subscription(ClutchCurrents, '/bench/current_command',
                                   lambda msg: commands.append(msg.sample_index), STREAM_QOS)
        readers = measurements.get_subscription_count
        # as the scheduler: the reference of step 701 is sent when step 700 is measured
        references = g.node.create_publisher(TorqueReference, '/bench/torque_reference',
                                             RECORDED_STREAM_QOS)
        assert g.spin_until(lambda: references.get_subscription_count() == 1, 30), g.logs()
        reference = TorqueReference(sample_index=701, gear=1, torque_nm=10.0)
        reference.header.stamp = stamp_from_seconds(0.701)
        references.publish(reference)

        def readers_become(count):
            assert g.spin_until(lambda: readers() == count, 30), \
                f'{readers()} readers of /bench/measurement, not {count}\n{g.logs()}'

        _set_enabled(g, 'torque_controller', True)
        _set_enabled(g, 'excitation', True)
        readers_become(2)
        measurements.publish(_measurement(300))
        assert g.spin_until(lambda: 300 in commands, 30), g.logs()
        _set_enabled(g, 'torque_controller', False)
        readers_become(1)
        _set_enabled(g, 'excitation', False)
        readers_become(0)

        _set_enabled(g, 'excitation', True)
        readers_become(1)
        start = g.node.create_client(StartScenario, '/bench/excitation/start_program')
        refused = g.call(start, StartScenario.Request(scenario='gear1_excitation'))
        assert not refused.accepted and 'no measurements yet' in refused.message, refused
        measurements.publish(_measurement(500))
        assert g.spin_until(lambda: 500 in commands, 30), g.logs()  # idle: zero currents
        started = g.call(start, StartScenario.Request(scenario='gear1_excitation'))
        assert started.accepted and started.start_sample_index == 501, started
        _set_enabled(g, 'excitation', False)
        readers_become(0)

        _set_enabled(g, 'torque_controller', True)
        readers_become(1)
        # step 700 offered again (the controller reads with history 1: one at a time)
        measurements.publish(_measurement(700))
        assert not g.spin_until(lambda: 700 in commands, 1.0), commands
        measurements.publish(_measurement(701))
        assert g.spin_until(lambda: 701 in commands, 30), g.logs()
    finally:
        g.close()
