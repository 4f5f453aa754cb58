"""A fake bench controller in its own process on 127.0.0.1, speaking docs/udp_protocol.md.

It answers each command datagram with a feedback datagram and forwards every datagram it
received to the test's tap port, so the test sees what reached the bench. It runs in its own
process so that a stall of the test process (its GIL, a loaded machine) cannot delay its
replies, and it encodes and decodes with its own code written from the document, not with the
driver's codec under test.

Run: python fake_bench.py TAP_PORT. It prints its command port and its control port, one per
line. A control datagram b'mode NAME' switches behaviour (one of MODES) and is acknowledged
with b'ok NAME'.
"""

from __future__ import annotations

import select
import socket
import struct
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

__all__ = ['FakeBench', 'ReceivedCommand', 'crc32_ieee', 'feedback_datagram', 'parse_command']

MODES = ('normal', 'silent', 'lossy_reordered', 'corrupt', 'jump', 'status')
# jump: one reply 2^31 - 1 ahead of the previous one, then the normal count again
# status: replies carry status 0x5 (a bench controller reporting a problem)


def crc32_ieee(data: bytes) -> int:
    """CRC-32, IEEE 802.3 polynomial (reflected 0xEDB88320), init and final xor 0xFFFFFFFF."""
    return zlib.crc32(data) & 0xFFFFFFFF


@dataclass(frozen=True)
class ReceivedCommand:
    """A command datagram as the bench controller reads it (docs/udp_protocol.md)."""

    sequence: int
    stamp_ns: int
    clutch1_current_a: float
    clutch2_current_a: float
    flags: int
    answers: int = 0  # with flags bit 1: low 16 bits of the feedback sequence answered


def parse_command(data: bytes) -> ReceivedCommand | None:
    """The command at the document's offsets, or None when it is not a valid one."""
    if len(data) != 32 or data[0:4] != b'MRFC' or data[4] != 1:
        return None
    if int.from_bytes(data[28:32], 'little') != crc32_ieee(data[0:28]):
        return None
    return ReceivedCommand(
        sequence=int.from_bytes(data[8:12], 'little'),
        stamp_ns=int.from_bytes(data[12:20], 'little'),
        clutch1_current_a=struct.unpack('<f', data[20:24])[0],
        clutch2_current_a=struct.unpack('<f', data[24:28])[0],
        flags=data[5], answers=int.from_bytes(data[6:8], 'little'))


def feedback_datagram(sequence: int, stamp_ns: int, clutch1_a: float, clutch2_a: float,
                      torque_nm: float, input_speed: float, output_speed: float,
                      status: int = 0) -> bytes:
    """A 48-byte feedback datagram at the document's offsets."""
    body = (b'MRFF' + bytes([1, 0]) + (0).to_bytes(2, 'little') +
            (sequence & 0xFFFFFFFF).to_bytes(4, 'little') + stamp_ns.to_bytes(8, 'little') +
            struct.pack('<f', clutch1_a) + struct.pack('<f', clutch2_a) +
            struct.pack('<f', torque_nm) + struct.pack('<f', input_speed) +
            struct.pack('<f', output_speed) + status.to_bytes(4, 'little'))
    return body + crc32_ieee(body).to_bytes(4, 'little')


class FakeBench:
    """The test's handle on a fake bench process: its port, its mode, what it received."""

    def __init__(self, log_path: Path):
        self.tap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.tap.bind(('127.0.0.1', 0))
        self.tap.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.tap.setblocking(False)
        self.log = open(log_path, 'w')  # noqa: SIM115 (closed in close())
        self.proc = subprocess.Popen(
            [sys.executable, __file__, str(self.tap.getsockname()[1])],
            stdout=subprocess.PIPE, stderr=self.log, text=True)
        self.port = int(self.proc.stdout.readline())
        self.control = ('127.0.0.1', int(self.proc.stdout.readline()))
        self._received: list[ReceivedCommand] = []
        self._mode = 'normal'

    @property
    def commands(self) -> list[ReceivedCommand]:
        """Every valid command the bench has received so far, in order of arrival."""
        while True:
            try:
                data = self.tap.recv(256)
            except BlockingIOError:
                return self._received
            command = parse_command(data)
            if command is not None:
                self._received.append(command)

    @property
    def mode(self) -> str:
        return self._mode

    @mode.setter
    def mode(self, name: str) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(5.0)
            sock.sendto(f'mode {name}'.encode(), self.control)
            assert sock.recv(64) == f'ok {name}'.encode()
        self._mode = name

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.proc.stdout.close()
        self.log.close()
        self.tap.close()


def _serve(tap_port: int) -> None:
    tap = ('127.0.0.1', tap_port)
    commands = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    commands.bind(('127.0.0.1', 0))
    control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    control.bind(('127.0.0.1', 0))
    print(commands.getsockname()[1], flush=True)
    print(control.getsockname()[1], flush=True)
    mode, sequence, held = 'normal', 0, []
    while True:
        readable, _, _ = select.select([commands, control], [], [], 0.5)
        if control in readable:
            data, peer = control.recvfrom(64)
            name = data.decode().split()[-1]
            if name in MODES:
                mode, held = name, []
                control.sendto(f'ok {name}'.encode(), peer)
        if commands not in readable:
            continue
        data, peer = commands.recvfrom(256)
        commands.sendto(data, tap)
        command = parse_command(data)
        if command is None or mode == 'silent':
            continue
        sequence += 1
        stray = mode == 'jump'
        if stray:
            mode = 'normal'
        # 2^31 - 1 ahead of the previous reply: as far ahead as still counts as new
        reply = feedback_datagram(sequence + (2**31 - 2 if stray else 0), time.monotonic_ns(),
                                  command.clutch1_current_a, command.clutch2_current_a,
                                  10.0 + 30.0 * command.clutch1_current_a, 150.0, 0.0,
                                  status=5 if mode == 'status' else 0)
        if mode == 'lossy_reordered':
            # every third lost; pairs swapped (the older one arrives second and is dropped)
            if sequence % 3 == 0:
                continue
            held.append(reply)
            if len(held) == 2:
                for datagram in reversed(held):
                    commands.sendto(datagram, peer)
                held = []
            continue
        if mode == 'corrupt':
            reply = reply[:-1] + bytes([reply[-1] ^ 0xFF])
        commands.sendto(reply, peer)


if __name__ == '__main__':
    _serve(int(sys.argv[1]))
