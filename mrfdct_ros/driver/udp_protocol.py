"""Bench controller UDP protocol, version 1 (see docs/udp_protocol.md).

Little-endian datagrams, each ending in a CRC-32 (zlib) of all bytes before it.

command (driver -> bench controller), 32 bytes:
    magic b'MRFC' | version u8 | flags u8 | answers u16 | sequence u32 | stamp_ns u64 |
    clutch1_current_a f32 | clutch2_current_a f32 | crc32 u32
feedback (bench controller -> driver), 48 bytes:
    magic b'MRFF' | version u8 | reserved u8 | reserved u16 | sequence u32 | stamp_ns u64 |
    clutch1_current_a f32 | clutch2_current_a f32 | output_torque_nm f32 |
    input_speed_rad_s f32 | output_speed_rad_s f32 | status u32 | crc32 u32
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

__all__ = ['COMMAND_SIZE', 'FEEDBACK_SIZE', 'FLAG_ANSWERS', 'FLAG_SAFE_STATE', 'VERSION',
           'Command', 'Feedback', 'ProtocolError',
           'SequenceFilter', 'decode_command', 'decode_feedback', 'encode_command',
           'encode_feedback']

VERSION = 1
FLAG_SAFE_STATE = 1  # command flags: the driver is holding the safe state
FLAG_ANSWERS = 2  # command flags: `answers` holds the low 16 bits of the feedback answered
_COMMAND = struct.Struct('<4sBBHIQff')
_FEEDBACK = struct.Struct('<4sBBHIQfffffI')
_CRC = struct.Struct('<I')
COMMAND_SIZE = _COMMAND.size + _CRC.size
FEEDBACK_SIZE = _FEEDBACK.size + _CRC.size


class ProtocolError(ValueError):
    """A datagram that is not a valid version-1 message; the text says why."""


@dataclass(frozen=True)
class Command:
    """Coil current command."""

    sequence: int
    stamp_ns: int
    clutch1_current_a: float
    clutch2_current_a: float
    flags: int = 0
    # with FLAG_ANSWERS: the low 16 bits of the sequence of the feedback whose measurement
    # the controller answered (the bench can time its loop); else 0
    answers: int = 0


@dataclass(frozen=True)
class Feedback:
    """Bench controller measurement."""

    sequence: int
    stamp_ns: int
    clutch1_current_a: float
    clutch2_current_a: float
    output_torque_nm: float
    input_speed_rad_s: float
    output_speed_rad_s: float
    status: int = 0


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _open(data: bytes, size: int, magic: bytes, what: str) -> bytes:
    if len(data) != size:
        raise ProtocolError(f'{what}: {len(data)} bytes, expected {size}')
    body, (crc,) = data[:-_CRC.size], _CRC.unpack(data[-_CRC.size:])
    if zlib.crc32(body) != crc:
        raise ProtocolError(f'{what}: checksum mismatch')
    if body[:4] != magic:
        raise ProtocolError(f'{what}: bad magic {body[:4]!r}')
    if body[4] != VERSION:
        raise ProtocolError(f'{what}: protocol version {body[4]}, this driver speaks {VERSION}')
    return body


def encode_command(command: Command) -> bytes:
    """Bytes of a command datagram."""
    return _seal(_COMMAND.pack(b'MRFC', VERSION, command.flags, command.answers & 0xFFFF,
                               command.sequence & 0xFFFFFFFF,
                               command.stamp_ns, command.clutch1_current_a,
                               command.clutch2_current_a))


def decode_command(data: bytes) -> Command:
    """Parse a command datagram (the bench side, and tests)."""
    fields = _COMMAND.unpack(_open(data, COMMAND_SIZE, b'MRFC', 'command'))
    return Command(sequence=fields[4], stamp_ns=fields[5], clutch1_current_a=fields[6],
                   clutch2_current_a=fields[7], flags=fields[2], answers=fields[3])


def encode_feedback(feedback: Feedback) -> bytes:
    """Bytes of a feedback datagram (the bench side, and tests)."""
    return _seal(_FEEDBACK.pack(b'MRFF', VERSION, 0, 0, feedback.sequence & 0xFFFFFFFF,
                                feedback.stamp_ns, feedback.clutch1_current_a,
                                feedback.clutch2_current_a, feedback.output_torque_nm,
                                feedback.input_speed_rad_s, feedback.output_speed_rad_s,
                                feedback.status))


def decode_feedback(data: bytes) -> Feedback:
    """Parse a feedback datagram."""
    f = _FEEDBACK.unpack(_open(data, FEEDBACK_SIZE, b'MRFF', 'feedback'))
    return Feedback(sequence=f[4], stamp_ns=f[5], clutch1_current_a=f[6],
                    clutch2_current_a=f[7], output_torque_nm=f[8], input_speed_rad_s=f[9],
                    output_speed_rad_s=f[10], status=f[11])


class SequenceFilter:
    """Accept only datagrams newer than the last accepted one (32-bit wrap-around aware).

    Resynchronisation: when RESYNC_RUN valid datagrams in a row are all refused as old but
    follow one another (each one more than the one before, as a restarted bench controller's
    or one after a stray far-ahead sequence number would), the newest becomes the reference
    and is accepted; this is counted in resyncs. A lone reordered datagram never resyncs.
    """

    RESYNC_RUN = 20

    def __init__(self):
        """Nothing seen yet."""
        self.last: int | None = None
        self.accepted = 0
        self.dropped_old = 0
        self.lost = 0
        self.resyncs = 0
        self._refused_run = 0
        self._refused_last: int | None = None

    def accept(self, sequence: int) -> bool:
        """True for a new datagram; duplicates and reordered older ones are dropped."""
        if self.last is not None:
            ahead = (sequence - self.last) & 0xFFFFFFFF
            if ahead == 0 or ahead >= 0x80000000:
                self.dropped_old += 1
                follows = self._refused_last is not None and \
                    (sequence - self._refused_last) & 0xFFFFFFFF == 1
                self._refused_run = self._refused_run + 1 if follows else 1
                self._refused_last = sequence
                if self._refused_run < self.RESYNC_RUN:
                    return False
                self.resyncs += 1
                ahead = 1
            self.lost += ahead - 1
        self._refused_run, self._refused_last = 0, None
        self.last = sequence
        self.accepted += 1
        return True
