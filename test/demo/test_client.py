"""The demo client's service path: a call waits until the server has matched its client."""

import time

import pytest
from helpers.graph import Graph

rclpy = pytest.importorskip('rclpy')
from mrfdct_interfaces.msg import BenchMeasurement, TorqueReference  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from mrfdct_ros.demo.client import (  # noqa: E402
    measurement_fields,
    reference_fields,
    wait_until_server_matched,
)


@pytest.mark.parametrize('frame_id', ['x' * n for n in range(9)])  # every alignment after it
def test_the_recorded_fields_are_read_from_the_encoding_rclpy_makes(frame_id):
    measurement = BenchMeasurement(sample_index=2**40 + 7, clutch1_current_a=1.25,
                                   clutch2_current_a=-0.5, output_torque_nm=61.75,
                                   input_speed_rad_s=300.0, output_speed_rad_s=0.125,
                                   status=BenchMeasurement.STATUS_TIE_UP)
    measurement.header.frame_id = frame_id
    measurement.header.stamp.sec, measurement.header.stamp.nanosec = 12, 345
    assert measurement_fields(serialize_message(measurement)) == (2**40 + 7, 1.25, -0.5, 61.75, 4)
    reference = TorqueReference(sample_index=98765, gear=2, derivatives_valid=True,
                                torque_nm=-42.5, torque_rate_nm_s=1e3, clutch2_torque_nm=7.0)
    reference.header.frame_id = frame_id
    assert reference_fields(serialize_message(reference)) == (98765, -42.5, 2)


def test_the_server_of_a_service_is_found_and_has_matched_the_client(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    server = rclpy.create_node('server', namespace='/bench', context=g.context)
    g.executor.add_node(server)
    try:
        calls = []
        server.create_service(Trigger, '/bench/start_thing',
                              lambda request, response: calls.append(1) or response)
        client = g.node.create_client(Trigger, '/bench/start_thing')
        assert g.spin_until(client.service_is_ready, 30)
        assert wait_until_server_matched(g.node, '/bench/start_thing', g.spin_until, 30)
        # the probe went to the node that serves the service, not to the service itself
        assert not calls
        future = client.call_async(Trigger.Request())
        assert g.spin_until(future.done, 30) and calls == [1]
        # nobody serves it: False once the time is up, not an endless wait
        started = time.monotonic()
        assert not wait_until_server_matched(g.node, '/bench/nobody', g.spin_until, 1.0)
        assert time.monotonic() - started < 5
    finally:
        g.executor.remove_node(server)
        server.destroy_node()
        g.close()
