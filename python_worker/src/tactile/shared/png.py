"""A minimal PNG encoder for ``[h, w, 3]`` uint8 images (no imaging dependency), written atomically."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from tactile.shared.fsio import atomic_write_bytes


def encode_png(img: np.ndarray) -> bytes:
    """PNG bytes of an RGB ``uint8[h, w, 3]`` image."""
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + np.ascontiguousarray(img[y], dtype=np.uint8).tobytes() for y in range(h))

    def chunk(tag: bytes, payload: bytes) -> bytes:
        return struct.pack(">I", len(payload)) + tag + payload + struct.pack(">I", zlib.crc32(tag + payload) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    return png + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def write_png(path: str | Path, img: np.ndarray) -> None:
    """Write ``img`` as a PNG file at ``path``."""
    atomic_write_bytes(Path(path), encode_png(img))
