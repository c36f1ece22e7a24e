"""PNG encoding of baked textures: the "Up" row filter in numpy and deflate in parallel bands.

A 2048² texture took PIL ~0.8 s (one thread, adaptive filters, zlib level 6). Here each band of
rows is deflated on its own thread (the deflater releases the GIL) as raw deflate ended by a sync
flush, so the bands concatenate into one valid zlib stream; the Adler-32 of the whole is computed once.

The deflater is ISA-L's (python-isal, `isal_zlib`, level 2) where installed (a dependency): on a
baked 2048² texture it deflates 12.6 MB in 25 ms against zlib's 596 ms at level 6 (one thread,
`python benchmarks/startup_parts.py`), for a file 14 % larger (3.2 against 2.8 MB); zlib at level 6 otherwise (`codec`). Either way the
stream is standard deflate that every PNG reader decodes to the same pixels.
"""

from __future__ import annotations

import os
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

LEVEL = 6        # zlib's level (where python-isal is missing)
ISAL_LEVEL = 2   # ISA-L's (0-3): 2 is as fast as 1 here and smaller


def codec(prefer_isal: bool = True):
    """The deflate module and level used: isal.isal_zlib at ISAL_LEVEL if importable, else zlib at LEVEL."""
    if prefer_isal:
        try:
            from isal import isal_zlib  # lazy: imported where a PNG is written (< 1 ms)
            return isal_zlib, ISAL_LEVEL
        except ImportError:
            pass
    return zlib, LEVEL
_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _filtered(rows: np.ndarray) -> np.ndarray:
    """Rows (H, W*C) uint8 as PNG scanlines: filter type 2 (Up) on every row but the first (type 0)."""
    h, n = rows.shape
    raw = np.empty((h, n + 1), np.uint8)
    raw[:, 0] = 2
    raw[0, 0] = 0
    raw[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=raw[1:, 1:])     # uint8: modulo 256, as PNG wants
    return raw


BAND_BYTES = 1 << 20   # rows per band: about this many bytes (the split depends on the image only)


def _deflate(raw: np.ndarray, lib, level: int, threads: int) -> bytes:
    rows = max(1, BAND_BYTES // raw.shape[1])
    bands = [raw[i:i + rows] for i in range(0, len(raw), rows)]

    def one(i):
        co = lib.compressobj(level, lib.DEFLATED, -15)
        return co.compress(bands[i].tobytes()) + co.flush(lib.Z_FINISH if i == len(bands) - 1 else lib.Z_SYNC_FLUSH)

    if threads > 1 and len(bands) > 1:
        with ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(one, range(len(bands))))
    else:
        parts = [one(i) for i in range(len(bands))]
    adler = 1
    for b in bands:
        adler = zlib.adler32(b.tobytes(), adler)
    return b"\x78\x9c" + b"".join(parts) + struct.pack(">I", adler & 0xFFFFFFFF)


def encode_png(image: np.ndarray, threads: int | None = None, prefer_isal: bool = True) -> bytes:
    """PNG bytes of an 8-bit image (H, W) grey, (H, W, 3) RGB or (H, W, 4) RGBA; the same bytes for any
    `threads` (default: the CPU count): bands of ~1 MB are deflated independently (`codec`)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        img = img[..., None]
    h, w, c = img.shape
    if h == 0 or w == 0 or c not in (1, 3, 4):
        raise ValueError(f"cannot encode an image of shape {image.shape} as PNG")
    colour = {1: 0, 3: 2, 4: 6}[c]
    header = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    lib, level = codec(prefer_isal)
    data = _deflate(_filtered(img.reshape(h, w * c)), lib, level, threads or os.cpu_count() or 1)
    return _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")
