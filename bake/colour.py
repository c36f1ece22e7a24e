"""sRGB <-> linear transfer functions (IEC 61966-2-1), numpy and compiled forms.

Photos are sRGB-encoded; every average in woodbake is taken in linear light and the
baked baseColor texture is stored sRGB-encoded again, as glTF requires.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def srgb_to_linear(c: np.ndarray, dtype=np.float32) -> np.ndarray:
    """Decode sRGB values in [0, 1] to linear light, computed in `dtype` (float32 by default)."""
    c = np.asarray(c, dtype=dtype)
    f = np.dtype(dtype).type
    return np.where(c <= f(0.04045), c / f(12.92), ((c + f(0.055)) / f(1.055)) ** f(2.4)).astype(dtype)


def srgb8_decode_table(dtype=np.float32) -> np.ndarray:
    """Linear light of the 256 8-bit sRGB codes (float32; computed in `dtype` first)."""
    return srgb_to_linear(np.arange(256, dtype=dtype) / dtype(255.0), dtype).astype(np.float32)


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """Encode linear light in [0, 1] to sRGB values in [0, 1] (float32)."""
    c = np.clip(np.asarray(c, dtype=np.float32), 0.0, 1.0)
    return np.where(c <= np.float32(0.0031308), c * np.float32(12.92),
                    np.float32(1.055) * c ** np.float32(1.0 / 2.4) - np.float32(0.055)).astype(np.float32)


def linear_to_srgb8(c: np.ndarray) -> np.ndarray:
    """Encode linear light to 8-bit sRGB, rounding to nearest."""
    return np.floor(linear_to_srgb(c) * 255.0 + 0.5).astype(np.uint8)


@njit(cache=True, inline="always")
def encode_srgb8(c):
    """Compiled twin of `linear_to_srgb8` for one channel value."""
    if c <= 0.0031308:
        if c < 0.0:
            c = 0.0
        e = c * 12.92
    else:
        if c > 1.0:
            c = 1.0
        e = 1.055 * c ** (1.0 / 2.4) - 0.055
    return np.uint8(int(e * 255.0 + 0.5))


@njit(cache=True, inline="always")
def encode_srgb8_lut(lut, thr, c):
    """8-bit sRGB of linear c, equal to `encode_srgb8(c)` (table + one threshold compare)."""
    if not (c > 0.0):
        return np.uint8(0)
    if c >= 1.0:
        return np.uint8(255)
    e = lut[int(c * 4096.0)]
    if e < 255 and c >= thr[e + 1]:
        e += 1
    return np.uint8(e)


def srgb8_tables() -> tuple[np.ndarray, np.ndarray]:
    """(lut, thr) for `encode_srgb8_lut`: thr[e] = smallest float64 c with encode_srgb8(c) >= e (bisection
    on encode_srgb8 itself), lut[j] = encode_srgb8(j / 4096)."""
    lo = np.zeros(256)
    hi = np.ones(256)
    target = np.arange(256)
    enc = np.vectorize(lambda c: int(encode_srgb8(c)))
    for _ in range(64):
        mid = (lo + hi) / 2
        up = enc(mid) >= target
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    thr = hi
    thr[0] = 0.0
    lut = np.searchsorted(thr, np.arange(4097) / 4096.0, side="right") - 1
    return lut.astype(np.int32), thr


_TABLES = None


def srgb8_luts() -> tuple[np.ndarray, np.ndarray]:
    """`srgb8_tables()`, built once per process."""
    global _TABLES
    if _TABLES is None:
        _TABLES = srgb8_tables()
    return _TABLES
