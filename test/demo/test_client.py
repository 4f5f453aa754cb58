"""The demo client's service path: a call waits until the server has matched its client."""

import time

import pytest
from helpers.graph import Graph

rclpy = pytest.importorskip('rclpy')
from std_srvs.srv import Trigger  # noqa: E402

from mrfdct_ros.demo.client import wait_until_server_matched  # noqa: E402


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
