"""The area-sampling filters' tables, built from the linear specimen once per bake: the mip pyramid
(filters trilinear and aniso), the summed-area table (sat) and the 2 x 2 box levels (box).

A level table (`build_pyramid`, `build_box_levels`) has one row per level, (offset of its first pixel in
the packed pixels, width, height), read by the column names below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bake.wood.footprint import MAX_HALF_PX

LEVEL_OFFSET, LEVEL_WIDTH, LEVEL_HEIGHT = 0, 1, 2   # the columns of a level table
DOWNSAMPLE = "tent"    # pyramid filter: "tent" = area average of the bilinear reconstruction, "box" = of the pixels
SAT_MARGIN = 64        # edge-replicated border of the summed-area table, px
BOX_SPAN = 8.0         # filter box: the widest box (px, either axis) integrated on a level before the next coarser


def _weights_1d(n_src: int, n_dst: int, kernel: str) -> tuple[np.ndarray, np.ndarray]:
    """Separable resampling weights: output pixel i covers [i s, (i+1) s) of the source (s = n_src/n_dst),
    and gets the exact area average of the source's reconstruction there: the pixels themselves
    ("box") or their bilinear interpolant ("tent"), clamped at the borders. Returns (index (n_dst, K), weight)."""
    s = n_src / n_dst
    k_extra = 1 if kernel == "tent" else 0
    taps = int(math.ceil(s)) + 2 + 2 * k_extra
    idx = np.zeros((n_dst, taps), np.int64)
    wts = np.zeros((n_dst, taps), np.float64)
    for i in range(n_dst):
        a, b = i * s, (i + 1) * s
        first = int(math.floor(a)) - 1 - k_extra
        for t in range(taps):
            k = first + t
            if kernel == "box":       # pixel k covers [k, k+1)
                w = max(0.0, min(b, k + 1.0) - max(a, float(k)))
            else:                     # tent centred at k + 1/2, half width 1: integral over [a, b]
                w = _tent_integral(b - (k + 0.5)) - _tent_integral(a - (k + 0.5))
            idx[i, t] = min(max(k, 0), n_src - 1)
            wts[i, t] = w
        wts[i] /= wts[i].sum()
    return idx, wts


def _tent_integral(x: float) -> float:
    """Antiderivative of the unit tent max(0, 1 - |x|), zero at x = -inf."""
    if x <= -1.0:
        return 0.0
    if x <= 0.0:
        return 0.5 * (1.0 + x) ** 2
    if x <= 1.0:
        return 1.0 - 0.5 * (1.0 - x) ** 2
    return 1.0


@njit(cache=True)
def _apply_weights(img, iy, wy, ix, wx):
    """out[j, i] = sum_a sum_b wy[j, a] wx[i, b] img[iy[j, a], ix[i, b]] (separable, rows first)."""
    h = img.shape[0]
    tmp = np.zeros((h, ix.shape[0], 3), np.float32)
    for j in range(h):
        for i in range(ix.shape[0]):
            r = 0.0
            g = 0.0
            b = 0.0
            for t in range(ix.shape[1]):
                w = wx[i, t]
                if w != 0.0:
                    k = ix[i, t]
                    r += w * img[j, k, 0]
                    g += w * img[j, k, 1]
                    b += w * img[j, k, 2]
            tmp[j, i, 0] = r
            tmp[j, i, 1] = g
            tmp[j, i, 2] = b
    out = np.zeros((iy.shape[0], ix.shape[0], 3), np.float32)
    for j in range(iy.shape[0]):
        for t in range(iy.shape[1]):
            w = np.float32(wy[j, t])
            if w != 0.0:
                k = iy[j, t]
                for i in range(ix.shape[0]):
                    out[j, i, 0] += w * tmp[k, i, 0]
                    out[j, i, 1] += w * tmp[k, i, 1]
                    out[j, i, 2] += w * tmp[k, i, 2]
    return out


def _resample(img: np.ndarray, w_dst: int, h_dst: int, kernel: str) -> np.ndarray:
    ix, wx = _weights_1d(img.shape[1], w_dst, kernel)
    iy, wy = _weights_1d(img.shape[0], h_dst, kernel)
    return _apply_weights(img, iy, wy, ix, wx)


def build_pyramid(spec: np.ndarray, kernel: str = DOWNSAMPLE):
    """Mip pyramid of the linear specimen (H, W, 3), row 0 = bottom, down to 1 x 1.

    Each level halves (rounding up, so no pixel is dropped at odd sizes) and holds the exact
    area average over its pixels of the level below's reconstruction. Returns (pixels (P, 3)
    float32, all levels packed, the level table (L, 3) int64, scales (L, 2) float64: level px per
    level-0 px in u and v).
    """
    spec = np.ascontiguousarray(spec, dtype=np.float32)
    lv = [spec]
    while lv[-1].shape[0] > 1 or lv[-1].shape[1] > 1:
        h, w = lv[-1].shape[:2]
        lv.append(_resample(lv[-1], (w + 1) // 2, (h + 1) // 2, kernel))
    h0, w0 = spec.shape[:2]
    levels = _level_table([(img.shape[1], img.shape[0]) for img in lv])
    scales = np.zeros((len(lv), 2), np.float64)
    for i, img in enumerate(lv):
        scales[i] = (img.shape[1] / w0, img.shape[0] / h0)
    pyr = np.concatenate([img.reshape(-1, 3) for img in lv], axis=0)
    return np.ascontiguousarray(pyr), levels, scales


def _level_table(sizes: list) -> np.ndarray:
    """The level table of levels of `sizes` (width, height), packed one after the other from offset 0."""
    levels = np.zeros((len(sizes), 3), np.int64)
    off = 0
    for i, (w, h) in enumerate(sizes):
        levels[i, LEVEL_OFFSET] = off
        levels[i, LEVEL_WIDTH] = w
        levels[i, LEVEL_HEIGHT] = h
        off += w * h
    return levels


def build_sat(spec: np.ndarray, margin: int = SAT_MARGIN) -> np.ndarray:
    """Summed-area table (float64) of the specimen padded by `margin` edge-replicated px:
    S[j, i] = sum of padded pixels [0, i) x [0, j); shape (H + 2m + 1, W + 2m + 1, 4), channel 3 unused."""
    return _sat(np.ascontiguousarray(spec, dtype=np.float32), margin)


@njit(cache=True)
def _sat(spec, m):
    h, w = spec.shape[:2]
    s = np.zeros((h + 2 * m + 1, w + 2 * m + 1, 4), np.float64)
    for j in range(h + 2 * m):
        jj = min(max(j - m, 0), h - 1)
        for c in range(3):
            run = 0.0
            for i in range(w + 2 * m):
                ii = min(max(i - m, 0), w - 1)
                run += spec[jj, ii, c]
                s[j + 1, i + 1, c] = s[j, i + 1, c] + run
    return s


def box_levels_needed(max_half: float) -> int:
    """Coarse levels filter box needs so a box of half width `max_half` spans <= BOX_SPAN px on one."""
    span = 2.0 * min(max(float(max_half), 0.0), MAX_HALF_PX)
    return max(0, int(math.ceil(math.log2(span / BOX_SPAN)))) if span > BOX_SPAN else 0


def build_box_levels(spec: np.ndarray, nlev: int):
    """Levels 1..nlev of a 2 x 2 box pyramid of the linear specimen (H, W, 3): level l pixel (i, j)
    is the mean of level l-1 pixels 2i, 2i+1 x 2j, 2j+1 (clamped at the far edge), so it covers
    exactly [i 2^l, (i+1) 2^l) x [j 2^l, (j+1) 2^l) of level 0 with edges replicated. Returns
    (pixels (P, 4) float32 packed, the level table (nlev + 1, 3) int64; row 0 is level 0, which the
    kernel reads from the prepared specimen itself, at offset 0 of the coarse levels' pixels)."""
    spec = np.ascontiguousarray(spec[..., :3], dtype=np.float32)
    h, w = spec.shape[:2]
    rows = np.zeros((nlev + 1, 3), np.int64)
    rows[0, LEVEL_WIDTH], rows[0, LEVEL_HEIGHT] = w, h
    sizes = []
    for _ in range(nlev):
        w, h = (w + 1) // 2, (h + 1) // 2
        sizes.append((w, h))
    rows[1:] = _level_table(sizes)
    off = sum(w * h for w, h in sizes)
    pyr = np.zeros((max(off, 1), 4), np.float32)
    if nlev > 0:
        _box_levels(spec, pyr, rows)
    return pyr, rows


@njit(cache=True)
def _box_levels(spec, pyr, rows):
    for lv in range(1, rows.shape[0]):
        off, w, h = rows[lv, LEVEL_OFFSET], rows[lv, LEVEL_WIDTH], rows[lv, LEVEL_HEIGHT]
        poff, pw, ph = rows[lv - 1, LEVEL_OFFSET], rows[lv - 1, LEVEL_WIDTH], rows[lv - 1, LEVEL_HEIGHT]
        for j in range(h):
            ja = 2 * j
            jb = min(2 * j + 1, ph - 1)
            for i in range(w):
                ia = 2 * i
                ib = min(2 * i + 1, pw - 1)
                for c in range(3):
                    if lv == 1:
                        t = spec[ja, ia, c] + spec[ja, ib, c] + spec[jb, ia, c] + spec[jb, ib, c]
                    else:
                        t = (pyr[poff + ja * pw + ia, c] + pyr[poff + ja * pw + ib, c]
                             + pyr[poff + jb * pw + ia, c] + pyr[poff + jb * pw + ib, c])
                    pyr[off + j * w + i, c] = np.float32(0.25) * t
