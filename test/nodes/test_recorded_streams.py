"""The recorded 1 kHz streams' QoS over real DDS: a stalled recorder loses nothing."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip('rclpy')

# A publisher of the recorded streams' QoS at 1 kHz of wall time, and a capture's reader
# (the identifier's CAPTURE_QOS), each in a process of its own as on the bench.
WRITER = textwrap.dedent("""
    import sys, time, rclpy
    from mrfdct_interfaces.msg import BenchMeasurement
    from mrfdct_ros.nodes.common import RECORDED_STREAM_QOS, stamp_from_seconds
    rclpy.init()
    node = rclpy.create_node('recorded_stream_writer')
    pub = node.create_publisher(BenchMeasurement, '/stall/measurement', RECORDED_STREAM_QOS)
    count = int(sys.argv[1])
    while pub.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    print('matched', flush=True)
    sys.stdin.readline()
    start = time.monotonic()
    for k in range(count):
        msg = BenchMeasurement(sample_index=k)
        msg.header.stamp = stamp_from_seconds(time.time())  # when it was sent, wall clock
        pub.publish(msg)
        time.sleep(max(0.0, start + (k + 1) * 0.001 - time.monotonic()))
    print('sent', flush=True)
    sys.stdin.readline()  # stays up (its history with it) until the test is done
""")
READER = textwrap.dedent("""
    import struct, sys, time, rclpy
    from mrfdct_interfaces.msg import BenchMeasurement
    from mrfdct_ros.bags.cdr_layout import header_sample_index
    from mrfdct_ros.nodes.dmdc_identifier import CAPTURE_QOS
    rclpy.init()
    node = rclpy.create_node('recorded_stream_reader')
    seen, behind_s = set(), [0.0]

    def record(raw):  # as the identifier's capture: raw CDR, the index read off it
        seen.add(header_sample_index(raw))
        sec, nanosec = struct.unpack_from('<iI', raw, 4)
        behind_s[0] = max(behind_s[0], time.time() - sec - nanosec * 1e-9)

    node.create_subscription(BenchMeasurement, '/stall/measurement', record, CAPTURE_QOS,
                             raw=True)
    count, deadline = int(sys.argv[1]), time.monotonic() + float(sys.argv[2])
    while len(seen) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(len(seen), f'{behind_s[0]:.3f}', flush=True)
""")


def test_a_recorder_stalled_for_half_a_second_gets_every_sample(ros_env):
    """The publishers keep a second (RECORDED_STREAM_QOS, depth 1000).

    The reader takes raw CDR, as the identifier's capture does, and catches up faster for it.
    (The deserialising reader it replaced lost one sample once, beside the whole suite and two
    CPU burners; whether for its cost was not shown.) It prints how far behind it fell: the
    slack is the history plus the shared-memory port queue. With a history of 300 this reader
    received 2999 of the 3000 (mutation run, idle, raw reader). A 2 s stall
    lost 1018 of 5000 with the depth of 1000 (a demo capture beside two CPU burners lost 33
    samples in one fresh-clone run); five seconds of history went wrong elsewhere (common.py).
    """
    count, stall_s = 3000, 0.6
    writer = subprocess.Popen([sys.executable, '-c', WRITER, str(count)], env=ros_env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    reader = subprocess.Popen([sys.executable, '-c', READER, str(count), '30'], env=ros_env,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == 'matched'
        time.sleep(0.5)  # the reader's side of the match
        writer.stdin.write('go\n')
        writer.stdin.flush()
        time.sleep(1.0)
        reader.send_signal(signal.SIGSTOP)
        time.sleep(stall_s)
        reader.send_signal(signal.SIGCONT)
        assert writer.stdout.readline().strip() == 'sent'
        received, behind_s = reader.communicate(timeout=90)[0].split()
        received = int(received)
        print(f'[figure] a recorder stalled {stall_s} s behind a 1 kHz stream received '
              f'{received} of {count} samples, at most {behind_s} s after they were sent')
        assert received == count
    finally:
        reader.send_signal(signal.SIGCONT)
        for proc in (reader, writer):
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
