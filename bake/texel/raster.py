"""Texel rasterisation: which triangle owns each sub-sample of each texel, and gutter owners.

Texel space: x = u * R to the right, y = (1 - v) * R down (image rows); texel (i, k) covers
[i, i+1) x [k, k+1). A texel's N x N stratified sub-samples sit at the centres of its N x N
cells. A sub-sample inside a triangle uses that triangle; one inside none uses the texel's
primary triangle (the one owning the covered sub-sample nearest the texel centre), i.e. it is
extrapolated on that triangle's plane. Texels with no covered sub-sample but a covered texel
within `padding` px (Euclidean, texel centres) are gutter texels owned by that texel's primary.

Everything here is per tile and compiled, so the whole atlas never needs a sub-sample buffer.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class TriangleMaps(NamedTuple):
    """Per triangle the affine map texel (x, y) -> texture-space point (float64, `triangle_setup`):
    X(x, y) = x0 + dxdx (x - q0x) + dxdy (y - q0y)."""

    q0: np.ndarray           # (F, 2): the texel coordinates of its first corner
    x0: np.ndarray           # (F, 3): the texture-space point there
    dxdx: np.ndarray         # (F, 3): dX/dx
    dxdy: np.ndarray         # (F, 3): dX/dy


class Window(NamedTuple):
    """A tile's texels [x0, x1) x [y0, y1) and its window grown by the gutter, [wx0, wx1) x [wy0, wy1)."""

    x0: int
    y0: int
    x1: int
    y1: int
    wx0: int
    wy0: int
    wx1: int
    wy1: int


def triangle_setup(uv: np.ndarray, faces: np.ndarray, points: np.ndarray, resolution: int):
    """Per-triangle texel-space corners and the affine map texel (x, y) -> texture-space point.

    Returns q (F, 3, 2) float64 texel coordinates, the TriangleMaps and which triangles are usable:
    triangles degenerate in UV get a zero map and are never rasterised.
    """
    q = np.empty((len(faces), 3, 2))
    q[..., 0] = uv[faces, 0] * resolution
    q[..., 1] = (1.0 - uv[faces, 1]) * resolution
    x = points[faces]                                  # (F, 3, 3)
    m = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)   # (F, 2, 2) columns e1, e2
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    ok = np.abs(det) > 1e-12
    inv = np.zeros_like(m)
    d = np.where(ok, det, 1.0)
    inv[:, 0, 0] = m[:, 1, 1] / d
    inv[:, 0, 1] = -m[:, 0, 1] / d
    inv[:, 1, 0] = -m[:, 1, 0] / d
    inv[:, 1, 1] = m[:, 0, 0] / d
    e = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]], axis=2)   # (F, 3, 2)
    g = e @ inv                                                     # (F, 3, 2): dX/dx, dX/dy
    g[~ok] = 0.0
    geom = TriangleMaps(*(np.ascontiguousarray(a) for a in (q[:, 0], x[:, 0], g[:, :, 0], g[:, :, 1])))
    return q, geom, ok


@njit(cache=True)
def bin_triangles(q, ok, resolution, tile, halo):
    """CSR lists of the triangles whose bbox touches each tile's window (tile + halo), in index order."""
    nt = (resolution + tile - 1) // tile
    counts = np.zeros(nt * nt + 1, np.int64)
    nf = q.shape[0]
    lo = np.empty((nf, 2), np.int64)
    hi = np.empty((nf, 2), np.int64)
    for f in range(nf):
        for a in range(2):
            mn = min(q[f, 0, a], q[f, 1, a], q[f, 2, a])
            mx = max(q[f, 0, a], q[f, 1, a], q[f, 2, a])
            lo[f, a] = min(max(int(math.floor((mn - halo) / tile)), 0), nt - 1)
            hi[f, a] = min(max(int(math.floor((mx + halo) / tile)), 0), nt - 1)
            if mx + halo < 0 or mn - halo > resolution:
                lo[f, a] = 1
                hi[f, a] = 0
        if ok[f]:
            for ty in range(lo[f, 1], hi[f, 1] + 1):
                for tx in range(lo[f, 0], hi[f, 0] + 1):
                    counts[ty * nt + tx + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int32)
    for f in range(nf):
        if ok[f]:
            for ty in range(lo[f, 1], hi[f, 1] + 1):
                for tx in range(lo[f, 0], hi[f, 0] + 1):
                    k = ty * nt + tx
                    items[fill[k]] = f
                    fill[k] += 1
    return start, items


@njit(cache=True, inline="always")
def _inside(ax, ay, bx, by, cx, cy, sgn, px, py):
    """Whether the point (px, py) is inside or on the triangle (a, b, c) of orientation `sgn`: the one test
    of sub-sample coverage (edge functions in float64)."""
    w0 = sgn * ((bx - px) * (cy - py) - (by - py) * (cx - px))
    w1 = sgn * ((cx - px) * (ay - py) - (cy - py) * (ax - px))
    w2 = sgn * ((ax - px) * (by - py) - (ay - py) * (bx - px))
    return w0 >= 0.0 and w1 >= 0.0 and w2 >= 0.0


@njit(cache=True, inline="always")
def _edge_span(px0, py, ex, ey, fx, fy, sgn, inv_n, lo, hi):
    """Narrow the sub-sample columns [lo, hi] of a row at py (column a at px0 + a inv_n) to where the edge
    function sgn ((ex - px) (fy - py) - (ey - py) (fx - px)) is >= 0, by solving it (linear in px): a
    first guess, one column wider on each side; `raster_subsamples` settles the ends by the exact test."""
    k1 = fy - py
    k2 = ey - py
    slope = sgn * (k2 - k1)                   # d w / d px
    c = sgn * (ex * k1 - k2 * fx)             # w at px = 0
    if slope == 0.0:                          # along the row: the exact test of the ends decides
        return lo, hi
    t = (-c / slope - px0) / inv_n            # the column where w = 0
    if slope > 0.0:
        if t > hi + 1.0:
            return 1, 0
        lo = max(lo, int(math.floor(t)) - 1)
    else:
        if t < lo - 1.0:
            return 1, 0
        hi = min(hi, int(math.ceil(t)) + 1)
    return lo, hi


@njit(cache=True, inline="always")
def raster_subsamples(q, f, sid, wx0, wy0, n):
    """Write triangle f into the window's sub-sample owner buffer `sid` (last writer wins).

    Per row of sub-samples the covered columns are an interval: each edge's crossing is solved for,
    the interval's two ends are settled by the exact test (`_inside`, the same one every sample took
    when each was tested), and the columns between them are filled."""
    ax, ay = q[f, 0, 0], q[f, 0, 1]
    bx, by = q[f, 1, 0], q[f, 1, 1]
    cx, cy = q[f, 2, 0], q[f, 2, 1]
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if area == 0.0:
        return
    sgn = 1.0 if area > 0 else -1.0
    hs, ws = sid.shape
    # Sub-sample (a, b) of the window sits at texel coordinates (wx0 + (a + 0.5)/n, wy0 + (b + 0.5)/n); the
    # box is one sample wider all round, so a sample on its edge is never lost to rounding
    x_lo = max(int(math.ceil((min(ax, bx, cx) - wx0) * n - 0.5)) - 1, 0)
    x_hi = min(int(math.floor((max(ax, bx, cx) - wx0) * n - 0.5)) + 1, ws - 1)
    y_lo = max(int(math.ceil((min(ay, by, cy) - wy0) * n - 0.5)) - 1, 0)
    y_hi = min(int(math.floor((max(ay, by, cy) - wy0) * n - 0.5)) + 1, hs - 1)
    inv_n = 1.0 / n
    px0 = wx0 + 0.5 * inv_n
    for b in range(y_lo, y_hi + 1):
        py = wy0 + (b + 0.5) * inv_n
        lo, hi = _edge_span(px0, py, bx, by, cx, cy, sgn, inv_n, x_lo, x_hi)
        lo, hi = _edge_span(px0, py, cx, cy, ax, ay, sgn, inv_n, lo, hi)
        lo, hi = _edge_span(px0, py, ax, ay, bx, by, sgn, inv_n, lo, hi)
        while lo <= hi and not _inside(ax, ay, bx, by, cx, cy, sgn, wx0 + (lo + 0.5) * inv_n, py):
            lo += 1
        while hi >= lo and not _inside(ax, ay, bx, by, cx, cy, sgn, wx0 + (hi + 0.5) * inv_n, py):
            hi -= 1
        for a in range(lo, hi + 1):
            sid[b, a] = f


def centre_order(n: int) -> np.ndarray:
    """Sub-sample cells of an n x n texel ordered by distance to the texel centre (ties: scan order)."""
    c = (np.arange(n) + 0.5) / n - 0.5
    d = c[None, :] ** 2 + c[:, None] ** 2
    return np.argsort(d.reshape(-1), kind="stable").astype(np.int64)


@njit(cache=True)
def primary_owners(sid, n, order):
    """Per texel of the window, the owner of the covered sub-sample nearest its centre (-1: none)."""
    hs, ws = sid.shape
    h, w = hs // n, ws // n
    prim = np.full((h, w), -1, np.int32)
    m = order.shape[0]
    oy = np.empty(m, np.int64)      # the cells' rows and columns, divided out once
    ox = np.empty(m, np.int64)
    for j in range(m):
        oy[j] = order[j] // n
        ox[j] = order[j] % n
    for k in range(h):
        for i in range(w):
            for j in range(m):
                t = sid[k * n + oy[j], i * n + ox[j]]
                if t >= 0:
                    prim[k, i] = t
                    break
    return prim


@njit(cache=True)
def gutter_owners(prim, ix0, ix1, iy0, iy1, padding):
    """For uncovered texels of the inner box [ix0, ix1) x [iy0, iy1) of the window, the owner of the
    nearest covered texel within `padding` (exact Euclidean; ties: smaller dy, then left).

    Separable: per row the nearest covered texel left/right, then a min over rows within +-padding.
    The window must extend `padding` beyond the inner box wherever the image does.
    """
    h, w = prim.shape
    big = padding + 1
    hoff = np.full((h, ix1 - ix0), big, np.int32)   # signed column offset to the row's nearest seed
    for k in range(h):
        last = -10 * big
        left = np.empty(w, np.int32)
        for i in range(w):
            if prim[k, i] >= 0:
                last = i
            left[i] = last
        nxt = 10 * big + w
        for i in range(w - 1, -1, -1):
            if prim[k, i] >= 0:
                nxt = i
            if ix0 <= i < ix1:
                dl = i - left[i]
                dr = nxt - i
                if dl <= dr and dl <= padding:
                    hoff[k, i - ix0] = -dl
                elif dr < dl and dr <= padding:
                    hoff[k, i - ix0] = dr
    out = np.full((iy1 - iy0, ix1 - ix0), -1, np.int32)
    p2 = padding * padding
    for k in range(iy0, iy1):
        for i in range(ix0, ix1):
            if prim[k, i] >= 0:
                continue
            best = p2 + 1
            owner = -1
            for dy in range(-padding, padding + 1):
                kk = k + dy
                if kk < 0 or kk >= h:
                    continue
                off = hoff[kk, i - ix0]
                if off == big:
                    continue
                d2 = off * off + dy * dy
                if d2 < best:
                    best = d2
                    owner = prim[kk, i + off]
            out[k - iy0, i - ix0] = owner
    return out


@njit(cache=True)
def tile_window(tid, resolution, tile, padding):
    """Tile `tid`'s Window: its texels and its window grown by the gutter."""
    nt = (resolution + tile - 1) // tile
    x0 = (tid % nt) * tile
    y0 = (tid // nt) * tile
    x1 = min(x0 + tile, resolution)
    y1 = min(y0 + tile, resolution)
    return Window(x0, y0, x1, y1, max(x0 - padding, 0), max(y0 - padding, 0), min(x1 + padding, resolution),
                  min(y1 + padding, resolution))


@njit(cache=True)
def tile_owners(q, start, items, tid, n, order, win, padding):
    """The owners of tile `tid`'s texels: (triangle of each sub-sample of the window, N x N per texel;
    primary owner per window texel; exact gutter owner per tile texel); `win` its Window."""
    x0, y0, x1, y1, wx0, wy0, wx1, wy1 = win.x0, win.y0, win.x1, win.y1, win.wx0, win.wy0, win.wx1, win.wy1
    sid = np.full(((wy1 - wy0) * n, (wx1 - wx0) * n), -1, np.int32)
    for it in range(start[tid], start[tid + 1]):
        raster_subsamples(q, items[it], sid, wx0, wy0, n)
    prim = primary_owners(sid, n, order)
    return sid, prim, gutter_owners(prim, x0 - wx0, x1 - wx0, y0 - wy0, y1 - wy0, padding)


class TexelPlan:
    """The rasteriser's set-up for one atlas: triangle corners and maps, and per-tile triangle lists."""

    def __init__(self, uv, faces, points, resolution: int, tile: int, padding: int):
        self.resolution, self.tile, self.padding = int(resolution), int(tile), int(padding)
        self.q, self.geom, self.ok = triangle_setup(np.asarray(uv, np.float64), np.asarray(faces, np.int64),
                                                    np.asarray(points, np.float64), resolution)
        self.start, self.items = bin_triangles(self.q, self.ok, self.resolution, self.tile, self.padding + 1)

    @property
    def tiles_per_side(self) -> int:
        return (self.resolution + self.tile - 1) // self.tile


@njit(cache=True)
def _overlap_count(q, ok, resolution):
    cover = np.zeros((resolution, resolution), np.uint8)
    twice = 0
    for f in range(q.shape[0]):
        if not ok[f]:
            continue
        ax, ay = q[f, 0, 0], q[f, 0, 1]
        bx, by = q[f, 1, 0], q[f, 1, 1]
        cx, cy = q[f, 2, 0], q[f, 2, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        sgn = 1.0 if area > 0 else -1.0
        eps = 1e-9 * abs(area)
        x_lo = max(int(math.ceil(min(ax, bx, cx) - 0.5)), 0)
        x_hi = min(int(math.floor(max(ax, bx, cx) - 0.5)), resolution - 1)
        y_lo = max(int(math.ceil(min(ay, by, cy) - 0.5)), 0)
        y_hi = min(int(math.floor(max(ay, by, cy) - 0.5)), resolution - 1)
        for k in range(y_lo, y_hi + 1):
            py = k + 0.5
            for i in range(x_lo, x_hi + 1):
                px = i + 0.5
                w0 = sgn * ((bx - px) * (cy - py) - (by - py) * (cx - px))
                w1 = sgn * ((cx - px) * (ay - py) - (cy - py) * (ax - px))
                w2 = sgn * ((ax - px) * (by - py) - (ay - py) * (bx - px))
                if w0 > eps and w1 > eps and w2 > eps:  # strict: shared edges do not count
                    if cover[k, i] == 1:
                        twice += 1
                    cover[k, i] = min(cover[k, i] + 1, 2)
    return twice


def uv_overlaps(uv: np.ndarray, faces: np.ndarray, resolution: int) -> int:
    """Number of texel centres strictly inside two or more UV triangles (0: no overlap at this size)."""
    q = np.empty((len(faces), 3, 2))
    q[..., 0] = uv[faces, 0] * resolution
    q[..., 1] = (1.0 - uv[faces, 1]) * resolution
    e1 = q[:, 1] - q[:, 0]
    e2 = q[:, 2] - q[:, 0]
    ok = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 1e-12
    return int(_overlap_count(q, ok, int(resolution)))
