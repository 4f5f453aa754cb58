"""Vectorised CDR decoding: numeric fields of many messages at once, without message objects.

Messages of one type and one encoded size whose string and sequence lengths agree share one
byte layout (bags/cdr_layout.py), so a field is a strided column of the stacked buffers; each
such group is decoded at once. Where that does not pay or hold (big-endian data, more than
64 layouts, a path the layout lacks) the caller decodes with rosbags instead; both give the
same numbers.
"""

from __future__ import annotations

import numpy as np
from rosbags.typesys.store import Typestore

from mrfdct_ros.bags.cdr_layout import PRIMITIVE_SIZES, field_layout

__all__ = ['decode_fields', 'dotted']

_DTYPES = {'bool': '<u1', 'byte': '<u1', 'char': '<u1', 'int8': '<i1', 'uint8': '<u1',
           'int16': '<i2', 'uint16': '<u2', 'int32': '<i4', 'uint32': '<u4',
           'float32': '<f4', 'int64': '<i8', 'uint64': '<u8', 'float64': '<f8'}
_LITTLE_ENDIAN_IDS = (1, 3)  # CDR_LE, PL_CDR_LE (the second byte of the encapsulation)
_MAX_LAYOUTS = 64


def dotted(steps) -> str:
    """'wrench.torque.z' / 'effort[1]' from FieldPath steps ((name, index), ...)."""
    return '.'.join(name if index is None else f'{name}[{index}]' for name, index in steps)


def decode_fields(raws: list[bytes], typename: str, typestore: Typestore,
                  paths: dict[str, str]) -> dict[str, np.ndarray] | None:
    """{key: float64 values of field path paths[key] in every message}, or None.

    None means this batch is not for the fast path (decode it with rosbags).
    """
    n = len(raws)
    if n == 0:
        return {key: np.empty(0) for key in paths}
    lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
    sizes = np.unique(lengths)
    if len(sizes) > _MAX_LAYOUTS:
        return None
    out = {key: np.empty(n) for key in paths}
    for size in sizes:
        if len(sizes) == 1:
            rows, block = np.arange(n), np.frombuffer(b''.join(raws), np.uint8)
        else:
            rows = np.flatnonzero(lengths == size)
            block = np.frombuffer(b''.join([raws[i] for i in rows]), np.uint8)
        block = block.reshape(-1, int(size))
        if not _decode_size_class(raws, rows, block, typename, typestore, paths, out):
            return None
    return out


def _decode_size_class(raws, rows, block, typename, typestore, paths, out) -> bool:
    first = raws[rows[0]]
    if len(first) < 4 or first[1] not in _LITTLE_ENDIAN_IDS:
        return False
    try:
        layout = field_layout(first, typename, typestore)
    except (ValueError, KeyError):
        return False
    # Messages whose encapsulation and string/sequence lengths equal the first's share its
    # layout; others of this size (strings of other lengths) get their own.
    columns = [1] + [c + k for c in layout.counts for k in range(4)]
    signature = block[:, columns]
    same = (signature == signature[0]).all(axis=1)
    if not same.all():
        groups = np.unique(signature, axis=0, return_inverse=True)[1].ravel()
        if groups.max() >= _MAX_LAYOUTS:
            return False  # a layout per message: nothing to gain over rosbags
        return all(_decode_size_class(raws, rows[groups == g], block[groups == g], typename,
                                      typestore, paths, out) for g in np.unique(groups))
    for key, path in paths.items():
        if path not in layout.fields:
            return False
        offset, primitive = layout.fields[path]
        width = PRIMITIVE_SIZES[primitive]
        column = np.ascontiguousarray(block[:, offset:offset + width])
        out[key][rows] = column.view(_DTYPES[primitive]).ravel().astype(np.float64)
    return True
