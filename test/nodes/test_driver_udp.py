"""Driver udp backend against a fake bench controller on 127.0.0.1 (no other address)."""

import socket
import time

import numpy as np
import pytest
from helpers.fake_bench import FakeBench
from helpers.graph import Graph

rclpy = pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents  # noqa: E402

from mrfdct_ros.nodes.common import STREAM_QOS  # noqa: E402


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.fixture
def bench_graph(ros_env, tmp_path, request):
    overrides = getattr(request, 'param', {})  # driver parameters of one test
    bench = FakeBench(tmp_path / 'fake_bench.log')
    g = Graph(ros_env, tmp_path)
    g.driver_port = free_udp_port()
    g.start('driver', 'driver', params_files=['driver.yaml'],
            # The fake bench is a process of its own, but on a loaded machine any process
            # can be descheduled for tens of ms: a 0.3 s silence limit keeps the test honest.
            # This test's command publisher shares its process with the recorders: a 0.3 s
            # command watchdog.
            params={'backend': 'udp', 'bench_port': bench.port, 'diagnostics_period_s': 0.2,
                    'local_port': g.driver_port,
                    'command_rate_hz': 500.0, 'feedback_timeout_s': 0.3,
                    'watchdog_timeout_s': 0.3, **overrides})
    measurements, diagnostics = [], []
    g.measurements = measurements
    g.node.create_subscription(BenchMeasurement, '/bench/measurement', measurements.append,
                               STREAM_QOS)
    g.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    command_pub = g.node.create_publisher(ClutchCurrents, '/bench/current_command', STREAM_QOS)
    # past the driver's start-up wait for a latched e-stop (1 s), the loop is open; a test of
    # that wait (it sets its length) watches it itself
    if 'estop_startup_hold_s' not in overrides:
        assert g.spin_until(
            lambda: diag_values(diagnostics).get('estop_state_known') == 'true', 30), g.logs()
    yield g, bench, measurements, diagnostics, command_pub
    logs = g.logs()
    codes = g.close()
    bench.close()
    assert all(c in (0, -2) for c in codes), f'exit codes {codes}\n{logs}'


def diag_values(diagnostics):
    """The values of the driver's newest status on /diagnostics.

    Only the driver's: a fresh-clone run once had a newest /diagnostics message without the
    driver's udp keys (another publisher on the topic), and the lookup raised KeyError.
    """
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name == 'mrfdct_ros: driver':
                return {kv.key: kv.value for kv in status.values}
    return {}


def command_for(g, pub, value, seconds, until=None):
    """Command value for seconds of wall time, or (until given) until until() holds.

    Returns how many commands it published (about 100 a second, fewer when this process
    is starved).
    """
    assert g.spin_until(lambda: pub.get_subscription_count() > 0, 30), 'driver not matched'
    deadline = time.monotonic() + seconds
    published = 0
    while time.monotonic() < deadline and not (until is not None and until()):
        # a command answers the latest measurement (the driver refuses any other)
        index = g.measurements[-1].sample_index if g.measurements else 0
        pub.publish(ClutchCurrents(sample_index=index, clutch1_current_a=value,
                                   clutch2_current_a=0.0))
        published += 1
        g.spin_until(lambda: False, 0.01)
    return published


def command_until_applied(g, pub, bench, value, seconds):
    """command_for seconds, then on until the bench's newest command datagram carries value.

    A stall of this process longer than the driver's 0.3 s watchdog lets the driver ramp
    the output down meanwhile, as it must (an idle run of the graph tests once ended its
    0.5 s of commanding with the bench at 0.90 of 1.5 A); the tests check what comes next,
    not this process's pace. A command that never reaches the bench still fails after 10 s.
    """
    command_for(g, pub, value, seconds)
    command_for(g, pub, value, 10.0, until=lambda: bench.commands and
                bench.commands[-1].clutch1_current_a == pytest.approx(value, abs=1e-6))


def test_normal_exchange(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    assert g.spin_until(lambda: len(measurements) > 50, 30), g.logs()
    command_until_applied(g, pub, bench, 1.2, 1.0)
    assert bench.commands[-1].clutch1_current_a == pytest.approx(1.2, abs=1e-6)
    # not in the safe state (bit 0); bit 1 (`answers` valid) depends on whether the last
    # datagram answered a feedback or was the timer's resend: a loaded run's answered one
    assert not bench.commands[-1].flags & 1, bench.commands[-1]
    assert measurements[-1].output_torque_nm == pytest.approx(10 + 30 * 1.2, abs=1e-4)
    seqs = [c.sequence for c in bench.commands]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert g.spin_until(lambda: diag_values(diagnostics).get('faults') == 'none', 5)


@pytest.mark.parametrize('bench_graph', [{'estop_startup_hold_s': 5.0}], indirect=True)
def test_until_the_e_stop_state_is_known_the_bench_gets_only_the_safe_state(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph

    def stamp(msg):
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def waiting():
        return [d for d in diagnostics if any(kv.key == 'estop_state_known' and
                                              kv.value == 'false' for kv in d.status[0].values)]
    assert g.spin_until(lambda: waiting(), 30), g.logs()
    snapshots = []  # (wall time, commands the bench had then), while commanding 1 A
    while diag_values(diagnostics).get('estop_state_known') == 'false':
        assert len(snapshots) < 1000, 'the start-up wait did not end'
        snapshots.append((time.time(), len(bench.commands)))
        pub.publish(ClutchCurrents(sample_index=0, clutch1_current_a=1.0))
        g.spin_until(lambda: False, 0.01)
    # the driver said it was waiting at `last_waiting` (its clock is this machine's): what the
    # bench had received before then came from the wait
    last_waiting = stamp(waiting()[-1])
    held = bench.commands[:max(n for t, n in snapshots if t < last_waiting)]
    assert len(held) > 100  # the keep-alive: seconds at one every 5 ms
    assert all(c.flags & 1 and c.clutch1_current_a == 0.0 for c in held), \
        [c for c in held if not c.flags & 1 or c.clutch1_current_a][:3]
    assert all(stamp(m) > last_waiting for m in measurements), \
        'a measurement before the e-stop state was known'
    assert int(diag_values(diagnostics)['held_commands']) > 0
    assert 'no latched emergency_stop within estop_startup_hold_s (5.0 s)' in g.logs()
    # then the loop is open: feedback is published and commands reach the bench
    assert g.spin_until(lambda: len(measurements) > 5, 30), g.logs()
    command_for(g, pub, 1.0, 10.0, until=lambda: bench.commands[-1].clutch1_current_a > 0.99)
    assert not bench.commands[-1].flags & 1


@pytest.mark.parametrize('bench_graph', [{'keepalive_period_s': 0.05}], indirect=True)
def test_a_command_goes_out_when_it_arrives_not_on_the_tick(bench_graph):
    """Event-driven I/O: a command is sent as it arrives, carrying the answered sample.

    Each feedback is published as it comes; the keep-alive only resends (every 50-75 ms).
    """
    g, bench, measurements, diagnostics, pub = bench_graph
    assert g.spin_until(lambda: len(measurements) > 5, 30), g.logs()
    first = len(bench.commands)
    started = time.monotonic()
    # about 100 commands/s, each answering the latest measurement
    published = command_for(g, pub, 0.7, 1.0)
    elapsed = time.monotonic() - started

    def answering():
        return [c for c in bench.commands[first:] if c.flags & 2]
    # Each command goes out as it arrives; the keep-alive alone would send at most 20 per
    # second, and none that answer. Counted against what this process published: starved
    # beside the other test sessions it published 44 in its second (C1I3), and the bound of
    # 50 per second of wall time failed although every command went out.
    g.spin_until(lambda: len(answering()) >= published, 2.0)  # the last ones in flight
    received, sent = bench.commands[first:], answering()
    print(f'[figure] {published} commands published in {elapsed:.2f} s: {len(sent)} sent as '
          f'they arrived, {len(received) - len(sent)} keep-alive resends')
    assert len(sent) >= 0.9 * published and published >= 20, \
        (len(sent), published, len(received), elapsed)
    assert len(received) - len(sent) < 25 * elapsed
    indices = {m.sample_index & 0xFFFF for m in measurements}
    assert {c.answers for c in sent} <= indices
    assert sent[-1].clutch1_current_a == pytest.approx(0.7, abs=1e-6)


# This test is about a lossy link, not silence: it asserts that no fault latches, so a 0.3 s
# stall of any of its three processes on a busy machine must not count as silence (1 s does).
@pytest.mark.parametrize('bench_graph', [{'feedback_timeout_s': 1.0, 'watchdog_timeout_s': 1.0}],
                         indirect=True)
def test_lost_and_reordered_datagrams(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    bench.mode = 'lossy_reordered'
    command_until_applied(g, pub, bench, 0.8, 1.5)
    # checked while commanding: the wait for the diagnostics below sends no commands
    assert bench.commands[-1].clutch1_current_a == pytest.approx(0.8, abs=1e-6)
    indices = [m.sample_index for m in measurements]
    assert indices == sorted(set(indices)), 'old datagrams must be dropped'
    assert g.spin_until(lambda: int(diag_values(diagnostics).get('udp_lost', 0)) > 10
                        and int(diag_values(diagnostics).get('udp_reordered', 0)) > 10, 5)
    assert diag_values(diagnostics)['faults'] == 'none'


def test_corrupt_checksums_are_dropped_and_end_in_a_feedback_fault(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    assert g.spin_until(lambda: len(measurements) > 20, 30), g.logs()
    bench.mode = 'corrupt'
    command_for(g, pub, 1.0, 0.5)  # replies sent before the switch may still be queued
    count = len(measurements)
    command_for(g, pub, 1.0, 1.0)
    assert len(measurements) == count  # nothing corrupt got through
    assert g.spin_until(lambda: int(diag_values(diagnostics).get('udp_bad', 0)) > 50, 5)
    # corrupt feedback is no feedback: the stale-feedback fault drives zero
    assert 'feedback' in diag_values(diagnostics)['faults']
    assert bench.commands[-1].clutch1_current_a == 0.0
    assert bench.commands[-1].flags & 1  # flags bit 0: the driver holds its safe state


def test_silent_controller_faults_and_commands_go_to_zero(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    command_until_applied(g, pub, bench, 1.5, 0.5)
    assert bench.commands[-1].clutch1_current_a == pytest.approx(1.5, abs=1e-6)
    bench.mode = 'silent'
    command_for(g, pub, 1.5, 1.0)
    assert bench.commands[-1].clutch1_current_a == 0.0
    assert g.spin_until(
        lambda: diagnostics and diagnostics[-1].status[0].level == DiagnosticStatus.ERROR, 5)
    assert 'no feedback for' in diagnostics[-1].status[0].message
    assert 'fault latched' in g.logs()


def test_a_stall_of_the_driver_itself_is_not_a_bench_fault(bench_graph):
    """SIGSTOP the driver for 0.5 s (its feedback limit is 0.3 s): the bench did not go silent.

    Such stalls happen: a DDS write blocks, with the interpreter lock held, while a new reader
    of the topic matches (0.16-0.33 s measured here). A latched feedback fault would stop the
    bench each time someone starts `ros2 topic echo`.
    """
    import os
    import signal

    g, bench, measurements, diagnostics, pub = bench_graph
    command_for(g, pub, 1.0, 0.5)
    driver = g.procs[0]
    os.kill(driver.pid, signal.SIGSTOP)
    try:
        command_for(g, pub, 1.0, 0.5)
    finally:
        os.kill(driver.pid, signal.SIGCONT)
    resumed_at = len(bench.commands)
    command_for(g, pub, 1.0, 0.5)
    assert g.spin_until(lambda: float(diag_values(diagnostics).get('longest_stall_s', 0)) > 0,
                        5), g.logs()
    values = diag_values(diagnostics)
    stamps = [c.stamp_ns for c in bench.commands]
    gap_s = max(b - a for a, b in zip(stamps, stamps[1:], strict=False)) / 1e9
    print(f'[figure] driver SIGSTOP 0.5 s: stall reported {values["longest_stall_s"]} s, '
          f'largest command gap {gap_s:.3f} s, faults {values["faults"]}')
    assert values['faults'] == 'none', g.logs()
    assert int(values['stalls']) >= 1 and float(values['longest_stall_s']) >= 0.45
    assert 'driver stalled for' in g.logs()
    # After the stall the driver relays the 1.0 A again, for at least 0.25 s of its own
    # datagram stamps (the test commands 0.5 s, and the 0.3 s watchdog holds the last one):
    # told 0 A instead, it sent 1.0 A for 0.015 s (48 datagrams), the commands queued in the stop.
    # Not the last datagram: in a fresh-clone run the test process took over 0.3 s to see the
    # diagnostics after its last command, and the driver's watchdog had rightly ramped the
    # coil to zero by then.
    relayed = [c for c in bench.commands[resumed_at:]
               if c.clutch1_current_a == pytest.approx(1.0, abs=1e-6)]
    relayed_s = (relayed[-1].stamp_ns - relayed[0].stamp_ns) / 1e9 if relayed else 0.0
    assert relayed_s >= 0.25, (relayed_s, len(relayed), len(bench.commands) - resumed_at)


def test_a_stray_far_ahead_sequence_number_is_resynchronised(bench_graph):
    g, bench, measurements, diagnostics, pub = bench_graph
    command_for(g, pub, 1.0, 0.5)
    bench.mode = 'jump'  # one datagram 2^31 - 1 ahead: every later one looks old
    count = len(measurements)
    # the documented rule: 20 consecutive refused datagrams in sequence resynchronise (on a
    # loaded machine a second of wall time carried only 34 exchanges: wait for the count)
    command_for(g, pub, 1.0, 30.0, until=lambda: len(measurements) > count + 100)
    assert len(measurements) > count + 100, 'feedback did not come back without a reset'
    assert g.spin_until(lambda: diag_values(diagnostics).get('udp_resyncs') == '1',
                        5), str(diag_values(diagnostics))
    assert 'resynchronised' in g.logs()


def test_the_bench_status_field_reaches_the_diagnostics(bench_graph):
    from diagnostic_msgs.msg import DiagnosticStatus

    g, bench, measurements, diagnostics, pub = bench_graph
    bench.mode = 'status'
    command_for(g, pub, 0.5, 0.5)
    assert g.spin_until(lambda: diagnostics and
                        diagnostics[-1].status[0].level == DiagnosticStatus.WARN, 5), g.logs()
    assert diagnostics[-1].status[0].message == 'bench controller reports status 0x00000005'
    assert diag_values(diagnostics)['bench_status'] == '0x00000005'


# Paced at FLOOD_RATE (3x the driver's read bound of 16 000/s), not as fast as one process can
# send: flat out, the sender was one more CPU hog, and under two CPU burners the OS then left
# the driver unscheduled for 75 ms, whatever it did with the datagrams.
# The flooder stops after 4x its nominal time (8 s): starved beside the other test sessions,
# one sent 93259 datagrams in the 2x it had before, and the test needs the whole flood.
FLOOD_COUNT, FLOOD_RATE = 100_000, 50_000
FLOOD = """
import socket, sys, time
target, count, rate = ('127.0.0.1', int(sys.argv[1])), int(sys.argv[2]), float(sys.argv[3])
sent, started = 0, time.monotonic()
with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as flood:
    while sent < count and time.monotonic() - started < 4.0 * count / rate:
        due = min(count, int((time.monotonic() - started) * rate) + 100)
        while sent < due:
            try:
                flood.sendto(b'garbage datagram', target)
            except OSError:
                pass
            sent += 1
        time.sleep(0.001)
print(sent, time.monotonic() - started)
"""


# The bench controller zeroes its coils after 50 ms without a command, a real-time bound: the
# driver runs as the README's real-time set-up says, with realtime_priority (where the OS
# refuses it, the driver warns and runs on the normal scheduler). Measured with this test
# beside bench_lockstep.py --idle-readers 2 (another domain) and two CPU burners: on the
# normal scheduler the command stream paused more than 50 ms in 6 of 10 runs (up to 652 ms),
# the receive thread runnable but waiting in the run queue all that time
# (/proc/thread-self/schedstat); with SCHED_FIFO 10 the longest pause of 5 runs was 8.8 ms.
# The loaded fresh-clone run PL1 paused 60 ms on the normal scheduler.
FLOOD_PRIORITY = 10


@pytest.mark.parametrize('bench_graph', [{'realtime_priority': FLOOD_PRIORITY}], indirect=True)
def test_a_flood_of_bad_datagrams_does_not_starve_the_commands(bench_graph):
    """100 000 bad datagrams at 50 000/s, to 127.0.0.1 only."""
    import subprocess
    import sys

    g, bench, measurements, diagnostics, pub = bench_graph
    command_for(g, pub, 0.5, 0.5)
    assert g.spin_until(lambda: 'udp_bad' in diag_values(diagnostics), 5)
    bad_before = int(diag_values(diagnostics)['udp_bad'])
    first = len(bench.commands)
    started = time.monotonic()
    flood_from_ns = time.monotonic_ns()  # the driver stamps its datagrams on this clock
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, str(g.driver_port), str(FLOOD_COUNT),
                              str(FLOOD_RATE)],
                             stdout=subprocess.PIPE, text=True)
    while flood.poll() is None:
        command_for(g, pub, 0.5, 0.05)
    flood_to_ns = time.monotonic_ns()
    sent, flooded_s = flood.stdout.read().split()
    flood.stdout.close()
    command_for(g, pub, 0.5, 0.3)
    report = len(diagnostics)
    assert g.spin_until(lambda: len(diagnostics) > report, 5)  # a report from after the flood
    read = int(diag_values(diagnostics)['udp_bad']) - bad_before
    elapsed_s = time.monotonic() - started
    stamps = [c.stamp_ns for c in bench.commands[first:]]
    gaps_ms = np.diff(stamps) / 1e6
    gap_ms = float(gaps_ms.max())
    # where the longest pauses fell, from the flood's start (it ended at flood_s): 2 of 15
    # fresh-clone runs before cf26d5b paused 65 ms (idle) and 106 ms (two burners) once, which
    # CPU load alone (up to four burners and the unit tests) did not reproduce in 22 runs
    # (8-24 ms)
    flood_s = (flood_to_ns - flood_from_ns) / 1e9
    longest = [(round(float(gaps_ms[k]), 1), round((stamps[k] - flood_from_ns) / 1e9, 3))
               for k in np.argsort(gaps_ms)[-5:][::-1]]
    fifo = 'not permitted' not in g.logs()
    print(f'[figure] udp flood: {sent} bad datagrams in {float(flooded_s):.2f} s, the driver '
          f'read {read} in {elapsed_s:.2f} s, largest gap between command datagrams '
          f'{gap_ms:.1f} ms (keep-alive: 7.5 ms; driver threads '
          f"{f'SCHED_FIFO {FLOOD_PRIORITY}' if fifo else 'on the normal scheduler'})")
    if fifo:  # both loop threads: the receive thread and the executor's
        assert g.logs().count(f'thread: SCHED_FIFO priority {FLOOD_PRIORITY}') == 2, g.logs()
    assert int(sent) == FLOOD_COUNT
    assert read > 1000
    # The bound itself: at most 32 datagrams per 2 ms period (16 000/s), and one period's
    # worth at once. Unbounded, the driver read all 100 000 of this flood (and 61 000-75 000
    # of 150 000 sent flat out at 180 000/s or more); bounded per batch only, a thread running
    # late on a loaded machine read 55 517 of those.
    assert read <= 32 * 500 * elapsed_s + 32
    # The bench controller zeroes its coils after 50 ms without a command: the stream must
    # never pause that long (7.5-10 ms measured, bounded or not, since the commands go out
    # from another thread).
    assert gap_ms < 50.0, f'longest pauses (ms, s from the flood start): {longest}; flood ' \
        f'{flood_s:.2f} s; driver diagnostics {diag_values(diagnostics)}'
