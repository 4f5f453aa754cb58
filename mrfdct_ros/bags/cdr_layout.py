"""Walk a little-endian CDR (XCDR1) buffer of a known type and locate its padding bytes.

Serialisers may leave alignment padding uninitialised (Fast CDR does), so two correct
encodings of the same values can differ in those bytes only. Comparing encodings, and
finding where each field starts, both need the layout this module computes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from rosbags.typesys.store import Typestore

__all__ = ['PRIMITIVE_SIZES', 'Layout', 'after_header', 'field_layout', 'header_sample_index',
           'message_end', 'padding_mask']

CDR_HEADER_SIZE = 4

PRIMITIVE_SIZES = {
    'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1,
    'int16': 2, 'uint16': 2, 'int32': 4, 'uint32': 4, 'float32': 4,
    'int64': 8, 'uint64': 8, 'float64': 8,
}

_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4


class _Walker:
    def __init__(self, raw: bytes, typestore: Typestore, record: bool = False):
        self.raw = memoryview(raw)
        self.typestore = typestore
        self.pos = CDR_HEADER_SIZE
        self.padding = np.zeros(len(raw), dtype=bool)
        self.record = record
        self.prefix = ''
        self.fields: dict[str, tuple[int, str]] = {}  # 'a.b[2]' -> (offset, primitive)
        self.counts: list[int] = []                   # offsets of string/sequence lengths

    def align(self, size: int) -> None:
        aligned = CDR_HEADER_SIZE + -(-(self.pos - CDR_HEADER_SIZE) // size) * size
        self.padding[self.pos:aligned] = True
        self.pos = aligned

    def count(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from('<I', self.raw, self.pos)
        self.counts.append(self.pos)
        self.pos += 4
        return value

    def node(self, desc) -> None:
        kind, detail = desc
        kind = int(kind)
        if kind == _BASE:
            name = detail[0]
            if name in ('string', 'wstring'):
                length = self.count()
                self.pos += length * (2 if name == 'wstring' else 1)
            else:
                size = PRIMITIVE_SIZES[name]
                self.align(size)
                if self.record:
                    self.fields[self.prefix] = (self.pos, name)
                self.pos += size
        elif kind == _NAME:
            self.message(detail)
        elif kind in (_ARRAY, _SEQUENCE):
            element, length = detail
            n = length if kind == _ARRAY else self.count()
            if int(element[0]) == _BASE and element[1][0] in PRIMITIVE_SIZES:
                size = PRIMITIVE_SIZES[element[1][0]]
                if n:
                    self.align(size)
                if self.record:
                    for i in range(n):
                        self.fields[f'{self.prefix}[{i}]'] = (self.pos + i * size,
                                                              element[1][0])
                self.pos += n * size
            else:
                prefix = self.prefix
                for i in range(n):
                    self.prefix = f'{prefix}[{i}]'
                    self.node(element)
                self.prefix = prefix
        else:
            raise ValueError(f'unknown node type {kind!r}')

    def message(self, typename: str) -> None:
        fields = self.typestore.fielddefs[typename][1]
        if not fields:
            self.pos += 1  # rosidl gives an empty message one uint8 member
        prefix = self.prefix
        for name, desc in fields:
            self.prefix = f'{prefix}.{name}' if prefix else name
            self.node(desc)
        self.prefix = prefix


def _walk(raw: bytes, typename: str, typestore: Typestore, record: bool = False) -> _Walker:
    walker = _Walker(raw, typestore, record)
    try:
        walker.message(typename)
    except struct.error as exc:
        raise ValueError(f'{typename}: CDR buffer of {len(raw)} bytes is truncated') from exc
    if walker.pos > len(raw):
        raise ValueError(f'{typename}: CDR buffer of {len(raw)} bytes is truncated')
    return walker


def message_end(raw: bytes, typename: str, typestore: Typestore) -> int:
    """Offset just past the last field of one CDR-encoded message.

    rclpy's serialize_message sizes its buffer by Fast CDR's size estimate, which can
    exceed the encoding by a few bytes (e.g. after empty float64 sequences); rosbags
    refuses such a buffer, so readers cut it here first.
    """
    return _walk(raw, typename, typestore).pos


def padding_mask(raw: bytes, typename: str, typestore: Typestore) -> np.ndarray:
    """Boolean mask of the alignment-padding bytes in one CDR-encoded message.

    Trailing bytes after the last field (end padding) count as padding. Raises ValueError
    if the buffer is shorter than the type's layout requires.
    """
    walker = _walk(raw, typename, typestore)
    walker.padding[walker.pos:] = True
    return walker.padding


@dataclass(frozen=True)
class Layout:
    """Where each primitive field of one encoded message lies.

    Another message of the same type and size has the same layout if the string and sequence
    lengths at `counts` are the same: that is what makes vectorised decoding safe.
    """

    fields: dict[str, tuple[int, str]]  # 'header.stamp.sec' -> (byte offset, primitive)
    counts: tuple[int, ...]             # byte offsets of the uint32 lengths read
    size: int                           # bytes of the encoding walked


def field_layout(raw: bytes, typename: str, typestore: Typestore) -> Layout:
    """The Layout of one little-endian CDR message of typename."""
    walker = _walk(raw, typename, typestore, record=True)
    return Layout(walker.fields, tuple(walker.counts), walker.pos)


def after_header(raw: bytes) -> tuple[str, int]:
    """(struct byte order, offset of the uint64 after a leading std_msgs/Header) of a CDR message.

    From that offset on, a message of fixed-size fields has the same layout whatever the
    header's frame_id, as the uint64 is 8-aligned: one struct format reads them all.
    """
    order = '<' if raw[1] & 1 else '>'   # encapsulation: CDR_LE or CDR_BE
    # header.stamp (int32, uint32), then frame_id: uint32 length (NUL included), characters
    length = struct.unpack_from(order + 'I', raw, CDR_HEADER_SIZE + 8)[0]
    position = CDR_HEADER_SIZE + 12 + length
    position += -(position - CDR_HEADER_SIZE) % 8   # uint64 alignment, from the body's start
    return order, position


def header_sample_index(raw: bytes) -> int:
    """sample_index of a CDR message whose first fields are std_msgs/Header, uint64 sample_index.

    (BenchMeasurement, ClutchCurrents, TorqueReference, ControllerState, PlantTruth.) Reads
    two numbers at computed offsets instead of deserialising, so a 1 kHz capture can filter
    on it cheaply.
    """
    order, position = after_header(raw)
    return struct.unpack_from(order + 'Q', raw, position)[0]
