"""The area-sampling lookups (compiled): the average of the specimen over a footprint, from the tables of
`bake.wood.pyramid`. Each takes the prefilter record (`bake.wood.prefilter.PrefilterArgs`) or the
table it reads; `bake.wood.prefilter.gather_filtered` picks one by the filter's id."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.wood.model import bilerp, bilinear_axis
from bake.wood.pyramid import BOX_SPAN, LEVEL_HEIGHT, LEVEL_OFFSET, LEVEL_WIDTH


@njit(cache=True, inline="always")
def _tap_level(pf, lv, u, v):
    """Bilinear tap (contract convention: pixel centres at i + 1/2, clamped) of pyramid level `lv`
    at level-0 coordinates (u, v)."""
    pyr, levels, scales = pf.pyr, pf.levels, pf.scales
    off = levels[lv, LEVEL_OFFSET]
    w = levels[lv, LEVEL_WIDTH]
    h = levels[lv, LEVEL_HEIGHT]
    i0, i1, fx = bilinear_axis(u * scales[lv, 0] - 0.5, w)
    j0, j1, fy = bilinear_axis(v * scales[lv, 1] - 0.5, h)
    gx = np.float32(1.0) - fx
    gy = np.float32(1.0) - fy
    a = off + j0 * w + i0
    b = off + j0 * w + i1
    c = off + j1 * w + i0
    d = off + j1 * w + i1
    r = bilerp(pyr[a, 0], pyr[b, 0], pyr[c, 0], pyr[d, 0], fx, gx, fy, gy)
    g = bilerp(pyr[a, 1], pyr[b, 1], pyr[c, 1], pyr[d, 1], fx, gx, fy, gy)
    bb = bilerp(pyr[a, 2], pyr[b, 2], pyr[c, 2], pyr[d, 2], fx, gx, fy, gy)
    return r, g, bb


@njit(cache=True)
def tap_trilinear(pf, u, v, width):
    """Mip lookup of a footprint `width` level-0 px wide: level log2(width) + pf.lod_bias, trilinear;
    below level 0 it is the contract's bilinear tap of the specimen itself."""
    bias = pf.lod_bias
    lod = bias
    if width > 1e-30:
        lod = math.log2(width) + bias
    else:
        lod = -1.0
    if lod <= 0.0:
        return _tap_level(pf, 0, u, v)
    top = pf.levels.shape[0] - 1
    l0 = int(math.floor(lod))
    if l0 >= top:
        return _tap_level(pf, top, u, v)
    f = np.float32(lod - l0)
    r0, g0, b0 = _tap_level(pf, l0, u, v)
    r1, g1, b1 = _tap_level(pf, l0 + 1, u, v)
    q = np.float32(1.0) - f
    return r0 * q + r1 * f, g0 * q + g1 * f, b0 * q + b1 * f


@njit(cache=True)
def tap_aniso(pf, u, v, au, av, bu, bv):
    """Anisotropic mip lookup of the parallelogram centre (u, v) + s a + t b, |s|, |t| <= 1: up to
    pf.max_taps trilinear taps spread evenly along the major axis, each as wide as what is left."""
    la = math.sqrt(au * au + av * av)
    lb = math.sqrt(bu * bu + bv * bv)
    if lb > la:
        au, av, bu, bv = bu, bv, au, av
        la, lb = lb, la
    major = 2.0 * la
    if major <= 1.0:                       # the whole footprint fits in a pixel: a bilinear tap
        return _tap_level(pf, 0, u, v)
    minor = 4.0 * abs(au * bv - av * bu) / major     # the parallelogram's width across the major axis
    n = int(math.ceil(major / max(minor, 1.0)))
    if n > pf.max_taps:
        n = pf.max_taps
    if n < 1:
        n = 1
    width = max(major / n, minor)
    r = np.float32(0.0)
    g = np.float32(0.0)
    b = np.float32(0.0)
    for k in range(n):
        s = 2.0 * ((k + 0.5) / n - 0.5)
        tr, tg, tb = tap_trilinear(pf, u + s * au, v + s * av, width)
        r += tr
        g += tg
        b += tb
    inv = np.float32(1.0 / n)
    return r * inv, g * inv, b * inv


class Corner(NamedTuple):
    """One corner coordinate of a box in the summed-area table: the lower table index, the upper one
    (clamped to the table) and the fraction between them."""

    lo: np.uint64
    hi: np.uint64
    frac: float


@njit(cache=True, inline="always")
def _sat_corner(x, last):
    """Corner coordinate x of the SAT (padded, inside the table) as a Corner; unsigned indices, so reads
    need no wrap-around checks."""
    x0 = math.floor(x)
    i0 = int(x0)
    return Corner(np.uint64(i0), np.uint64(min(i0 + 1, last)), x - x0)


@njit(cache=True, inline="always")
def _sat_row(sat, j, c, xa, xb):
    """The difference of table row j's x-interpolations at corners xb and xa (channel c)."""
    return ((sat[j, xb.lo, c] * (1.0 - xb.frac) + sat[j, xb.hi, c] * xb.frac)
            - (sat[j, xa.lo, c] * (1.0 - xa.frac) + sat[j, xa.hi, c] * xa.frac))


@njit(cache=True, inline="always")
def _sat_box(sat, c, xa, xb, ya, yb):
    """Channel c of the integral over [xa, xb) x [ya, yb) of the pixel image (corners `_sat_corner`): the
    SAT bilinearly interpolated at the four corners, i.e. per table row the difference of the
    x-interpolations at xb and xa, then the same in y (16 reads; equal to four bilinear corner lookups)."""
    h_ja = _sat_row(sat, ya.lo, c, xa, xb)
    h_ja1 = _sat_row(sat, ya.hi, c, xa, xb)
    h_jb = _sat_row(sat, yb.lo, c, xa, xb)
    h_jb1 = _sat_row(sat, yb.hi, c, xa, xb)
    return (h_jb * (1.0 - yb.frac) + h_jb1 * yb.frac) - (h_ja * (1.0 - ya.frac) + h_ja1 * ya.frac)


@njit(cache=True)
def tap_sat(sat, margin, u, v, hu, hv):
    """Average of the specimen over [u - hu, u + hu] x [v - hv, v + hv], half widths >= 1/2 px,
    borders clamped as the contract clamps (edge pixels extend outwards)."""
    w = sat.shape[1] - 1 - 2 * margin
    h = sat.shape[0] - 1 - 2 * margin
    lim = margin - 1.0
    hu = min(max(hu, 0.5), lim)
    hv = min(max(hv, 0.5), lim)
    if not (u > -0.5):
        u = -0.5
    elif u > w + 0.5:
        u = w + 0.5
    if not (v > -0.5):
        v = -0.5
    elif v > h + 0.5:
        v = h + 0.5
    xa = u - hu + margin
    xb = u + hu + margin
    ya = v - hv + margin
    yb = v + hv + margin
    lx = sat.shape[1] - 1
    ly = sat.shape[0] - 1
    ca = _sat_corner(xa, lx)
    cb = _sat_corner(xb, lx)
    ra = _sat_corner(ya, ly)
    rb = _sat_corner(yb, ly)
    inv = 1.0 / ((xb - xa) * (yb - ya))
    return (np.float32(_sat_box(sat, 0, ca, cb, ra, rb) * inv),
            np.float32(_sat_box(sat, 1, ca, cb, ra, rb) * inv),
            np.float32(_sat_box(sat, 2, ca, cb, ra, rb) * inv))


class Level(NamedTuple):
    """A pixel image inside a packed array: pixel (i, j) at row off + j stride + i, w x h pixels."""

    off: int
    stride: int
    w: int
    h: int


@njit(cache=True, inline="always")
def _box_sum(src, lvl, xa, xb, ya, yb):
    """Integral over [xa, xb) x [ya, yb) of the pixel image `lvl` (a Level) of src (pixel (i, j) covers
    [i, i+1) x [j, j+1); indices clamped, so edges extend outwards), rgb float32. Each row is the plain
    sum of its pixels less the cut-off parts of the first and last, and the same for the rows, so the
    inner loop is a straight sum (one set of weights per box, not per pixel)."""
    off, stride, w, h = lvl.off, lvl.stride, lvl.w, lvl.h
    i0 = int(math.floor(xa))
    i1 = int(math.ceil(xb))
    j0 = int(math.floor(ya))
    j1 = int(math.ceil(yb))
    ca = np.float32(xa - i0)          # parts of the first / last column (row) outside the box
    cb = np.float32(i1 - xb)
    da = np.float32(ya - j0)
    db = np.float32(j1 - yb)
    inside = i0 >= 0 and i1 <= w and j0 >= 0 and j1 <= h
    r = np.float32(0.0)
    g = np.float32(0.0)
    b = np.float32(0.0)
    fr = np.float32(0.0)
    fg = np.float32(0.0)
    fb = np.float32(0.0)
    rr = np.float32(0.0)
    gg = np.float32(0.0)
    bb = np.float32(0.0)
    for j in range(j0, j1):
        row = off + (j if inside else min(max(j, 0), h - 1)) * stride
        rr = np.float32(0.0)
        gg = np.float32(0.0)
        bb = np.float32(0.0)
        if inside:
            for i in range(row + i0, row + i1):
                rr += src[i, 0]
                gg += src[i, 1]
                bb += src[i, 2]
            pa = row + i0
            pb = row + i1 - 1
        else:
            for i in range(i0, i1):
                p = row + min(max(i, 0), w - 1)
                rr += src[p, 0]
                gg += src[p, 1]
                bb += src[p, 2]
            pa = row + min(max(i0, 0), w - 1)
            pb = row + min(max(i1 - 1, 0), w - 1)
        rr -= ca * src[pa, 0] + cb * src[pb, 0]
        gg -= ca * src[pa, 1] + cb * src[pb, 1]
        bb -= ca * src[pa, 2] + cb * src[pb, 2]
        if j == j0:
            fr, fg, fb = rr, gg, bb
        r += rr
        g += gg
        b += bb
    # the last row's sums are still in rr, gg, bb
    r -= da * fr + db * rr
    g -= da * fg + db * gg
    b -= da * fb + db * bb
    return r, g, b


@njit(cache=True)
def tap_box(base, pyr, rows, u, v, hu, hv):
    """Average of the specimen over [u - hu, u + hu] x [v - hv, v + hv] (half widths >= 1/2 px), the
    box integrated straight from the pixels (equal to `tap_sat`) while it spans <= BOX_SPAN px,
    else on the first 2 x 2 box level where it does (exact on the level's pixels; only its partly
    covered border pixels are averages). `base` = the prepared specimen (wood.model.prepare_specimen) as
    (P, 4) rows; `pyr`, `rows` from `build_box_levels`; boxes past the last level are clamped."""
    hu = max(hu, 0.5)
    hv = max(hv, 0.5)
    top = rows.shape[0] - 1
    lv = 0
    span = 2.0 * max(hu, hv)
    while span > BOX_SPAN and lv < top:
        span *= 0.5
        lv += 1
    sc = np.float32(0.5 ** lv)
    lim = np.float32(0.5 * BOX_SPAN) / sc
    hu = min(hu, lim)
    hv = min(hv, lim)
    w = rows[lv, LEVEL_WIDTH]
    h = rows[lv, LEVEL_HEIGHT]
    if lv == 0:   # prepared specimen: pixel (i, j) at row (j + 1) (W + 3) + i + 1
        lvl = Level(w + 4, w + 3, w, h)
        src = base
    else:
        lvl = Level(rows[lv, LEVEL_OFFSET], w, w, h)
        src = pyr
    w0 = rows[0, LEVEL_WIDTH]
    h0 = rows[0, LEVEL_HEIGHT]
    u = min(max(u, np.float32(-0.5)), np.float32(w0 + 0.5))   # the clamp of tap_sat: far outside, edges repeat
    v = min(max(v, np.float32(-0.5)), np.float32(h0 + 0.5))
    xa = (u - hu) * sc
    xb = (u + hu) * sc
    ya = (v - hv) * sc
    yb = (v + hv) * sc
    r, g, b = _box_sum(src, lvl, xa, xb, ya, yb)
    inv = np.float32(1.0 / ((xb - xa) * (yb - ya)))
    return r * inv, g * inv, b * inv
