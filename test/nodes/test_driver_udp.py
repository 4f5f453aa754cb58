"""Driver udp backend against a fake bench controller on 127.0.0.1 (no other address)."""

import time

import pytest
from helpers.fake_bench import FakeBench
from helpers.graph import Graph

rclpy = pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents  # noqa: E402

from mrfdct_ros.nodes.common import STREAM_QOS  # noqa: E402


@pytest.fixture
def bench_graph(ros_env, tmp_path):
    bench = FakeBench(tmp_path / 'fake_bench.log')
    g = Graph(ros_env, tmp_path)
    g.start('driver', 'driver', params_files=['driver.yaml'],
            # The fake bench is a process of its own, but on a loaded machine any process
            # can be descheduled for tens of ms: a 0.3 s silence limit keeps the test honest.
            # This test's command publisher shares its process with the recorders: a 0.3 s
            # command watchdog.
            params={'backend': 'udp', 'bench_port': bench.port, 'diagnostics_period_s': 0.2,
                    'command_rate_hz': 500.0, 'feedback_timeout_s': 0.3,
                    'watchdog_timeout_s': 0.3})
    measurements, diagnostics = [], []
    g.node.create_subscription(BenchMeasurement, '/bench/measurement', measurements.append,
                               STREAM_QOS)
    diag_sub = g.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append,
                                          10)
    command_pub = g.node.create_publisher(ClutchCurrents, '/bench/current_command', STREAM_QOS)
    assert g.spin_until(lambda: diag_sub.get_publisher_count() > 0, 30), g.logs()
    yield g, bench, measurements, diagnostics, command_pub
    logs = g.logs()
    codes = g.close()
    bench.close()
    assert all(c in (0, -2) for c in codes), f'exit codes {codes}\n{logs}'


def diag_values(diagnostics):
    return {kv.key: kv.value for kv in diagnostics[-1].status[0].values}


def command_for(g, pub, value, seconds):
    assert g.spin_until(lambda: pub.get_subscription_count() > 0, 30), 'driver not matched'
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        pub.publish(ClutchCurrents(clutch1_current_a=value, clutch2_current_a=0.0))
        g.spin_until(lambda: False, 0.01)


def test_normal_exchange(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    assert g.spin_until(lambda: len(measurements) > 50, 30), g.logs()
    command_for(g, pub, 1.2, 1.0)
    assert bench.commands[-1].clutch1_current_a == pytest.approx(1.2, abs=1e-6)
    assert bench.commands[-1].flags == 0
    assert measurements[-1].output_torque_nm == pytest.approx(10 + 30 * 1.2, abs=1e-4)
    seqs = [c.sequence for c in bench.commands]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert g.spin_until(lambda: diagnostics and diag_values(diagnostics)['faults'] == 'none', 5)


def test_lost_and_reordered_datagrams(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    bench.mode = 'lossy_reordered'
    command_for(g, pub, 0.8, 1.5)
    indices = [m.sample_index for m in measurements]
    assert indices == sorted(set(indices)), 'old datagrams must be dropped'
    assert g.spin_until(lambda: diagnostics and int(diag_values(diagnostics)['udp_lost']) > 10
                        and int(diag_values(diagnostics)['udp_reordered']) > 10, 5)
    assert diag_values(diagnostics)['faults'] == 'none'
    assert bench.commands[-1].clutch1_current_a == pytest.approx(0.8, abs=1e-6)


def test_corrupt_checksums_are_dropped_and_end_in_a_feedback_fault(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    assert g.spin_until(lambda: len(measurements) > 20, 30), g.logs()
    bench.mode = 'corrupt'
    command_for(g, pub, 1.0, 0.5)  # replies sent before the switch may still be queued
    count = len(measurements)
    command_for(g, pub, 1.0, 1.0)
    assert len(measurements) == count  # nothing corrupt got through
    assert g.spin_until(lambda: diagnostics and int(diag_values(diagnostics)['udp_bad']) > 50, 5)
    # corrupt feedback is no feedback: the stale-feedback fault drives zero
    assert 'feedback' in diag_values(diagnostics)['faults']
    assert bench.commands[-1].clutch1_current_a == 0.0
    assert bench.commands[-1].flags & 1  # flags bit 0: the driver holds its safe state


def test_silent_controller_faults_and_commands_go_to_zero(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    command_for(g, pub, 1.5, 0.5)
    assert bench.commands[-1].clutch1_current_a == pytest.approx(1.5, abs=1e-6)
    bench.mode = 'silent'
    command_for(g, pub, 1.5, 1.0)
    assert bench.commands[-1].clutch1_current_a == 0.0
    assert g.spin_until(
        lambda: diagnostics and diagnostics[-1].status[0].level == DiagnosticStatus.ERROR, 5)
    assert 'no feedback for' in diagnostics[-1].status[0].message
    assert 'fault latched' in g.logs()
