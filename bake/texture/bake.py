"""The bake kernel: per tile, rasterise sub-samples, find gutter owners, evaluate the wood at
every sub-sample, average in linear light and store 8-bit sRGB. Compiled, tiles in parallel.

Tiles are independent (each rasterises its own window = tile + padding halo), and every texel's
value depends only on the texel and its owner triangles, so the output is identical whatever the
tile size, and peak memory is bounded by the tile, not the atlas.

Within a tile, texels are visited row by row in scan order. For each row the sub-sample
positions of all its texels are generated into a small buffer (`_texel`), then the wood is
evaluated over the whole buffer in two passes (`wood_coords`: vectorised arithmetic;
`wood_gather_one`: bilinear taps, in scan order so consecutive samples hit the same specimen
cache lines), and each texel's samples are averaged and encoded.
"""

from __future__ import annotations

import math
import os
import threading
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from bake.colour import encode_srgb8_lut, srgb8_luts
from bake.texel.raster import centre_order, tile_owners, tile_window
from bake.texture.pbr import (SUM_A2, SUM_CX, SUM_CY, SUM_CZ, SUM_GX, SUM_GY, SUM_GZ, SUM_ROWS, SUM_W, gather_with_latewood,
                              maps_args, no_maps, prepare_pbr_specimen, relief_l, store_maps)
from bake.wood.footprint import (FP_DUX, FP_DUY, FP_DVX, FP_DVY, FP_HALF, FP_ROWS, Footprint, cell_lengths,
                                 footprint_row, sub_grid)
from bake.wood.model import (Lookup, batch_buffers, gather_points, latewood_sample, prepare_specimen, relief_sample, solid,
                             wood_coords, wood_gather_bspline, wood_gather_one)
from bake.wood.prefilter import FILTER_SAT, PrefilterArgs, gather_filtered, no_prefilter
from bake.wood.simd import sum4
from bake.wood.synthesis import wood_gather_synthesis

COVERED, GUTTER = 1, 2
_HALF = np.float32(0.5)
_ZERO = np.float32(0.0)


class Texel(NamedTuple):
    """A texel as `_texel` fills its samples: (i, k), its ns x ns sub-sample grid, its owner triangle and
    whether every sample takes the owner (a gutter texel) or the raster's own triangle where it has one."""

    i: int
    k: int
    ns: int
    owner: int
    fixed: bool


@njit(cache=True, inline="always")
def _texel(geom, n, cell, sid, win, tx, pts, tri, o):
    """Texture-space positions of the ns x ns sub-samples of texel `tx` (a Texel, ns <= n) into the
    wood.model.Batch `pts` (px/py/pz[o:o+ns*ns]) and their triangles into `tri`; `sid` holds the owners
    of the window `win`'s n x n rasters; cell[ns, a] = (2a + 1) n // (2 ns) is the raster cell under
    sub-sample a of an ns x ns grid (`raster_cells`).

    Sub-sample (a, b) sits at (i + (a+1/2)/ns, k + (b+1/2)/ns). It uses the triangle owning the raster
    sub-sample there in `sid`, else (or always, when `fixed`) the owner, extrapolated on that triangle's
    plane (`geom`, raster.TriangleMaps). A per-sample footprint (for prefiltered lookups) is dX/dx,
    dX/dy / ns: the same owner's map.
    """
    i, k, ns, owner, fixed = tx.i, tx.k, tx.ns, tx.owner, tx.fixed
    sy0 = (k - win.wy0) * n
    sx0 = (i - win.wx0) * n
    q0, x0, dxdx, dxdy = geom.q0, geom.x0, geom.dxdx, geom.dxdy
    # the owner's map, read once: most sub-samples of most texels take it
    qx, qy = q0[owner, 0], q0[owner, 1]
    ox, oy, oz = x0[owner, 0], x0[owner, 1], x0[owner, 2]
    ax, ay, az = dxdx[owner, 0], dxdx[owner, 1], dxdx[owner, 2]
    bx, by, bz = dxdy[owner, 0], dxdy[owner, 1], dxdy[owner, 2]
    inv_n = 1.0 / ns
    for b in range(ns):
        sy = k + (b + 0.5) * inv_n
        rb = cell[ns, b]
        for a in range(ns):
            sx = i + (a + 0.5) * inv_n
            t = owner
            if not fixed:
                s = sid[sy0 + rb, sx0 + cell[ns, a]]
                if s >= 0:
                    t = s
            if t == owner:
                dx = sx - qx
                dy = sy - qy
                pts.px[o] = np.float32(ox + ax * dx + bx * dy)
                pts.py[o] = np.float32(oy + ay * dx + by * dy)
                pts.pz[o] = np.float32(oz + az * dx + bz * dy)
            else:
                dx = sx - q0[t, 0]
                dy = sy - q0[t, 1]
                pts.px[o] = np.float32(x0[t, 0] + dxdx[t, 0] * dx + dxdy[t, 0] * dy)
                pts.py[o] = np.float32(x0[t, 1] + dxdx[t, 1] * dx + dxdy[t, 1] * dy)
                pts.pz[o] = np.float32(x0[t, 2] + dxdx[t, 2] * dx + dxdy[t, 2] * dy)
            tri[o] = t
            o += 1


@njit(cache=True, inline="always")
def raster_cells(n):
    """(n + 1, n) int64: [ns, a] = the raster cell (of n per texel side) under sub-sample a of an ns x ns
    grid, (2a + 1) n // (2 ns): the divisions `_texel` would otherwise make per sample."""
    cell = np.zeros((n + 1, n), np.int64)
    for ns in range(1, n + 1):
        for a in range(ns):
            cell[ns, a] = (2 * a + 1) * n // (2 * ns)
    return cell


@njit(cache=True, inline="always")
def _needs_footprints(cj, tri, fp, pts, a, m, gain, k1):
    """False when every sub-sample a..m-1 (a texel's) of the Batch `pts` has a footprint certain to stay
    within the 1 x 1 px box that equals the plain bilinear tap (by the bounds of
    footprint.footprint_gain: radial half width <= gain c + k1 min(c^2 / 2r, c) / 2, v half width <= c,
    c = |hx| + |hy| = cj[t] fp[FP_HALF]): then the footprint pass is skipped and the texel is baked as
    plain point samples, the same result."""
    for s in range(a, m):
        c = cj[tri[s]] * fp[FP_HALF, s]
        if c * (gain + 0.5 * k1) <= 0.5:      # even at the pith's full bend
            continue
        r = math.sqrt(pts.px[s] * pts.px[s] + pts.py[s] * pts.py[s])
        bend = k1 * (min(c * c / (2.0 * r), c) if r > 1e-6 else c)
        if c > 0.5 or gain * c + 0.5 * bend > 0.5:
            return True
    return False


class PlanArgs(NamedTuple):
    """The texel plan as the kernel reads it (`plan_args`)."""

    q: np.ndarray            # raster.TexelPlan arrays: triangle corners, per-tile triangle lists
    geom: tuple              # raster.TriangleMaps: per triangle texel origin, texture point, dX/dx, dX/dy
    start: np.ndarray
    items: np.ndarray
    resolution: int
    tile: int
    padding: int
    n: int                   # raster sub-samples per texel side (N x N = --samples)
    order: np.ndarray        # raster.centre_order(n)
    sub: np.ndarray          # per triangle the sub-sample grid its texels take (footprint.sub_grid)
    cj: np.ndarray           # per triangle |dX/dx| + |dX/dy| (texel_reach)


class WoodArgs(NamedTuple):
    """How a sample's colour is looked up (eq. 1-7) and encoded (`wood_args`)."""

    spec4: np.ndarray        # wood.model.prepare_specimen (PBR: L in channel 3, pbr.prepare_pbr_specimen)
    sd: tuple                # wood.model.Solid: centre line, h_s / 2, mode, eq. 4 terms (or a disc's table)
    pf: PrefilterArgs        # wood.prefilter.Prefilter.args() (filter 0 = point samples, the contract)
    bsp: bool                # eq. 7 by B-spline at lookup time: point samples read the cubic B-spline
    lut: np.ndarray          # colour.srgb8_luts: the 8-bit sRGB encoder
    thr: np.ndarray


class Share(NamedTuple):
    """Worker w of nw's share of a batch of tiles: tile_ids[w], tile_ids[w + nw], ...; their sample counts out."""

    tile_ids: np.ndarray
    w: int
    nw: int
    counts: np.ndarray


@njit(cache=True, error_model="numpy")
def _bake_tile(tid, pa, wa, ma, syn, rgb, mask):
    """Bake one tile into `rgb` and `mask` (and, when ma.on, the PBR maps of `ma`, a pbr.MapArgs);
    returns the wood samples evaluated. `syn` is specimen.synthesis.SynthesisMap.args() (eq. 7 by
    synthesis at lookup time) or None: then numba prunes that branch and never compiles it. Tiles run
    on plain threads (`run_tiles`), not in a numba prange: the tile body compiled under numba's
    parallel passes took ~3 minutes on the first run; as an ordinary function it takes seconds.
    Colour-only and PBR bakes are one compiled function."""
    geom, n, sub, cj = pa.geom, pa.n, pa.sub, pa.cj
    spec4, sd, pf, bsp, lut, thr = wa.spec4, wa.sd, wa.pf, wa.bsp, wa.lut, wa.thr
    mode = sd.mode
    fid = pf.fid
    maps = ma.on
    gain = pf.gain          # bounds of the footprints (footprint.footprint_gain); 0 = unknown
    bend_k = pf.bend
    nn = n * n
    win = tile_window(tid, pa.resolution, pa.tile, pa.padding)
    x0, y0, x1, y1, wx0, wy0 = win.x0, win.y0, win.x1, win.y1, win.wx0, win.wy0
    if pa.start[tid] == pa.start[tid + 1]:
        for k in range(y0, y1):
            for i in range(x0, x1):
                mask[k, i] = 0
        return 0
    sid, prim, gut = tile_owners(pa.q, pa.start, pa.items, tid, n, pa.order, win, pa.padding)
    cap = (x1 - x0) * nn
    pts = batch_buffers(cap)
    px, py, pz, u1, u2, vv, wt = pts.px, pts.py, pts.pz, pts.u1, pts.u2, pts.v, pts.wt
    cols = np.empty(x1 - x0, np.int64)
    own = np.empty(x1 - x0, np.int64)
    tri = np.empty(cap, np.int32)
    fp = np.empty((FP_ROWS, cap if fid != 0 else 1), np.float32)
    beg = np.empty(x1 - x0 + 1, np.int64)
    need = np.zeros(x1 - x0, np.bool_)
    col = np.empty((cap, 4), np.float32)    # gather_points: the point samples' rgb and L
    sums = np.empty((SUM_ROWS, x1 - x0 if maps else 1), np.float32)   # per texel of the row, for store_maps
    invs = np.empty(x1 - x0, np.float32)
    straight = syn is None and not bsp      # point samples of plain taps go through gather_points
    nofp = Footprint(_ZERO, _ZERO, _ZERO, _ZERO)     # point samples read none
    cell = raster_cells(n)
    r0 = np.float32(ma.rough)
    rs = np.float32(ma.rough_span)
    cnt = 0
    for k in range(y0, y1):
        m = 0
        ms = 0
        for i in range(x0, x1):
            owner = prim[k - wy0, i - wx0]
            fixed = False
            mk = COVERED
            if owner < 0:
                owner = gut[k - y0, i - x0]
                fixed = True
                mk = GUTTER
            if owner < 0:
                mask[k, i] = 0
                continue
            mask[k, i] = mk
            nsub = sub[owner]
            _texel(geom, n, cell, sid, win, Texel(i, k, nsub, owner, fixed), pts, tri, ms)
            if fid != 0:
                for s in range(ms, ms + nsub * nsub):
                    fp[FP_HALF, s] = np.float32(0.5 / nsub)    # the cell's half extent, texels
            beg[m] = ms
            cols[m] = i
            own[m] = owner
            m += 1
            ms += nsub * nsub
        if m == 0:
            continue
        beg[m] = ms
        wood_coords(pts, ms, sd)
        if fid != 0:   # area sampling: footprint of each sub-sample cell (bake.wood.footprint), by runs
            t = 0      # of texels not certain to stay under the plain tap's 1 px box
            while t < m:
                t0 = t
                while t < m and (gain <= 0.0 or _needs_footprints(cj, tri, fp, pts, beg[t], beg[t + 1], gain, bend_k)):
                    need[t] = True
                    t += 1
                if t > t0:
                    footprint_row(pts, tri, fp, beg[t0], beg[t], geom, sd)
                if t < m:
                    need[t] = False
                    t += 1
        if straight:   # runs of texels baked as point samples: their taps in straight loops
            t = 0
            while t < m:
                if fid != 0 and need[t]:
                    t += 1
                    continue
                t0 = t
                while t < m and (fid == 0 or not need[t]):
                    t += 1
                gather_points(spec4, mode, pts, beg[t0], beg[t], col)
        for t in range(m):
            ar = np.float32(0.0)
            ag = np.float32(0.0)
            ab = np.float32(0.0)
            a2 = gx = gy = gz = cx = cy = cz = sw = np.float32(0.0)     # the maps' sums (pbr.SUM_*)
            su1 = su2 = sv = np.float32(0.0)                          # the lookups' mean, for the relief
            inv = np.float32(1.0 / (beg[t + 1] - beg[t]))
            tapped = False
            lw = dr = dt = dz = np.float32(0.0)
            point = straight and (fid == 0 or not need[t])
            if point:   # gather_points tapped these samples: their colour summed in sample order
                ar, ag, ab, _ = sum4(col, beg[t], beg[t + 1])
            if not point or maps:
                for s in range(beg[t], beg[t + 1]):
                    if point:   # L from the same taps as the colour
                        lw = col[s, 3]
                        tapped = True
                    else:
                        if fid == 0 or not need[t] or (fid >= FILTER_SAT
                                                       and abs(fp[FP_DUX, s]) + abs(fp[FP_DUY, s]) <= _HALF
                                                       and abs(fp[FP_DVX, s]) + abs(fp[FP_DVY, s]) <= _HALF):
                            # point sample; or a SAT box that would be widened to 1 x 1 px, which is this
                            # same bilinear tap (taps.tap_sat), only cheaper
                            if syn is not None:  # eq. 7 by synthesis, at lookup time (bake.wood.synthesis)
                                r, g, b, lw, dr, dt, dz = wood_gather_synthesis(spec4, mode, pf, syn,
                                                                                Lookup(u1[s], u2[s], vv[s], wt[s]), nofp,
                                                                                False, ma.relief)
                                tapped = maps   # L through the synthesis map: the same cells and weights
                            elif bsp:    # eq. 7 by B-spline, at lookup time
                                r, g, b = wood_gather_bspline(spec4, mode, u1[s], u2[s], vv[s], wt[s])
                            elif maps:   # the colour and the latewood indicator from the same four-channel taps
                                r, g, b, lw, dr, dt, dz = gather_with_latewood(spec4, mode, u1[s], u2[s], vv[s], wt[s])
                                tapped = True
                            else:
                                r, g, b = wood_gather_one(spec4, mode, u1[s], u2[s], vv[s], wt[s])
                        elif syn is not None:
                            r, g, b, lw, dr, dt, dz = wood_gather_synthesis(
                                spec4, mode, pf, syn, Lookup(u1[s], u2[s], vv[s], wt[s]),
                                Footprint(fp[FP_DUX, s], fp[FP_DUY, s], fp[FP_DVX, s], fp[FP_DVY, s]), True, ma.relief)
                            tapped = maps
                        else:
                            r, g, b = gather_filtered(pf, mode, Lookup(u1[s], u2[s], vv[s], wt[s]),
                                                      Footprint(fp[FP_DUX, s], fp[FP_DUY, s], fp[FP_DVX, s], fp[FP_DVY, s]))
                        ar += r
                        ag += g
                        ab += b
                    if maps:   # the latewood indicator (channel 3 of the specimen); the relief's gradient terms
                        if not tapped:
                            lw, dr, dt, dz = latewood_sample(spec4, mode, u1[s], u2[s], vv[s], wt[s])
                        tapped = False
                        if syn is None:
                            su1 += u1[s]
                            su2 += u2[s]
                            sv += vv[s]
                        else:        # through the synthesis map: per sample (wood_gather_synthesis read the relief)
                            gx += dr
                            gy += dt
                            gz += dz
                        rho = r0 - rs * lw
                        a2 += rho * rho
                        sw += wt[s]
                        cx += px[s]
                        cy += py[s]
                        cz += pz[s]
            i = cols[t]
            rgb[k, i, 0] = encode_srgb8_lut(lut, thr, ar * inv)
            rgb[k, i, 1] = encode_srgb8_lut(lut, thr, ag * inv)
            rgb[k, i, 2] = encode_srgb8_lut(lut, thr, ab * inv)
            if maps:
                if syn is None:  # the relief varies on >= 2 texels (pbr.relief_l): once, at the mean lookup
                    dr, dt, dz = relief_sample(ma.relief, mode, su1 * inv, su2 * inv, sv * inv, sw * inv)
                    n_s = np.float32(beg[t + 1] - beg[t])
                    gx, gy, gz = dr * n_s, dt * n_s, dz * n_s
                sums[SUM_A2, t] = a2
                sums[SUM_GX, t] = gx
                sums[SUM_GY, t] = gy
                sums[SUM_GZ, t] = gz
                sums[SUM_CX, t] = cx
                sums[SUM_CY, t] = cy
                sums[SUM_CZ, t] = cz
                sums[SUM_W, t] = sw
                invs[t] = inv
        if maps:
            store_maps(ma, k, cols, own, invs, sums, m, sd)
        cnt += ms
    return cnt


@njit(cache=True, nogil=True, error_model="numpy")
def bake_tiles(pa, wa, ma, syn, rgb, mask, share):
    """Bake the tiles of `share` (a Share: worker w of nw bakes tile_ids[w], tile_ids[w + nw], ...) into
    `rgb` (R, R, 3) uint8 and `mask` (R, R) uint8 (and the maps of `ma`), their sample counts into
    share.counts (`run_tiles` runs one thread per worker: nogil, so they run in parallel, and no
    parallel compiler pass is needed)."""
    for j in range(share.w, share.tile_ids.shape[0], share.nw):
        share.counts[j] = _bake_tile(share.tile_ids[j], pa, wa, ma, syn, rgb, mask)


def tile_order(plan) -> np.ndarray:
    """Tiles with triangles first, heaviest first (longest-processing-time order, dealt round-robin
    to the workers by `bake_tiles`), then the empty ones; stable so the order is deterministic."""
    load = np.diff(plan.start)
    return np.argsort(-load, kind="stable").astype(np.int64)


def texel_reach(geom) -> np.ndarray:
    """Per triangle |dX/dx| + |dX/dy| (float32): how far one texel reaches in texture space."""
    hx, hy = cell_lengths(geom)
    return (hx + hy).astype(np.float32)


SERIAL_SAMPLES = 1 << 18   # atlases of at most this many sub-samples (256^2 x 4) bake on one thread


def run_tiles(plan, bake_share, progress=None, samples: int = 1) -> int:
    """Bake every tile of `plan`, heaviest first, in up to 8 batches (one `progress(done, total)` call
    before the first and after each); `bake_share(ids, w, nw, counts)` bakes worker w's tiles
    ids[w], ids[w + nw], ... (a nogil kernel: the numba thread count's plain threads run side by
    side) and writes their sample counts into `counts`. Returns the samples evaluated. A small atlas
    (resolution^2 x `samples` <= SERIAL_SAMPLES) runs on this thread alone: starting a second one
    costs more than it saves there (the output is the same: tiles are independent)."""
    tiles = tile_order(plan)
    batch = max(1, -(-len(tiles) // (8 if progress is not None else 1)))
    nw = max(1, numba.get_num_threads())
    if plan.resolution ** 2 * samples <= SERIAL_SAMPLES:
        nw = 1
    total = 0
    if progress is not None:
        progress(0, len(tiles))
    for b0 in range(0, len(tiles), batch):
        ids = tiles[b0:b0 + batch]
        counts = np.zeros(len(ids), np.int64)
        # Static round-robin over the heaviest-first list: worker w bakes tiles w, w + nw, ...
        workers = [threading.Thread(target=bake_share, args=(ids, w, nw, counts)) for w in range(1, nw)]
        for t in workers:
            t.start()
        bake_share(ids, 0, nw, counts)
        for t in workers:
            t.join()
        total += int(counts.sum())
        if progress is not None:
            progress(min(b0 + batch, len(tiles)), len(tiles))
    return total


def plan_args(plan, samples: int, prefilter_name: str, sub=None) -> PlanArgs:
    """PlanArgs of a raster.TexelPlan at `samples` per texel (sub: footprint.sub_grid, made here if None)."""
    n = int(round(math.sqrt(samples)))
    if sub is None:
        sub = sub_grid(plan.geom, n, prefilter_name)
    return PlanArgs(plan.q, plan.geom, plan.start, plan.items, plan.resolution, plan.tile, plan.padding, n,
                    centre_order(n), sub, texel_reach(plan.geom))


def wood_args(spec4, centre_u, mode, amps, freqs, prefilter=None, bspline=False) -> WoodArgs:
    """WoodArgs of a prepared specimen (wood.model.prepare_specimen), the eq. 4 terms, a prefilter (None:
    point samples) and eq. 7 by B-spline (`bspline`)."""
    lut, thr = srgb8_luts()
    pf = (prefilter or no_prefilter()).args(spec4)
    return WoodArgs(spec4, solid(spec4, centre_u, mode, amps, freqs), pf, bool(bspline), lut, thr)


def _bake(pa: PlanArgs, wa: WoodArgs, ma, synth, plan, progress):
    res = pa.resolution
    rgb = np.zeros((res, res, 3), np.uint8)
    mask = np.zeros((res, res), np.uint8)
    syn = synth.args() if synth is not None else None
    total = run_tiles(plan, lambda ids, w, nw, counts: bake_tiles(pa, wa, ma, syn, rgb, mask, Share(ids, w, nw, counts)),
                      progress, pa.n * pa.n)
    return rgb, mask, total


def bake_texture(plan, samples, spec, centre_u, mode, amps, freqs, *, progress=None, prefilter=None, sub=None,
                 bspline=False, synth=None, spec4=None):
    """Bake the atlas of `plan` (a raster.TexelPlan): (rgb (R, R, 3) uint8 sRGB, mask (R, R) uint8,
    samples evaluated). `samples` is N*N per texel; `spec` the linear (H, W, 3) specimen, row 0 at
    the bottom; `progress(done, total)` is called before the first batch of tiles (done = 0) and after
    each; `prefilter` is a bake.wood.prefilter.Prefilter (None: point samples, the contract); `sub` its
    per-triangle sub-sample grid (footprint.sub_grid, made here when not given); `bspline` makes point
    samples read the specimen's cubic B-spline (eq. 7 by interpolation at lookup time: texture space
    divided by C); `synth` (a bake.specimen.synthesis.SynthesisMap) makes every sample read the
    specimen enlarged by synthesis; `spec4` the specimen already as the kernels read it
    (wood.model.prepare_specimen(spec), or pbr's with L).
    """
    pa = plan_args(plan, samples, (prefilter or no_prefilter()).name, sub)
    wa = wood_args(prepare_specimen(spec) if spec4 is None else spec4, centre_u, mode, amps, freqs, prefilter,
                   bspline)
    return _bake(pa, wa, no_maps(), synth, plan, progress)


def bake_pbr(plan, samples, spec, centre_u, mode, amps, freqs, *, frames, finish, progress=None,
             prefilter=None, sub=None, bspline=False, latewood=None, synth=None, spec4=None):
    """`bake_texture` with the PBR maps, in the same one pass (texture.pbr): (rgb, mask, samples
    evaluated, maps) with maps = {"mr": (R, R, 3) metallicRoughness (R 255, G roughness, B metallic 0),
    "normal": (R, R, 3) tangent-space normal map, "anisotropy": (R, R, 3) or None}. `frames` is
    pbr.frame_table of the plan's faces, `finish` a pbr.Finish, `latewood` pbr.latewood(spec) when known,
    `spec4` pbr.prepare_pbr_specimen(spec, latewood) when known."""
    pa = plan_args(plan, samples, (prefilter or no_prefilter()).name, sub)
    wa = wood_args(prepare_pbr_specimen(spec, latewood) if spec4 is None else spec4, centre_u, mode, amps, freqs,
                   prefilter, bspline)
    ma = maps_args(plan.resolution, frames, finish, relief_l(wa.spec4, 0.5 * float(np.median(texel_reach(plan.geom)))))
    rgb, mask, total = _bake(pa, wa, ma, synth, plan, progress)
    return rgb, mask, total, {"mr": ma.mr, "normal": ma.nrm, "anisotropy": ma.ani if finish.anisotropy > 0 else None}


def kernels_cached() -> bool:
    """Whether numba's cache for this source version already holds the bake kernel."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return not folder or any(Path(folder).rglob("bake.bake_tiles*.nbi"))
