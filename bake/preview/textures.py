"""The preview's textures: images in linear light, box-filtered mip pyramids packed into one texel
array (`Mips`), and the trilinear REPEAT lookup the shader samples them with.

The pyramid halves by floor and the lookup wraps, as a real-time viewer samples a glTF texture; the
bake's specimen pyramid (`bake/wood/prefilter.py`) rounds up, filters by tent and clamps, as the
mapping contract wants, so the two are different maths and each stays with its user.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange
from PIL import Image

from bake.colour import srgb8_decode_table, srgb_to_linear
from bake.wood.model import bilerp

#: Most mip levels a texture keeps (a 2^23 px side; floor halving stops at 1 x 1 before).
MAX_LEVELS = 24

_LUT8 = srgb8_decode_table(np.float64)


class Mips(NamedTuple):
    """All mip levels of all textures of a scene, packed: level l of texture t is `width[t, l]` x
    `height[t, l]` rows of `texels` from `offset[t, l]`, row-major, row 0 the image's top."""

    texels: np.ndarray      # (T, 3) float32, linear light (colour) or as stored (data maps)
    offset: np.ndarray      # (ntex, MAX_LEVELS) int64
    width: np.ndarray       # (ntex, MAX_LEVELS) int64
    height: np.ndarray      # (ntex, MAX_LEVELS) int64
    count: np.ndarray       # (ntex,) int64 levels of each texture


class TexCoord(NamedTuple):
    """A pixel's UV (V up) and its screen-space derivatives, for the level of detail."""

    u: float
    v: float
    dudx: float
    dvdx: float
    dudy: float
    dvdy: float


def image_array(image, data: bool = False) -> np.ndarray:
    """A texture image (PIL or array; 8/16-bit or float) as (h, w, 3): uint8 sRGB codes or
    float32 linear light; `data` (normal, metallicRoughness maps): float32 values as stored."""
    if isinstance(image, Image.Image):
        if image.mode in ("I;16", "I;16B", "I;16L", "I"):
            arr = np.asarray(image).astype(np.float64) / 65535.0
        elif image.mode == "F":
            arr = np.asarray(image).astype(np.float64)
        else:
            arr = np.asarray(image.convert("RGB"))
    else:
        arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.shape[2] == 2:  # grey + alpha
        arr = arr[:, :, :1]
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    arr = arr[:, :, :3]
    if data:
        scale = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(arr.dtype, 1.0)
        return np.ascontiguousarray(arr.astype(np.float64) / scale, dtype=np.float32)
    if arr.dtype == np.uint8:
        return np.ascontiguousarray(arr)
    if arr.dtype == np.uint16:
        arr = arr.astype(np.float64) / 65535.0
    return np.ascontiguousarray(srgb_to_linear(np.clip(arr, 0.0, 1.0), np.float64), dtype=np.float32)


def mip_dims(h: int, w: int) -> list[tuple[int, int]]:
    """(h, w) of each mip level, finest first, down to 1x1 (floor halving, as GL does)."""
    dims = [(h, w)]
    while dims[-1] != (1, 1) and len(dims) < MAX_LEVELS:
        ph, pw = dims[-1]
        dims.append((max(1, ph // 2), max(1, pw // 2)))
    return dims


@njit(cache=True, parallel=True)
def _decode_srgb8(src, lut, dst, off):
    """Level 0 from 8-bit sRGB codes: dst[off + y*w + x] = lut[src[y, x]] (linear light)."""
    h, w = src.shape[0], src.shape[1]
    for y in prange(h):
        for x in range(w):
            i = off + y * w + x
            dst[i, 0] = lut[src[y, x, 0]]
            dst[i, 1] = lut[src[y, x, 1]]
            dst[i, 2] = lut[src[y, x, 2]]


@njit(cache=True, parallel=True)
def _shrink_level(texels, src_off, h, w, dst_off, h2, w2):
    """Box (area) filter one linear-light level (h, w) to (h2, w2): the 2x2 mean for even
    sizes, exact area weights (2-3 taps per axis) for odd ones."""
    sy = h / h2
    sx = w / w2
    for j in prange(h2):
        a_y = j * sy
        b_y = (j + 1) * sy
        i0 = int(math.floor(a_y))
        i1 = min(int(math.ceil(b_y)), h)
        for i in range(w2):
            a_x = i * sx
            b_x = (i + 1) * sx
            k0 = int(math.floor(a_x))
            k1 = min(int(math.ceil(b_x)), w)
            r = 0.0
            g = 0.0
            b = 0.0
            for yy in range(i0, i1):
                wy = min(b_y, yy + 1.0) - max(a_y, float(yy))
                if wy <= 0.0:
                    continue
                for xx in range(k0, k1):
                    wx = min(b_x, xx + 1.0) - max(a_x, float(xx))
                    if wx <= 0.0:
                        continue
                    wgt = wy * wx
                    s = src_off + yy * w + xx
                    r += wgt * texels[s, 0]
                    g += wgt * texels[s, 1]
                    b += wgt * texels[s, 2]
            norm = 1.0 / (sy * sx)
            d = dst_off + j * w2 + i
            texels[d, 0] = r * norm
            texels[d, 1] = g * norm
            texels[d, 2] = b * norm


def build_textures(images: list[np.ndarray]) -> Mips:
    """Mip pyramids of all textures (`image_array`s), built in linear light, packed into one `Mips`."""
    ntex = max(len(images), 1)
    offset = np.zeros((ntex, MAX_LEVELS), dtype=np.int64)
    width = np.zeros((ntex, MAX_LEVELS), dtype=np.int64)
    height = np.zeros((ntex, MAX_LEVELS), dtype=np.int64)
    count = np.zeros(ntex, dtype=np.int64)
    off = 0
    for t, arr in enumerate(images):
        dims = mip_dims(arr.shape[0], arr.shape[1])
        count[t] = len(dims)
        for li, (h, w) in enumerate(dims):
            offset[t, li], width[t, li], height[t, li] = off, w, h
            off += h * w
    texels = np.empty((max(off, 1), 3), dtype=np.float32)
    for t, arr in enumerate(images):
        off0 = int(offset[t, 0])
        if arr.dtype == np.uint8:
            _decode_srgb8(arr, _LUT8, texels, off0)
        else:
            texels[off0:off0 + arr.shape[0] * arr.shape[1]] = arr.reshape(-1, 3)
        for li in range(1, int(count[t])):
            _shrink_level(texels, int(offset[t, li - 1]), int(height[t, li - 1]), int(width[t, li - 1]),
                          int(offset[t, li]), int(height[t, li]), int(width[t, li]))
    return Mips(texels, offset, width, height, count)


@njit(cache=True, inline="always")
def _bilinear(texels, off, w, h, s, t):
    """Bilinear sample of one mip level at texel coordinates (s, t) (texel centres at +0.5), REPEAT."""
    s = s - 0.5
    t = t - 0.5
    fs = math.floor(s)
    ft = math.floor(t)
    ax = s - fs
    ay = t - ft
    x0 = int(fs) % w
    y0 = int(ft) % h
    x1 = (x0 + 1) % w
    y1 = (y0 + 1) % h
    i00 = off + y0 * w + x0
    i01 = off + y0 * w + x1
    i10 = off + y1 * w + x0
    i11 = off + y1 * w + x1
    bx = 1.0 - ax
    by = 1.0 - ay
    r = bilerp(texels[i00, 0], texels[i01, 0], texels[i10, 0], texels[i11, 0], ax, bx, ay, by)
    g = bilerp(texels[i00, 1], texels[i01, 1], texels[i10, 1], texels[i11, 1], ax, bx, ay, by)
    b = bilerp(texels[i00, 2], texels[i01, 2], texels[i10, 2], texels[i11, 2], ax, bx, ay, by)
    return r, g, b


@njit(cache=True, inline="always")
def _level_of_detail(mips, tex, st):
    """log2 of the larger screen-space footprint side in level-0 texels, clamped to the pyramid."""
    w0 = mips.width[tex, 0]
    h0 = mips.height[tex, 0]
    ddx = math.sqrt((st.dudx * w0) ** 2 + (st.dvdx * h0) ** 2)
    ddy = math.sqrt((st.dudy * w0) ** 2 + (st.dvdy * h0) ** 2)
    rho = max(ddx, ddy)
    lod = math.log2(rho) if rho > 1e-12 else 0.0
    top = mips.count[tex] - 1
    if lod < 0.0 or not (lod == lod):
        lod = 0.0
    if lod > top:
        lod = float(top)
    return lod, top


@njit(cache=True, inline="always")
def sample_trilinear(mips, tex, st):
    """Trilinear (mip-mapped) sample of texture `tex` at the TexCoord `st`; UVs are V-up, image
    row = (1 - v) * H."""
    lod, top = _level_of_detail(mips, tex, st)
    l0 = int(math.floor(lod))
    frac = lod - l0
    l1 = min(l0 + 1, top)
    t_up = 1.0 - st.v
    w = mips.width[tex, l0]
    h = mips.height[tex, l0]
    r, g, b = _bilinear(mips.texels, mips.offset[tex, l0], w, h, st.u * w, t_up * h)
    if frac > 0.0 and l1 != l0:
        w = mips.width[tex, l1]
        h = mips.height[tex, l1]
        r1, g1, b1 = _bilinear(mips.texels, mips.offset[tex, l1], w, h, st.u * w, t_up * h)
        r = r + frac * (r1 - r)
        g = g + frac * (g1 - g)
        b = b + frac * (b1 - b)
    return r, g, b
