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

import numba
import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from bake.colour import encode_srgb8_lut, srgb8_decode_table, srgb8_luts
from bake.wood.model import bilerp, bilinear_axis


def _linear(src, dec, y, x, c):
    """Linear value of channel c of texel (y, x): `dec[src]` for the 8-bit sRGB level 0, `src` itself
    for the float levels (resolved per array type when compiled, see the overload below)."""


@overload(_linear, inline="always")
def _linear_impl(src, dec, y, x, c):
    if isinstance(src.dtype, types.Integer):
        return lambda src, dec, y, x, c: dec[src[y, x, c]]
    return lambda src, dec, y, x, c: src[y, x, c]


@njit(cache=True, parallel=True)
def _push(src, sflag, dec, out, flag):
    """One push step: level l+1 (`out`, `flag`) from level l (`src`, covered where `sflag` != 0):
    the mean in linear light of the covered children. Level 0 is the 8-bit texture (decoded by
    `dec`), the others float."""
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
                        r += _linear(src, dec, yy, xx, 0)
                        g += _linear(src, dec, yy, xx, 1)
                        b += _linear(src, dec, yy, xx, 2)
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
    xa, xb, fx = bilinear_axis((x + 0.5) * 0.5 - 0.5, w)
    ya, yb, fy = bilinear_axis((y + 0.5) * 0.5 - 0.5, h)
    gx = np.float32(1.0) - fx
    gy = np.float32(1.0) - fy
    r = bilerp(src[ya, xa, 0], src[ya, xb, 0], src[yb, xa, 0], src[yb, xb, 0], fx, gx, fy, gy)
    g = bilerp(src[ya, xa, 1], src[ya, xb, 1], src[yb, xa, 1], src[yb, xb, 1], fx, gx, fy, gy)
    b = bilerp(src[ya, xa, 2], src[ya, xb, 2], src[yb, xa, 2], src[yb, xb, 2], fx, gx, fy, gy)
    return r, g, b


def _put(dst, lut, thr, y, x, c, v):
    """Store linear v in channel c of texel (y, x): 8-bit sRGB (`colour.encode_srgb8_lut`) into the level-0
    texture, as it is into the float levels (resolved per array type, as `_linear`)."""


@overload(_put, inline="always")
def _put_impl(dst, lut, thr, y, x, c, v):
    if isinstance(dst.dtype, types.Integer):
        def put8(dst, lut, thr, y, x, c, v):
            dst[y, x, c] = encode_srgb8_lut(lut, thr, v)
        return put8

    def put(dst, lut, thr, y, x, c, v):
        dst[y, x, c] = v
    return put


@njit(cache=True, parallel=True)
def _pull(dst, flag, src, lut, thr):
    """One pull step: every texel of `dst` not covered (`flag` == 0) takes the bilinear value of the
    filled coarser level `src`."""
    h, w = flag.shape
    for y in prange(h):
        for x in range(w):
            if flag[y, x] == 0:
                r, g, b = _up(src, x, y)
                _put(dst, lut, thr, y, x, 0, r)
                _put(dst, lut, thr, y, x, 1, g)
                _put(dst, lut, thr, y, x, 2, b)


SERIAL_TEXELS = 1 << 20   # a level of at most this many texels (1024^2) runs on one thread (see _step)


def _step(kernel, texels: int, *args) -> None:
    """Run one push or pull step. Up to SERIAL_TEXELS it runs on this thread alone: waking numba's
    other OpenMP thread costs more than such a level (on a busy 2-core machine ~10 ms a step: 0.5 s
    for the 48 steps of a 256^2 bake with its two PBR maps, against 2 ms on one thread; 1024^2 took
    33 ms on one thread, 90-220 ms on two). Every texel is computed alone, so the bytes do not depend
    on the thread count."""
    threads = numba.get_num_threads()
    if threads == 1 or texels > SERIAL_TEXELS:
        kernel(*args)
        return
    numba.set_num_threads(1)
    try:
        kernel(*args)
    finally:
        numba.set_num_threads(threads)


def fill_empty(rgb: np.ndarray, mask: np.ndarray, inplace: bool = False) -> np.ndarray:
    """Return `rgb` (uint8 sRGB) with texels where `mask == 0` filled by push-pull; others untouched.

    With `inplace`, `rgb` itself is filled (no copy of the texture)."""
    empty = mask == 0
    if not empty.any() or empty.all():
        return rgb
    out = rgb if inplace else rgb.copy()
    out = np.ascontiguousarray(out)
    mask = np.ascontiguousarray(mask)
    dec = srgb8_decode_table()
    lut, thr = srgb8_luts()
    levels = [(out, mask)]            # level 0: the 8-bit texture itself
    h, w = mask.shape
    while h > 1 or w > 1:
        h, w = (h + 1) // 2, (w + 1) // 2
        lvl = np.empty((h, w, 3), np.float32)
        flag = np.empty((h, w), np.uint8)
        _step(_push, levels[-1][1].size, levels[-1][0], levels[-1][1], dec, lvl, flag)
        levels.append((lvl, flag))
    for i in range(len(levels) - 2, -1, -1):
        _step(_pull, levels[i][1].size, levels[i][0], levels[i][1], levels[i + 1][0], lut, thr)
    return out
