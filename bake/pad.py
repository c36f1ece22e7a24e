"""Filling the empty atlas: push-pull so coarse mip levels do not bleed background.

Gutter texels next to charts are evaluated exactly by the baker; everything further away is
filled here, in linear light, from the chart and gutter colours. Compiled and parallel; the full
resolution level is read from and written to the 8-bit texture directly, so the only float
buffers are the coarser levels (1/3 of a float RGB image of a quarter the texels: 8192² needs
~270 MB, not the ~1 GB of a float RGBA copy of the atlas).

Push: each coarser texel is the mean (linear light) of its covered children (up to 2 x 2), and
covered if any child is. Pull: from the coarsest level down, each uncovered texel takes the
bilinear interpolation (texel centres aligned, clamped) of the already filled level above.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .baker import _encode, _tables
from .colour import srgb_to_linear


@njit(cache=True, parallel=True)
def _push0(rgb, mask, dec, out, flag):
    """Level 1 from the 8-bit level 0 (`mask` > 0 = covered)."""
    h, w = mask.shape
    h1, w1 = flag.shape
    for y in prange(h1):
        for x in range(w1):
            c = 0
            r = np.float32(0.0)
            g = np.float32(0.0)
            b = np.float32(0.0)
            for dy in range(2):
                yy = 2 * y + dy
                if yy >= h:
                    continue
                for dx in range(2):
                    xx = 2 * x + dx
                    if xx < w and mask[yy, xx] != 0:
                        r += dec[rgb[yy, xx, 0]]
                        g += dec[rgb[yy, xx, 1]]
                        b += dec[rgb[yy, xx, 2]]
                        c += 1
            if c > 0:
                inv = np.float32(1.0) / np.float32(c)
                out[y, x, 0] = r * inv
                out[y, x, 1] = g * inv
                out[y, x, 2] = b * inv
                flag[y, x] = 1
            else:
                out[y, x, 0] = 0.0
                out[y, x, 1] = 0.0
                out[y, x, 2] = 0.0
                flag[y, x] = 0


@njit(cache=True, parallel=True)
def _push(src, sflag, out, flag):
    h, w = sflag.shape
    h1, w1 = flag.shape
    for y in prange(h1):
        for x in range(w1):
            c = 0
            r = np.float32(0.0)
            g = np.float32(0.0)
            b = np.float32(0.0)
            for dy in range(2):
                yy = 2 * y + dy
                if yy >= h:
                    continue
                for dx in range(2):
                    xx = 2 * x + dx
                    if xx < w and sflag[yy, xx] != 0:
                        r += src[yy, xx, 0]
                        g += src[yy, xx, 1]
                        b += src[yy, xx, 2]
                        c += 1
            if c > 0:
                inv = np.float32(1.0) / np.float32(c)
                out[y, x, 0] = r * inv
                out[y, x, 1] = g * inv
                out[y, x, 2] = b * inv
                flag[y, x] = 1
            else:
                out[y, x, 0] = 0.0
                out[y, x, 1] = 0.0
                out[y, x, 2] = 0.0
                flag[y, x] = 0


@njit(cache=True, inline="always")
def _up(src, x, y):
    """Bilinear value of the coarser level `src` under fine texel (x, y), clamped."""
    h, w = src.shape[0], src.shape[1]
    fxp = (x + 0.5) * 0.5 - 0.5
    fyp = (y + 0.5) * 0.5 - 0.5
    x0 = int(np.floor(fxp))
    y0 = int(np.floor(fyp))
    fx = np.float32(fxp - x0)
    fy = np.float32(fyp - y0)
    xa = min(max(x0, 0), w - 1)
    xb = min(max(x0 + 1, 0), w - 1)
    ya = min(max(y0, 0), h - 1)
    yb = min(max(y0 + 1, 0), h - 1)
    gx = np.float32(1.0) - fx
    gy = np.float32(1.0) - fy
    r = (src[ya, xa, 0] * gx + src[ya, xb, 0] * fx) * gy + (src[yb, xa, 0] * gx + src[yb, xb, 0] * fx) * fy
    g = (src[ya, xa, 1] * gx + src[ya, xb, 1] * fx) * gy + (src[yb, xa, 1] * gx + src[yb, xb, 1] * fx) * fy
    b = (src[ya, xa, 2] * gx + src[ya, xb, 2] * fx) * gy + (src[yb, xa, 2] * gx + src[yb, xb, 2] * fx) * fy
    return r, g, b


@njit(cache=True, parallel=True)
def _pull(dst, flag, src):
    h, w = flag.shape
    for y in prange(h):
        for x in range(w):
            if flag[y, x] == 0:
                r, g, b = _up(src, x, y)
                dst[y, x, 0] = r
                dst[y, x, 1] = g
                dst[y, x, 2] = b


@njit(cache=True, parallel=True)
def _pull0(rgb, mask, src, lut, thr):
    h, w = mask.shape
    for y in prange(h):
        for x in range(w):
            if mask[y, x] == 0:
                r, g, b = _up(src, x, y)
                rgb[y, x, 0] = _encode(lut, thr, r)
                rgb[y, x, 1] = _encode(lut, thr, g)
                rgb[y, x, 2] = _encode(lut, thr, b)


def fill_empty(rgb: np.ndarray, mask: np.ndarray, inplace: bool = False) -> np.ndarray:
    """Return `rgb` (uint8 sRGB) with texels where `mask == 0` filled by push-pull; others untouched.

    With `inplace`, `rgb` itself is filled (no copy of the texture)."""
    empty = mask == 0
    if not empty.any() or empty.all():
        return rgb
    out = rgb if inplace else rgb.copy()
    out = np.ascontiguousarray(out)
    mask = np.ascontiguousarray(mask)
    dec = srgb_to_linear(np.arange(256, dtype=np.float32) / np.float32(255.0)).astype(np.float32)
    lut, thr = _tables()
    levels = []
    h, w = mask.shape
    while True:
        h, w = (h + 1) // 2, (w + 1) // 2
        lvl = np.empty((h, w, 3), np.float32)
        flag = np.empty((h, w), np.uint8)
        if not levels:
            _push0(out, mask, dec, lvl, flag)
        else:
            _push(levels[-1][0], levels[-1][1], lvl, flag)
        levels.append((lvl, flag))
        if h == 1 and w == 1:
            break
    for i in range(len(levels) - 2, -1, -1):
        _pull(levels[i][0], levels[i][1], levels[i + 1][0])
    _pull0(out, mask, levels[0][0], lut, thr)
    return out
