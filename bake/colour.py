"""sRGB <-> linear transfer functions (IEC 61966-2-1), numpy and compiled forms.

Photos are sRGB-encoded; every average in woodbake is taken in linear light and the
baked baseColor texture is stored sRGB-encoded again, as glTF requires.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Decode sRGB values in [0, 1] to linear light (float32)."""
    c = np.asarray(c, dtype=np.float32)
    return np.where(c <= np.float32(0.04045), c / np.float32(12.92),
                    ((c + np.float32(0.055)) / np.float32(1.055)) ** np.float32(2.4)).astype(np.float32)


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
