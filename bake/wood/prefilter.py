"""Area sampling (the paper's section 4.2): footprint-aware prefiltered specimen lookups.

Each of a texel's N x N sub-samples stands for its cell (1/N x 1/N texel). `footprint` carries
that cell's extent in texture space (the triangle's texel->3D Jacobian dX/dx, dX/dy, halved and
scaled by 1/N) through the derivatives of the mapping (eq. 1-6) to the two half-lookups
(u1, v), (u2, v): a parallelogram in specimen pixels, given by two half-axis vectors, plus a
corrected ring radius (`footprint_row` is the kernel's batched float32 form). `gather_filtered`
then returns the solid-texture colour with each half-lookup replaced by the average of the specimen over its footprint, found from

- ``trilinear``: a mip pyramid of the linear specimen and trilinear selection by the footprint's
  major width;
- ``aniso``: the same pyramid, up to `MAX_ANISO` trilinear taps spread along the major axis, each
  selected by the width left per tap (the minor width or major / taps);
- ``sat``: a summed-area table (float64), the exact average over the footprint's bounding
  rectangle, widened to at least 1 px (a 1 px box over the pixel image *is* the contract's
  bilinear lookup, so small footprints reproduce the contract);
- ``box`` (the default): a box with the footprint parallelogram's second moments (half widths
  sqrt(a^2 + b^2) per axis), integrated straight from the pixels while it spans <= BOX_SPAN px
  (the same sum the SAT gives, without building a table), else on a 2 x 2 box pyramid level,
  built only as deep as `footprint_bound` says the bake needs. Because these boxes integrate a
  cell whole, grids of up to 4 x 4 sub-samples whose cells span >= 1 px are merged 2 x 2
  (`sub_grid`): the same area at a quarter of the lookups.

``none`` is the contract's point sample, bit for bit (the baker does not call this module then).
The baker uses `footprint_row` after its pass 1 (`wood.wood_coords`) and `gather_filtered` in
place of `wood.wood_gather_one`.

Mapping derivatives. rho = r (1 + eta(theta)); with c = (x, y) / r and sg = sign(y),
d rho / dx = (1 + eta) c_x - eta'(theta) sg c_y, d rho / dy = (1 + eta) c_y + eta' sg c_x
(r dtheta is bounded, so this gradient is bounded everywhere, even where the perturbation bends
rings; it jumps across y = 0 where theta = atan2(|y|, x) folds). What is unbounded near r = 0
is the curvature of the rings, so the radial extent is taken as an interval, not a linearisation:
r is convex, so rho_c - e (e = |grad . hx| + |grad . hy|) bounds it from below and it is folded
at 0 (a cell over the pith reads [0, rho_c + e], not a patch across the centre line); the rings'
bending adds up to (1 + eta) min(t^2 / 2r, t) above (t = the cell's tangential half extent),
which is the exact second-order growth far from the pith and the exact bound at it. The lookup
uses the interval's midpoint and half width (clamped to `MAX_HALF_PX`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.wood.model import MODE_PERTURBED, MODE_REVOLVE, bilerp, ring_table, shape_eta, sin32

FILTERS = ("none", "trilinear", "aniso", "sat", "box")
DEFAULT_FILTER = "box"       # best PSNR at 1-64 samples of the measured filters, and the cheapest (benchmarks/aliasing.py)
FILTER_NONE, FILTER_TRILINEAR, FILTER_ANISO, FILTER_SAT, FILTER_BOX = 0, 1, 2, 3, 4
BOX_CELL_PX = 1.0      # filter box: sub-sample cells of at least this (texture px) merge 2 x 2
BOX_MERGE_N = 4        # ... on grids of up to this many sub-samples per axis
BOX_SPAN = 8.0         # filter box: the widest box (px, either axis) integrated on a level before the next coarser
MAX_ANISO = 8          # taps along the major axis (filter aniso)
SAT_MARGIN = 64        # edge-replicated border of the summed-area table, px
MAX_HALF_PX = 4096.0   # footprint half-widths are clamped to this (specimen px)
LOD_BIAS = 0.0         # added to log2(width) when picking mip levels (measured: see benchmarks/aliasing.py)
DOWNSAMPLE = "tent"    # pyramid filter: "tent" = area average of the bilinear reconstruction, "box" = of the pixels


SAT_MAX_PIXELS = 40 * 1024 * 1024   # larger specimens (eq. 7 enlargements) use aniso instead: 32 bytes/px

# ----------------------------------------------------------------------------- construction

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
    float32, all levels packed, levels (L, 3) int64 rows (offset, width, height), scales (L, 2)
    float64: level px per level-0 px in u and v).
    """
    spec = np.ascontiguousarray(spec, dtype=np.float32)
    lv = [spec]
    while lv[-1].shape[0] > 1 or lv[-1].shape[1] > 1:
        h, w = lv[-1].shape[:2]
        lv.append(_resample(lv[-1], (w + 1) // 2, (h + 1) // 2, kernel))
    h0, w0 = spec.shape[:2]
    levels = np.zeros((len(lv), 3), np.int64)
    scales = np.zeros((len(lv), 2), np.float64)
    off = 0
    for i, img in enumerate(lv):
        levels[i] = (off, img.shape[1], img.shape[0])
        scales[i] = (img.shape[1] / w0, img.shape[0] / h0)
        off += img.shape[0] * img.shape[1]
    pyr = np.concatenate([img.reshape(-1, 3) for img in lv], axis=0)
    return np.ascontiguousarray(pyr), levels, scales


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
    (pixels (P, 4) float32 packed, rows (nlev + 1, 3) int64 (offset, width, height); row 0 is
    level 0, which the kernel reads from the prepared specimen itself)."""
    spec = np.ascontiguousarray(spec[..., :3], dtype=np.float32)
    h, w = spec.shape[:2]
    rows = np.zeros((nlev + 1, 3), np.int64)
    rows[0] = (0, w, h)
    off = 0
    for lv in range(1, nlev + 1):
        w, h = (w + 1) // 2, (h + 1) // 2
        rows[lv] = (off, w, h)
        off += w * h
    pyr = np.zeros((max(off, 1), 4), np.float32)
    if nlev > 0:
        _box_levels(spec, pyr, rows)
    return pyr, rows


@njit(cache=True)
def _box_levels(spec, pyr, rows):
    for lv in range(1, rows.shape[0]):
        off, w, h = rows[lv, 0], rows[lv, 1], rows[lv, 2]
        poff, pw, ph = rows[lv - 1, 0], rows[lv - 1, 1], rows[lv - 1, 2]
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


def footprint_gain(amps: np.ndarray, freqs: np.ndarray) -> tuple[float, float]:
    """(G, K): bounds of the mapping for `footprint_row`'s half widths. |grad rho| <= G = 1 + sum|A|
    + sum|A alpha| (tabulated disc shapes: max |eta| + max |eta'|) and 1 + eta <= K, so a cell with
    half extents hx, hy (c = |hx| + |hy|) at radius r has a radial half width <= G c + bend / 2,
    bend <= K min(c^2 / 2r, c) (the rings' bending), and a v half width <= c."""
    amps = np.asarray(amps, np.float64)
    freqs = np.asarray(freqs, np.float64)
    if ring_table.py_func(amps, freqs):        # disc table: eta(phi) at len(amps) steps over 2 pi
        k1 = 1.0 + float(np.max(np.abs(amps)))
        slope = float(np.max(np.abs(np.diff(np.append(amps, amps[:1]))))) * len(amps) / (2.0 * math.pi)
    else:
        k1 = 1.0 + float(np.sum(np.abs(amps[:len(freqs)])))
        slope = float(np.sum(np.abs(amps[:len(freqs)] * freqs)))
    return (k1 + slope) * 1.01, k1 * 1.01


def sub_grid(geom: np.ndarray, n: int, name: str) -> np.ndarray:
    """Sub-samples per axis of a texel owned by each triangle of `geom` (raster.triangle_setup),
    (F,) int32: n, except under filter box, where grids of up to BOX_MERGE_N per axis whose cells
    already span >= BOX_CELL_PX texture px take (n+1)//2. The boxes integrate each merged cell
    whole, which the finer cells only repeated at 4x the lookups (benchmarks/aliasing.py: box at
    16 samples merges to 2 x 2 and still beats plain 16; 8 x 8 grids are kept, because merged
    they fell below plain 64)."""
    sub = np.full(len(geom), n, np.int32)
    if name == "box" and n <= BOX_MERGE_N:
        j = np.minimum(np.linalg.norm(geom[:, 5:8], axis=1), np.linalg.norm(geom[:, 8:11], axis=1))
        sub[j >= BOX_CELL_PX * n] = (n + 1) // 2
    return sub


def footprint_bound(geom: np.ndarray, sub: np.ndarray, amps: np.ndarray, freqs: np.ndarray) -> float:
    """An upper bound (px) of every sub-sample footprint half width for triangles `geom`
    (raster.triangle_setup) cut into `sub` x `sub` cells per texel (`sub_grid`)."""
    if len(geom) == 0:
        return 0.0
    hx = np.linalg.norm(geom[:, 5:8], axis=1)
    hy = np.linalg.norm(geom[:, 8:11], axis=1)
    cell = float(np.max((hx + hy) / (2.0 * np.asarray(sub))))
    g, k = footprint_gain(amps, freqs)
    return cell * (g + 0.5 * k) + 1.0


class PrefilterArgs(NamedTuple):
    """A prefilter as the compiled lookups read it (`Prefilter.args`)."""

    fid: int                 # FILTERS index (0 = point samples)
    pyr: np.ndarray          # packed pyramid / box levels (rows of rgb)
    levels: np.ndarray       # per level (row offset, width, height)
    scales: np.ndarray       # per level (x, y) scale from level-0 px
    sat: np.ndarray          # summed-area table (filter sat)
    lod_bias: float
    max_taps: int            # anisotropic taps at most
    sat_margin: int
    gain: float              # footprint_gain G (0: unknown): bounds of the footprints
    bend: float              # footprint_gain K


@dataclass
class Prefilter:
    """Everything the kernel needs for one filter: id, packed pyramid, level table, SAT, params."""

    name: str
    fid: int
    pyr: np.ndarray
    levels: np.ndarray
    scales: np.ndarray
    sat: np.ndarray
    params: np.ndarray    # (lod bias, max aniso taps, SAT margin, footprint_gain G, K)

    def args(self) -> PrefilterArgs:
        p = self.params
        return PrefilterArgs(self.fid, self.pyr, self.levels, self.scales, self.sat, float(p[0]), int(p[1]),
                             int(p[2]), float(p[3]), float(p[4]))


def prepare(name: str, spec: np.ndarray, lod_bias: float = LOD_BIAS, max_aniso: int = MAX_ANISO,
            downsample: str = DOWNSAMPLE, max_half: float = MAX_HALF_PX,
            gain: tuple[float, float] = (0.0, 0.0)) -> Prefilter:
    """Build the tables filter `name` needs from the linear specimen (dummies for the others).
    `max_half` bounds the footprints' half widths in px (`footprint_bound`): filter box builds
    only the coarse levels such boxes need, so a bake of small footprints builds no table at all.
    `gain` (`footprint_gain`, 0 = unknown) lets the baker skip the footprint pass for rows whose
    cells are all certain to stay under the 1 px box that equals the plain tap (sat, box)."""
    if name not in FILTERS:
        raise ValueError(f"unknown filter {name!r}: use one of {', '.join(FILTERS)}")
    h, w = spec.shape[:2]
    if name == "sat" and (h + 2 * SAT_MARGIN + 1) * (w + 2 * SAT_MARGIN + 1) > SAT_MAX_PIXELS:
        name = "aniso"      # a float64 table of 32 bytes/px would not fit comfortably; the pyramid takes 16
    fid = FILTERS.index(name)
    pyr = np.zeros((1, 3), np.float32)
    levels = np.zeros((1, 3), np.int64)
    levels[0] = (0, 1, 1)
    scales = np.ones((1, 2), np.float64)
    sat = np.zeros((2, 2, 4), np.float64)
    if fid in (FILTER_TRILINEAR, FILTER_ANISO):
        pyr, levels, scales = build_pyramid(spec, downsample)
    elif fid == FILTER_SAT:
        sat = build_sat(spec)
    elif fid == FILTER_BOX:
        pyr, levels = build_box_levels(spec, box_levels_needed(max_half))
    g, k = gain if fid in (FILTER_SAT, FILTER_BOX) else (0.0, 0.0)
    params = np.array([lod_bias, max_aniso, SAT_MARGIN, g, k], np.float64)
    return Prefilter(name, fid, pyr, levels, scales, sat, params)


def no_prefilter() -> Prefilter:
    return prepare("none", np.zeros((1, 1, 3), np.float32))


# ----------------------------------------------------------------------------- compiled lookups

@njit(cache=True, inline="always")
def footprint(x, y, hx0, hx1, hx2, hy0, hy1, hy2, amps, freqs, nterm):
    """Footprint of a sub-sample cell at texture point (x, y, .) with half-extent vectors hx, hy.

    Returns (rho_m, du_x, du_y, dv_x, dv_y): the ring radius to look up (the midpoint of the
    cell's radius interval) and the half-axis vectors (du, dv) of the footprint of (u2, v)
    (those of (u1, v) have du negated).
    """
    r = math.sqrt(x * x + y * y)
    theta = math.atan2(abs(y), x)
    eta = 0.0
    deta = 0.0
    if nterm > 0 and ring_table(amps, freqs):   # tabulated ring shape (disc, wood.shape_eta): eta(phi), phi =
        e, de = shape_eta(x, y, amps)        # atan2(y, x); deta * sg below then gives d eta / d phi
        eta = float(e)
        deta = float(de) * (1.0 if y >= 0.0 else -1.0)
    else:
        for i in range(nterm):
            eta += amps[i] * math.sin(freqs[i] * theta)
            deta += amps[i] * freqs[i] * math.cos(freqs[i] * theta)
    k1 = 1.0 + eta
    rho = r * k1
    if r > 1e-9:
        cx = x / r
        cy = y / r
        sg = 1.0 if y >= 0.0 else -1.0
        gx = k1 * cx - deta * sg * cy
        gy = k1 * cy + deta * sg * cx
        dux = gx * hx0 + gy * hx1
        duy = gx * hy0 + gy * hy1
        t = abs(cx * hx1 - cy * hx0) + abs(cx * hy1 - cy * hy0)
        bend = k1 * min(t * t / (2.0 * r), t)
    else:                                   # on the pith: every direction is radial
        dux = k1 * math.sqrt(hx0 * hx0 + hx1 * hx1)
        duy = k1 * math.sqrt(hy0 * hy0 + hy1 * hy1)
        bend = 0.0
    e = abs(dux) + abs(duy)
    lo = max(rho - e, 0.0)
    hi = rho + e + bend
    rho_m = 0.5 * (lo + hi)
    hw = min(0.5 * (hi - lo), MAX_HALF_PX)
    if e > 1e-12:
        s = hw / e
        dux *= s
        duy *= s
    else:
        dux = hw
        duy = 0.0
    dvx = max(min(hx2, MAX_HALF_PX), -MAX_HALF_PX)
    dvy = max(min(hy2, MAX_HALF_PX), -MAX_HALF_PX)
    return rho_m, dux, duy, dvx, dvy


@njit(cache=True, inline="always")
def _tap_level(pyr, levels, scales, lv, u, v):
    """Bilinear tap (contract convention: pixel centres at i + 1/2, clamped) of pyramid level `lv`
    at level-0 coordinates (u, v)."""
    off = levels[lv, 0]
    w = levels[lv, 1]
    h = levels[lv, 2]
    x = u * scales[lv, 0] - 0.5
    y = v * scales[lv, 1] - 0.5
    if not (x > -1.0):
        x = -1.0
    elif x > w:
        x = float(w)
    if not (y > -1.0):
        y = -1.0
    elif y > h:
        y = float(h)
    x0 = math.floor(x)
    y0 = math.floor(y)
    fx = np.float32(x - x0)
    fy = np.float32(y - y0)
    i0 = int(x0)
    j0 = int(y0)
    i1 = min(max(i0 + 1, 0), w - 1)
    j1 = min(max(j0 + 1, 0), h - 1)
    i0 = min(max(i0, 0), w - 1)
    j0 = min(max(j0, 0), h - 1)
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
def tap_trilinear(pyr, levels, scales, u, v, width, bias):
    """Mip lookup of a footprint `width` level-0 px wide: level log2(width) + bias, trilinear;
    below level 0 it is the contract's bilinear tap of the specimen itself."""
    lod = bias
    if width > 1e-30:
        lod = math.log2(width) + bias
    else:
        lod = -1.0
    if lod <= 0.0:
        return _tap_level(pyr, levels, scales, 0, u, v)
    top = levels.shape[0] - 1
    l0 = int(math.floor(lod))
    if l0 >= top:
        return _tap_level(pyr, levels, scales, top, u, v)
    f = np.float32(lod - l0)
    r0, g0, b0 = _tap_level(pyr, levels, scales, l0, u, v)
    r1, g1, b1 = _tap_level(pyr, levels, scales, l0 + 1, u, v)
    q = np.float32(1.0) - f
    return r0 * q + r1 * f, g0 * q + g1 * f, b0 * q + b1 * f


@njit(cache=True)
def tap_aniso(pyr, levels, scales, u, v, au, av, bu, bv, bias, max_taps):
    """Anisotropic mip lookup of the parallelogram centre (u, v) + s a + t b, |s|, |t| <= 1: up to
    `max_taps` trilinear taps spread evenly along the major axis, each as wide as what is left."""
    la = math.sqrt(au * au + av * av)
    lb = math.sqrt(bu * bu + bv * bv)
    if lb > la:
        au, av, bu, bv = bu, bv, au, av
        la, lb = lb, la
    major = 2.0 * la
    if major <= 1.0:                       # the whole footprint fits in a pixel: a bilinear tap
        return _tap_level(pyr, levels, scales, 0, u, v)
    minor = 4.0 * abs(au * bv - av * bu) / major     # the parallelogram's width across the major axis
    n = int(math.ceil(major / max(minor, 1.0)))
    if n > max_taps:
        n = max_taps
    if n < 1:
        n = 1
    width = max(major / n, minor)
    r = np.float32(0.0)
    g = np.float32(0.0)
    b = np.float32(0.0)
    for k in range(n):
        s = 2.0 * ((k + 0.5) / n - 0.5)
        tr, tg, tb = tap_trilinear(pyr, levels, scales, u + s * au, v + s * av, width, bias)
        r += tr
        g += tg
        b += tb
    inv = np.float32(1.0 / n)
    return r * inv, g * inv, b * inv


@njit(cache=True, inline="always")
def _sat_corner(x, last):
    """Corner coordinate x of the SAT (padded, inside the table) as (lower index, upper index
    clamped to `last`, fraction); unsigned indices, so reads need no wrap-around checks."""
    x0 = math.floor(x)
    i0 = int(x0)
    return np.uint64(i0), np.uint64(min(i0 + 1, last)), x - x0


@njit(cache=True, inline="always")
def _sat_box(sat, c, ia, ia1, fa, ib, ib1, fb, ja, ja1, ga, jb, jb1, gb):
    """Channel c of the integral over [xa, xb) x [ya, yb) of the pixel image: the SAT bilinearly
    interpolated at the four corners, i.e. per table row the difference of the x-interpolations
    at xb and xa, then the same in y (16 reads; equal to four bilinear corner lookups)."""
    qa = 1.0 - fa
    qb = 1.0 - fb
    h_ja = (sat[ja, ib, c] * qb + sat[ja, ib1, c] * fb) - (sat[ja, ia, c] * qa + sat[ja, ia1, c] * fa)
    h_ja1 = (sat[ja1, ib, c] * qb + sat[ja1, ib1, c] * fb) - (sat[ja1, ia, c] * qa + sat[ja1, ia1, c] * fa)
    h_jb = (sat[jb, ib, c] * qb + sat[jb, ib1, c] * fb) - (sat[jb, ia, c] * qa + sat[jb, ia1, c] * fa)
    h_jb1 = (sat[jb1, ib, c] * qb + sat[jb1, ib1, c] * fb) - (sat[jb1, ia, c] * qa + sat[jb1, ia1, c] * fa)
    return (h_jb * (1.0 - gb) + h_jb1 * gb) - (h_ja * (1.0 - ga) + h_ja1 * ga)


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
    ia, ia1, fa = _sat_corner(xa, lx)
    ib, ib1, fb = _sat_corner(xb, lx)
    ja, ja1, ga = _sat_corner(ya, ly)
    jb, jb1, gb = _sat_corner(yb, ly)
    inv = 1.0 / ((xb - xa) * (yb - ya))
    return (np.float32(_sat_box(sat, 0, ia, ia1, fa, ib, ib1, fb, ja, ja1, ga, jb, jb1, gb) * inv),
            np.float32(_sat_box(sat, 1, ia, ia1, fa, ib, ib1, fb, ja, ja1, ga, jb, jb1, gb) * inv),
            np.float32(_sat_box(sat, 2, ia, ia1, fa, ib, ib1, fb, ja, ja1, ga, jb, jb1, gb) * inv))


@njit(cache=True, inline="always")
def _box_sum(src, off, stride, w, h, xa, xb, ya, yb):
    """Integral over [xa, xb) x [ya, yb) of the pixel image src[off + j stride + i] (pixel (i, j)
    covers [i, i+1) x [j, j+1); indices clamped, so edges extend outwards), rgb float32. Each row
    is the plain sum of its pixels less the cut-off parts of the first and last, and the same for
    the rows, so the inner loop is a straight sum (one set of weights per box, not per pixel)."""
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
    covered border pixels are averages). `base` = the prepared specimen (wood.prepare_specimen) as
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
    w = rows[lv, 1]
    h = rows[lv, 2]
    if lv == 0:   # prepared specimen: pixel (i, j) at row (j + 1) (W + 3) + i + 1
        stride = w + 3
        off = stride + 1
        src = base
    else:
        stride = w
        off = rows[lv, 0]
        src = pyr
    w0 = rows[0, 1]
    h0 = rows[0, 2]
    u = min(max(u, np.float32(-0.5)), np.float32(w0 + 0.5))   # the clamp of tap_sat: far outside, edges repeat
    v = min(max(v, np.float32(-0.5)), np.float32(h0 + 0.5))
    xa = (u - hu) * sc
    xb = (u + hu) * sc
    ya = (v - hv) * sc
    yb = (v + hv) * sc
    r, g, b = _box_sum(src, off, stride, w, h, xa, xb, ya, yb)
    inv = np.float32(1.0 / ((xb - xa) * (yb - ya)))
    return r * inv, g * inv, b * inv


@njit(cache=True)
def _filtered_tap(pf, u, v, au, av, bu, bv, base):
    """Filter pf.fid's average of the specimen over the parallelogram (u, v) + s a + t b, |s|, |t| <= 1."""
    fid, pyr, levels, scales, sat = pf.fid, pf.pyr, pf.levels, pf.scales, pf.sat
    if fid == FILTER_TRILINEAR:
        la = au * au + av * av
        lb = bu * bu + bv * bv
        return tap_trilinear(pyr, levels, scales, u, v, 2.0 * math.sqrt(max(la, lb)), pf.lod_bias)
    if fid == FILTER_ANISO:
        return tap_aniso(pyr, levels, scales, u, v, au, av, bu, bv, pf.lod_bias, pf.max_taps)
    if fid == FILTER_BOX:
        # a box of the parallelogram's second moments: half widths sqrt(a^2 + b^2) per axis (its
        # bounding box, as sat takes, has up to twice the variance; README, Area sampling compares them)
        return tap_box(base, pyr, levels, u, v, math.sqrt(au * au + bu * bu), math.sqrt(av * av + bv * bv))
    return tap_sat(sat, pf.sat_margin, u, v, abs(au) + abs(bu), abs(av) + abs(bv))


_F0, _F05, _F1, _F2 = np.float32(0.0), np.float32(0.5), np.float32(1.0), np.float32(2.0)
_PI32 = np.float32(math.pi)
_HALF_PI32 = np.float32(math.pi / 2)
_TINY = np.float32(1e-6)
_MAXH = np.float32(MAX_HALF_PX)


@njit(cache=True, inline="always", error_model="numpy")
def _cos32(phi):
    """float32 cos as wood.sin32 of phi + pi/2 (branch-free, vectorises)."""
    return sin32(phi + _HALF_PI32)


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def footprint_row(px, py, tri, a, m, geom, centre_u, mode, amps, freqs, u1, u2, wt, fp):
    """Pass 1b of the baker, for prefiltered bakes (float32, the same mathematics as `footprint`):
    for sub-samples a..m-1 at texture points (px, py, .) owned by triangles `tri`, with pass 1's
    u1, u2 and wt = theta / pi, move u1, u2 to the footprint-corrected lookups uc -/+ rho_m and
    write the footprint half-axes du_x, du_y, dv_x, dv_y of (u2, v) into fp[0:4, s] (fp[4] is
    scratch). The cell's half extents are fp[5, s] (= 1 / 2n for n x n cells per texel) times
    dX/dx and dX/dy of its own triangle (geom[t, 5:11]). Split into straight loops (eta' per term, then the rest) so LLVM vectorises."""
    table = mode == MODE_PERTURBED and ring_table(amps, freqs)   # tabulated ring shape (disc)
    nterm = freqs.shape[0] if mode == MODE_PERTURBED else 0
    deta = fp[4]
    for s in range(a, m):
        deta[s] = _F0
    if table:     # disc (wood.shape_eta): d eta / d phi at phi = atan2(y, x); * sg undoes the fold below
        for s in range(a, m):
            deta[s] = shape_eta(px[s], py[s], amps)[1] * (_F1 if py[s] >= _F0 else -_F1)
    else:
        for i in range(nterm):
            af = amps[i] * freqs[i]
            f = freqs[i] * _PI32
            for s in range(a, m):
                deta[s] += af * _cos32(f * wt[s])
    for s in range(a, m):
        t = np.uint64(tri[s])
        hh = fp[5, s]
        x = px[s]
        y = py[s]
        hx0 = np.float32(geom[t, 5] * hh)
        hx1 = np.float32(geom[t, 6] * hh)
        hy0 = np.float32(geom[t, 8] * hh)
        hy1 = np.float32(geom[t, 9] * hh)
        rho = _F05 * (u2[s] - u1[s])                      # r (1 + eta), from pass 1
        r = math.sqrt(x * x + y * y)
        de = deta[s]
        near = not (r > _TINY)
        rs = _TINY if near else r
        k1 = _F1 if near else rho / rs
        cx = x / rs
        cy = y / rs
        sg = _F1 if y >= _F0 else -_F1
        gx = k1 * cx - de * sg * cy
        gy = k1 * cy + de * sg * cx
        dux = gx * hx0 + gy * hx1
        duy = gx * hy0 + gy * hy1
        tt = abs(cx * hx1 - cy * hx0) + abs(cx * hy1 - cy * hy0)
        bend = k1 * min(tt * tt / (_F2 * rs), tt)
        dux = math.sqrt(hx0 * hx0 + hx1 * hx1) if near else dux   # on the pith: every direction is radial
        duy = math.sqrt(hy0 * hy0 + hy1 * hy1) if near else duy
        bend = _F0 if near else bend
        e = abs(dux) + abs(duy)
        lo = max(rho - e, _F0)
        hw = min(_F05 * (rho + e + bend - lo), _MAXH)
        delta = _F05 * (bend + max(e - rho, _F0))         # rho_m - rho
        u1[s] = u1[s] - delta
        u2[s] = u2[s] + delta
        big = e > np.float32(1e-12)
        sc = hw / (e if big else _F1)
        fp[0, s] = dux * sc if big else hw
        fp[1, s] = duy * sc if big else _F0
        fp[2, s] = max(min(np.float32(geom[t, 7] * hh), _MAXH), -_MAXH)
        fp[3, s] = max(min(np.float32(geom[t, 10] * hh), _MAXH), -_MAXH)


@njit(cache=True)
def gather_filtered(pf, mode, u1, u2, v, wt, dux, duy, dvx, dvy, base):
    """Pass 2 for prefiltered bakes: eq. 3 of the two footprint-averaged half-lookups (float32 rgb).
    The footprint of (u1, v) is that of (u2, v) mirrored in u."""
    r1, g1, b1 = _filtered_tap(pf, u1, v, -dux, dvx, -duy, dvy, base)
    if mode == MODE_REVOLVE:
        return np.float32(r1), np.float32(g1), np.float32(b1)
    r2, g2, b2 = _filtered_tap(pf, u2, v, dux, dvx, duy, dvy, base)
    q = np.float32(1.0) - wt
    return np.float32(r1 * wt + r2 * q), np.float32(g1 * wt + g2 * q), np.float32(b1 * wt + b2 * q)
