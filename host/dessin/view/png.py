"""A minimal PNG encoder (8-bit RGB or RGBA, no interlace), written atomically.

Own code rather than a dependency: PNG is a signature, three chunks and a
zlib stream, and the renders need nothing more. Every row uses filter 0
(none): the pictures are mostly flat colour, which zlib packs well anyway,
and it keeps encoding fast.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from dessin import atomic

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode(image: np.ndarray, level: int = 6) -> bytes:
    """PNG bytes of an ``(H, W, 3|4)`` uint8 image, top row first."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    h, w, c = img.shape
    if c not in (3, 4):
        raise ValueError("expected 3 or 4 channels")
    rows = np.zeros((h, 1 + w * c), dtype=np.uint8)
    rows[:, 1:] = img.reshape(h, w * c)
    header = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 6, 0, 0, 0)
    return _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + _chunk(b"IEND", b"")


def decode(data: bytes) -> np.ndarray:
    """The inverse of :func:`encode` for its own files (filter 0 rows), for tests and tools."""
    if data[:8] != _SIGNATURE:
        raise ValueError("not a PNG")
    pos, idat, w, h = 8, b"", 0, 0
    c = 3
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            w, h, _, color, *_ = struct.unpack(">IIBBBBB", body)
            c = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + w * c)
    if np.any(rows[:, 0]):
        raise ValueError("only filter-0 rows are supported")
    return rows[:, 1:].reshape(h, w, c)


def write(path, image: np.ndarray, level: int = 6) -> None:
    atomic.write_bytes(path, encode(image, level))
