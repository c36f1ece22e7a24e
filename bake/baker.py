"""The bake kernel: per tile, rasterise sub-samples, find gutter owners, evaluate the wood at
every sub-sample, average in linear light and store 8-bit sRGB. Compiled, tiles in parallel.

Tiles are independent (each rasterises its own window = tile + padding halo), so the output
is identical whatever the tile size, and peak memory is bounded by the tile, not the atlas.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .colour import encode_srgb8
from .raster import centre_order, gutter_owners, primary_owners, raster_subsamples
from .wood import wood_sample

COVERED, GUTTER = 1, 2


@njit(cache=True, inline="always")
def _texel(geom, spec, centre_u, mode, amps, freqs, n, i, k, sid, sy0, sx0, owner, fixed):
    """Average (linear) of the n x n sub-samples of texel (i, k); `fixed` forces `owner` for all."""
    ar = 0.0
    ag = 0.0
    ab = 0.0
    inv_n = 1.0 / n
    for b in range(n):
        sy = k + (b + 0.5) * inv_n
        for a in range(n):
            sx = i + (a + 0.5) * inv_n
            t = owner
            if not fixed:
                s = sid[sy0 + b, sx0 + a]
                if s >= 0:
                    t = s
            dx = sx - geom[t, 0]
            dy = sy - geom[t, 1]
            x = np.float32(geom[t, 2] + geom[t, 5] * dx + geom[t, 8] * dy)
            y = np.float32(geom[t, 3] + geom[t, 6] * dx + geom[t, 9] * dy)
            z = np.float32(geom[t, 4] + geom[t, 7] * dx + geom[t, 10] * dy)
            r, g, bb = wood_sample(x, y, z, spec, centre_u, mode, amps, freqs)
            ar += r
            ag += g
            ab += bb
    s = 1.0 / (n * n)
    return ar * s, ag * s, ab * s


@njit(cache=True, parallel=True)
def bake_tiles(q, geom, start, items, resolution, tile, padding, n, order,
               spec, centre_u, mode, amps, freqs, rgb, mask, tile_ids):
    """Bake the tiles listed in `tile_ids` into `rgb` (R, R, 3) uint8 and `mask` (R, R) uint8.

    Returns the number of wood samples evaluated.
    """
    nt = (resolution + tile - 1) // tile
    counts = np.zeros(tile_ids.shape[0], np.int64)
    for j in prange(tile_ids.shape[0]):
        tid = tile_ids[j]
        ty = tid // nt
        tx = tid % nt
        x0 = tx * tile
        y0 = ty * tile
        x1 = min(x0 + tile, resolution)
        y1 = min(y0 + tile, resolution)
        wx0 = max(x0 - padding, 0)
        wy0 = max(y0 - padding, 0)
        wx1 = min(x1 + padding, resolution)
        wy1 = min(y1 + padding, resolution)
        sid = np.full(((wy1 - wy0) * n, (wx1 - wx0) * n), -1, np.int32)
        for it in range(start[tid], start[tid + 1]):
            raster_subsamples(q, items[it], sid, wx0, wy0, n)
        prim = primary_owners(sid, n, order)
        gut = gutter_owners(prim, x0 - wx0, x1 - wx0, y0 - wy0, y1 - wy0, padding)
        cnt = 0
        for k in range(y0, y1):
            for i in range(x0, x1):
                owner = prim[k - wy0, i - wx0]
                fixed = False
                m = COVERED
                if owner < 0:
                    owner = gut[k - y0, i - x0]
                    fixed = True
                    m = GUTTER
                if owner < 0:
                    mask[k, i] = 0
                    continue
                r, g, b = _texel(geom, spec, centre_u, mode, amps, freqs, n, i, k, sid,
                                 (k - wy0) * n, (i - wx0) * n, owner, fixed)
                rgb[k, i, 0] = encode_srgb8(r)
                rgb[k, i, 1] = encode_srgb8(g)
                rgb[k, i, 2] = encode_srgb8(b)
                mask[k, i] = m
                cnt += n * n
        counts[j] = cnt
    return counts.sum()


def bake_texture(plan, samples, spec, centre_u, mode, amps, freqs, progress=None):
    """Bake the atlas of `plan` (a raster.TexelPlan): (rgb (R, R, 3) uint8 sRGB, mask (R, R) uint8,
    samples evaluated). `samples` is N*N per texel; `progress(done, total)` is called between
    batches of tiles.
    """
    n = int(round(math.sqrt(samples)))
    res, nt = plan.resolution, plan.tiles_per_side
    rgb = np.zeros((res, res, 3), np.uint8)
    mask = np.zeros((res, res), np.uint8)
    order = centre_order(n)
    tiles = np.arange(nt * nt, dtype=np.int64)
    batch = max(nt, 1) * 2
    total = 0
    for b0 in range(0, len(tiles), batch):
        total += int(bake_tiles(plan.q, plan.geom, plan.start, plan.items, res, plan.tile, plan.padding, n, order,
                                spec, np.float32(centre_u), mode, amps, freqs, rgb, mask, tiles[b0:b0 + batch]))
        if progress is not None:
            progress(min(b0 + batch, len(tiles)), len(tiles))
    return rgb, mask, total
