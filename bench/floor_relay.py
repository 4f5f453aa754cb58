"""The floors of the bench path, paced and timed by bench/standin.py as the bench path is.

* `udp`: one process answers each feedback datagram with a command datagram at once: what
  the operating system and a Python process cost on the stand-in's clock.
* `edge` and `echo`, two processes: `edge` takes each feedback datagram in a receive thread and
  publishes it as a BenchMeasurement; `echo` answers it with a ClutchCurrents; `edge` sends the
  command datagram from its subscription callback. Two DDS hops between two processes with
  the bench path's messages and QoS, in events executors as the nodes use, and nothing else:
  the bare rclpy ping-pong, paced at the loop's rate and measured as the loop is.

The bench path's goals compare with these rows of the same run (bench_realtime.py).

python bench/floor_relay.py udp|edge --port P      (prints "ready" once it answers)
python bench/floor_relay.py echo
"""

from __future__ import annotations

import argparse
import select
import socket
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mrfdct_ros.driver.udp_protocol import (  # noqa: E402
    FLAG_ANSWERS,
    Command,
    ProtocolError,
    decode_feedback,
    encode_command,
)

MEASUREMENT_TOPIC = '/floor/measurement'
COMMAND_TOPIC = '/floor/command'


def _answer(sequence: int, stamp_ns: int) -> bytes:
    return encode_command(Command(sequence=sequence, stamp_ns=stamp_ns, clutch1_current_a=0.0,
                                  clutch2_current_a=0.0, flags=FLAG_ANSWERS,
                                  answers=sequence & 0xFFFF))


def _bind(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', port))
    return sock


def udp_floor(port: int) -> None:
    """Answer every feedback datagram on port at once, until killed."""
    sock = _bind(port)
    print('ready', flush=True)
    while True:
        data, peer = sock.recvfrom(256)
        try:
            feedback = decode_feedback(data)
        except ProtocolError:
            continue
        sock.sendto(_answer(feedback.sequence, time.monotonic_ns()), peer)


def _ros(node_name: str):
    import rclpy
    from rclpy.experimental import EventsExecutor

    from mrfdct_ros.nodes.common import use_fastdds_profiles

    use_fastdds_profiles()  # the nodes' Fast DDS settings
    rclpy.init()
    node = rclpy.create_node(node_name)
    executor = EventsExecutor()
    executor.add_node(node)
    return rclpy, node, executor


def edge(port: int) -> None:
    """Feedback datagram -> BenchMeasurement; ClutchCurrents -> command datagram."""
    from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents

    from mrfdct_ros.nodes.common import RECORDED_STREAM_QOS, STREAM_QOS

    rclpy, node, executor = _ros('floor_edge')
    sock = _bind(port)
    peer = []  # the stand-in's address, from its first datagram
    pub = node.create_publisher(BenchMeasurement, MEASUREMENT_TOPIC, RECORDED_STREAM_QOS)

    def on_command(msg: ClutchCurrents) -> None:
        if peer:
            sock.sendto(_answer(msg.sample_index, time.monotonic_ns()), peer[0])

    node.create_subscription(ClutchCurrents, COMMAND_TOPIC, on_command, STREAM_QOS)

    def receive() -> None:  # the driver's receive thread, without its supervisor
        while True:
            select.select([sock], [], [])
            data, address = sock.recvfrom(256)
            try:
                feedback = decode_feedback(data)
            except ProtocolError:
                continue
            if not peer:
                peer.append(address)
            msg = BenchMeasurement(sample_index=feedback.sequence,
                                   clutch1_current_a=feedback.clutch1_current_a,
                                   clutch2_current_a=feedback.clutch2_current_a,
                                   output_torque_nm=feedback.output_torque_nm,
                                   input_speed_rad_s=feedback.input_speed_rad_s,
                                   output_speed_rad_s=feedback.output_speed_rad_s,
                                   status=feedback.status)
            msg.header.frame_id = 'bench'
            pub.publish(msg)

    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() == 0 or node.count_publishers(COMMAND_TOPIC) == 0:
        if time.monotonic() > deadline:
            raise SystemExit('floor_relay edge: no echo on the graph after 60 s')
        executor.spin_once(timeout_sec=0.05)
    threading.Thread(target=receive, daemon=True).start()
    print('ready', flush=True)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def echo() -> None:
    """BenchMeasurement -> ClutchCurrents with its sample index, as the controller answers."""
    from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents

    from mrfdct_ros.nodes.common import NEWEST_QOS, RECORDED_STREAM_QOS

    rclpy, node, executor = _ros('floor_echo')
    pub = node.create_publisher(ClutchCurrents, COMMAND_TOPIC, RECORDED_STREAM_QOS)

    def on_measurement(msg: BenchMeasurement) -> None:
        command = ClutchCurrents(sample_index=msg.sample_index)
        command.header.frame_id = 'bench'
        pub.publish(command)

    node.create_subscription(BenchMeasurement, MEASUREMENT_TOPIC, on_measurement, NEWEST_QOS)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('role', choices=('udp', 'edge', 'echo'))
    parser.add_argument('--port', type=int, help='udp, edge: the port the stand-in sends to')
    args = parser.parse_args(argv)
    if args.role != 'echo' and not args.port:
        parser.error(f'{args.role} needs --port')
    {'udp': lambda: udp_floor(args.port), 'edge': lambda: edge(args.port),
     'echo': echo}[args.role]()


if __name__ == '__main__':
    main()
