"""A stand-in for the bench controller (the paper's myRIO) on 127.0.0.1, for bench_realtime.

It speaks docs/udp_protocol.md (the codec of test/helpers/fake_bench.py, written from the
document, not the driver's). On its own clock it samples the simulated bench (BenchPlant) with
the latest commanded currents and sends one feedback datagram per period, as the real bench
controller does. It records for every sample the send time and the arrival of the first
command that answers it (flags bit 1, `answers`), and at the end writes them to a .npz file.

python bench/standin.py --driver-port P --rate-hz 1000 --seconds 20 --out F.npz
It prints its own port on the first line of stdout, then starts its clock when a line comes
on stdin.
"""

from __future__ import annotations

import argparse
import dataclasses
import select
import socket
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))

from helpers.fake_bench import feedback_datagram, parse_command  # noqa: E402

from mrfdct_ros.plant import BenchPlant, PlantParams  # noqa: E402

ANSWERS_FLAG = 2


def serve(driver_port: int, rate_hz: float, seconds: float, out: Path) -> None:
    """Run the bench loop for `seconds` and write the per-sample record to out."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sock.setblocking(False)
    print(sock.getsockname()[1], flush=True)
    driver = ('127.0.0.1', driver_port)
    plant = BenchPlant(dataclasses.replace(PlantParams(), sample_time_s=1.0 / rate_hz), seed=3)
    period_ns = int(round(1e9 / rate_hz))
    samples = int(round(seconds * rate_hz))
    sent_ns = np.zeros(samples, dtype=np.int64)
    answered_ns = np.full(samples, -1, dtype=np.int64)
    late_ns = np.zeros(samples, dtype=np.int64)  # this process's own lateness per send
    command = np.zeros(2)
    datagrams = keepalives = 0
    speed = plant.params.slip_speed_rad_s
    sys.stdin.readline()
    next_ns = time.monotonic_ns()
    for k in range(samples):
        now = time.monotonic_ns()
        late_ns[k] = now - next_ns
        currents, torque, _ = plant.step(command)
        stamp = time.monotonic_ns()
        sock.sendto(feedback_datagram(k + 1, stamp, float(currents[0]), float(currents[1]),
                                      torque, speed, 0.0), driver)
        sent_ns[k] = stamp
        next_ns += period_ns
        while (wait := next_ns - time.monotonic_ns()) > 0:
            if not select.select([sock], [], [], wait * 1e-9)[0]:
                break
            while True:
                try:
                    data = sock.recv(256)
                except (BlockingIOError, ConnectionRefusedError):
                    break
                received = time.monotonic_ns()
                parsed = parse_command(data)
                if parsed is None:
                    continue
                datagrams += 1
                command = np.array([parsed.clutch1_current_a, parsed.clutch2_current_a])
                if not parsed.flags & ANSWERS_FLAG:
                    keepalives += 1
                    continue
                # the newest sequence with these low 16 bits, at or before the latest sent
                sequence = (k + 1) - (((k + 1) - parsed.answers) & 0xFFFF)
                if 1 <= sequence <= k + 1 and answered_ns[sequence - 1] < 0:
                    answered_ns[sequence - 1] = received
    np.savez(out, sent_ns=sent_ns, answered_ns=answered_ns, late_ns=late_ns,
             period_ns=period_ns, datagrams=datagrams, keepalives=keepalives)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--driver-port', type=int, required=True)
    parser.add_argument('--rate-hz', type=float, default=1000.0)
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--out', type=Path, required=True)
    args = parser.parse_args(argv)
    serve(args.driver_port, args.rate_hz, args.seconds, args.out)


if __name__ == '__main__':
    main()
