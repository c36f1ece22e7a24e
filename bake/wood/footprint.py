"""Sub-sample footprints (area sampling, the paper's section 4.2): a sub-sample's cell carried through
the mapping (eq. 1-6) to the two half-lookups of the specimen.

Each of a texel's N x N sub-samples stands for its cell (1/N x 1/N texel). The cell's extent in texture
space is the triangle's texel->3D Jacobian dX/dx, dX/dy, halved and scaled by 1/N; through the
derivatives of the mapping it becomes a parallelogram in specimen pixels at (u1, v), (u2, v), given by
two half-axis vectors, plus a corrected ring radius. `footprint_row` is the bake kernel's batched
float32 pass; `footprint` the same maths for one cell (the statement the tests check); both run the
one `cell_footprint`.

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
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.wood.model import MODE_PERTURBED, ring_table, shape_eta, sin32

MAX_HALF_PX = 4096.0   # footprint half-widths are clamped to this (specimen px)
BOX_CELL_PX = 1.0      # filter box: sub-sample cells of at least this (texture px) merge 2 x 2
BOX_MERGE_N = 4        # ... on grids of up to this many sub-samples per axis

# The rows of the bake kernel's per-sample footprint buffer (FP_ROWS, samples) float32: the half-axes
# written by `footprint_row`, its scratch, and the cell's half extent in texels it reads.
FP_DUX, FP_DUY, FP_DVX, FP_DVY, FP_DETA, FP_HALF = range(6)
FP_ROWS = 6


class Footprint(NamedTuple):
    """A sample's footprint in specimen px: the half-axes (du_x, dv_x), (du_y, dv_y) of the
    parallelogram about (u2, v); that of (u1, v) has du negated."""

    dux: np.float32
    duy: np.float32
    dvx: np.float32
    dvy: np.float32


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


def cell_lengths(geom) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle of `geom` (texel.raster.TriangleMaps) |dX/dx| and |dX/dy|: how far a texel's
    width and height reach in texture space."""
    return np.linalg.norm(geom.dxdx, axis=1), np.linalg.norm(geom.dxdy, axis=1)


def sub_grid(geom, n: int, name: str) -> np.ndarray:
    """Sub-samples per axis of a texel owned by each triangle of `geom` (texel.raster.TriangleMaps),
    (F,) int32: n, except under filter box, where grids of up to BOX_MERGE_N per axis whose cells
    already span >= BOX_CELL_PX texture px take (n+1)//2. The boxes integrate each merged cell
    whole, which the finer cells only repeated at 4x the lookups (benchmarks/aliasing.py: box at
    16 samples merges to 2 x 2 and still beats plain 16; 8 x 8 grids are kept, because merged
    they fell below plain 64)."""
    sub = np.full(len(geom.dxdx), n, np.int32)
    if name == "box" and n <= BOX_MERGE_N:
        j = np.minimum(*cell_lengths(geom))
        sub[j >= BOX_CELL_PX * n] = (n + 1) // 2
    return sub


def footprint_bound(geom, sub: np.ndarray, amps: np.ndarray, freqs: np.ndarray) -> float:
    """An upper bound (px) of every sub-sample footprint half width for triangles `geom`
    (texel.raster.TriangleMaps) cut into `sub` x `sub` cells per texel (`sub_grid`)."""
    if len(geom.dxdx) == 0:
        return 0.0
    hx, hy = cell_lengths(geom)
    cell = float(np.max((hx + hy) / (2.0 * np.asarray(sub))))
    g, k = footprint_gain(amps, freqs)
    return cell * (g + 0.5 * k) + 1.0


_F0, _F05, _F1, _F2 = np.float32(0.0), np.float32(0.5), np.float32(1.0), np.float32(2.0)
_PI32 = np.float32(math.pi)
_HALF_PI32 = np.float32(math.pi / 2)
_TINY = np.float32(1e-6)
_MAXH = np.float32(MAX_HALF_PX)


@njit(cache=True, inline="always", error_model="numpy")
def cell_footprint(x, y, rho, de, hx0, hx1, hy0, hy1):
    """The footprint of a cell with half-extent vectors (hx0, hx1, .), (hy0, hy1, .) at texture point
    (x, y, .), ring radius rho = r (1 + eta) and de = d eta / d theta (module docstring): (rho_m - rho,
    du_x, du_y), the move of the lookup radius to the midpoint of the cell's radius interval and the
    u half-axes of the footprint of (u2, v). In the arithmetic of its arguments (float32 in the kernel)."""
    r = math.sqrt(x * x + y * y)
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
    big = e > np.float32(1e-12)
    sc = hw / (e if big else _F1)
    return delta, (dux * sc if big else hw), (duy * sc if big else _F0)


@njit(cache=True, error_model="numpy")
def footprint(x, y, hx, hy, amps, freqs, nterm):
    """Footprint (float64) of a sub-sample cell at texture point (x, y, .) with half-extent vectors hx, hy
    (3,) under `nterm` eq. 4 terms (0: none; a disc's table when `ring_table`): (rho_m, du_x, du_y, dv_x,
    dv_y), the ring radius to look up and the half-axes (du, dv) of the footprint of (u2, v) (those of
    (u1, v) have du negated). `footprint_row`'s maths for one cell, with eta from its own float64 terms."""
    theta = math.atan2(abs(y), x)
    eta = 0.0
    deta = 0.0
    if nterm > 0 and ring_table(amps, freqs):   # tabulated ring shape (disc, wood.model.shape_eta): eta(phi), phi =
        e, de = shape_eta(x, y, amps)        # atan2(y, x); deta * sg then gives d eta / d phi
        eta = float(e)
        deta = float(de) * (1.0 if y >= 0.0 else -1.0)
    else:
        for i in range(nterm):
            eta += amps[i] * math.sin(freqs[i] * theta)
            deta += amps[i] * freqs[i] * math.cos(freqs[i] * theta)
    rho = math.sqrt(x * x + y * y) * (1.0 + eta)
    delta, dux, duy = cell_footprint(x, y, rho, deta, hx[0], hx[1], hy[0], hy[1])
    return (rho + delta, dux, duy, max(min(hx[2], MAX_HALF_PX), -MAX_HALF_PX),
            max(min(hy[2], MAX_HALF_PX), -MAX_HALF_PX))


@njit(cache=True, inline="always", error_model="numpy")
def _cos32(phi):
    """float32 cos as wood.model.sin32 of phi + pi/2 (branch-free, vectorises)."""
    return sin32(phi + _HALF_PI32)


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def footprint_row(b, tri, fp, a, m, geom, sd):
    """Pass 1b of the baker, for prefiltered bakes (float32, `cell_footprint` per sample): for samples
    a..m-1 of the wood.model.Batch `b` (pass 1's u1, u2 and wt = theta / pi), owned by triangles `tri`,
    move u1, u2 to the footprint-corrected lookups uc -/+ rho_m and write the footprint half-axes into
    the FP_DUX..FP_DVY rows of `fp` (FP_DETA is scratch). The cell's half extents are fp[FP_HALF, s]
    (= 1 / 2n for n x n cells per texel) times dX/dx and dX/dy of its own triangle (`geom`, a
    texel.raster.TriangleMaps); `sd` is the wood.model.Solid. Split into straight loops (eta' per
    term, then the rest) so LLVM vectorises."""
    px, py, u1, u2, wt = b.px, b.py, b.u1, b.u2, b.wt
    amps, freqs = sd.amps, sd.freqs
    dxdx, dxdy = geom.dxdx, geom.dxdy
    table = sd.mode == MODE_PERTURBED and ring_table(amps, freqs)   # tabulated ring shape (disc)
    nterm = freqs.shape[0] if sd.mode == MODE_PERTURBED else 0
    deta = fp[FP_DETA]
    for s in range(a, m):
        deta[s] = _F0
    if table:     # disc (wood.model.shape_eta): d eta / d phi at phi = atan2(y, x); * sg undoes the fold in cell_footprint
        for s in range(a, m):
            deta[s] = shape_eta(px[s], py[s], amps)[1] * (_F1 if py[s] >= _F0 else -_F1)
    else:
        for i in range(nterm):
            af = amps[i] * freqs[i]
            f = freqs[i] * _PI32
            for s in range(a, m):
                deta[s] += af * _cos32(f * wt[s])
    for s in range(a, m):
        # (this statement order is the one whose compiled FMA contractions the baked bytes were made with)
        t = np.uint64(tri[s])
        hh = fp[FP_HALF, s]
        x = px[s]
        y = py[s]
        hx0 = np.float32(dxdx[t, 0] * hh)
        hx1 = np.float32(dxdx[t, 1] * hh)
        hy0 = np.float32(dxdy[t, 0] * hh)
        hy1 = np.float32(dxdy[t, 1] * hh)
        rho = _F05 * (u2[s] - u1[s])                      # r (1 + eta), from pass 1
        delta, dux, duy = cell_footprint(x, y, rho, deta[s], hx0, hx1, hy0, hy1)
        u1[s] = u1[s] - delta
        u2[s] = u2[s] + delta
        fp[FP_DUX, s] = dux
        fp[FP_DUY, s] = duy
        fp[FP_DVX, s] = max(min(np.float32(dxdx[t, 2] * hh), _MAXH), -_MAXH)
        fp[FP_DVY, s] = max(min(np.float32(dxdy[t, 2] * hh), _MAXH), -_MAXH)
