"""Packing of the fast charts with xatlas (`Atlas.add_uv_mesh`: packing only, no re-charting, no
mirroring): brute force at a capped resolution, a few variants (scale guess, quarter turns chosen by
xatlas, charts turned to their smallest box) side by side in forked children and the largest UV area
kept; a packing that is not square is packed again into a fixed square. A child never destroys its
Atlas (xatlas's destructor was seen to deadlock)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.atlas.charts import orient_boxes
from bake.atlas.forked import run_forked
from bake.atlas.stretch import uv_areas
from bake.children import cpu_count

PACK_RES = 512      # xatlas packs the charts at resolution / scale, scale = ceil(resolution / PACK_RES) (padding
                    # scaled alike, rounded up): brute-force packing costs the same at every resolution
HALF_PAD = True     # xatlas dilates every chart raster by the padding and keeps them disjoint: gap = 2 x pad
BRUTE_FORCE = True  # xatlas tries every position for every chart (else 4096 random ones)
PACK_FILL = 0.45    # first guess of UV area / atlas area that sets the packing scale


def chart_vertices(chart: np.ndarray, faces: np.ndarray, nverts: int):
    """Chart-local vertices: (unique keys chart * nverts + vertex, per-corner index into them (F, 3))."""
    key = chart[:, None].astype(np.int64) * np.int64(nverts) + faces
    uniq, inv = np.unique(key.reshape(-1), return_inverse=True)
    return uniq, inv.reshape(-1, 3)


SQUARE_BELOW = 0.95   # pack_xatlas: a packing whose short side is under this fraction of its long one ...
SQUARE_TRIES = 3      # ... is packed again into a fixed square, scaled to fill it, smaller until it fits


def _xatlas_pack(vert_uv, idx, tpu, pad, resolution: int, rotate: bool = False):
    """One xatlas packing of the charts (`Atlas.add_uv_mesh`) at `tpu` texels per unit, `pad` texels
    apart: `resolution` 0 grows one atlas as needed, else atlases of that size, as many as it takes."""
    atlas = xatlas_module().Atlas()
    atlas.add_uv_mesh(np.ascontiguousarray(vert_uv * tpu, np.float32), idx)
    po = xatlas_module().PackOptions()
    po.resolution = int(resolution)
    po.padding = pad
    po.bilinear = False          # the gap is `pad` texels between conservative chart rasters
    po.texels_per_unit = 1.0
    po.rotate_charts = rotate    # xatlas "rotates" by swapping u and v: a mirror (see pack_xatlas)
    po.rotate_charts_to_axis = False
    po.bruteForce = BRUTE_FORCE
    atlas.generate(xatlas_module().ChartOptions(), po)
    return atlas


def _apart(flat: np.ndarray, cid: np.ndarray, nc: int, corner_vertex: np.ndarray):
    """The charts' corners moved apart along u (xatlas must not see two charts as one): (per-corner
    local UV, per-vertex UV for xatlas, its index buffer)."""
    lo, hi = _chart_boxes(flat, cid, nc)
    step = float((hi - lo).max()) * 1.25 + 1e-12
    local = flat - lo[cid]
    local[:, 0] += cid * step
    vert_uv = np.zeros((int(corner_vertex.max()) + 1, 2))
    vert_uv[corner_vertex.reshape(-1)] = local
    return local, vert_uv, np.ascontiguousarray(corner_vertex, np.uint32)


def _generate_square(vert_uv, idx, tpu, pad, target, keep):
    """The charts packed into a fixed `target` square (xatlas `resolution`: a chart that would cross
    its side wraps to the next row or column, so the packing fills the square), at `tpu`, 4 % smaller
    per try until one atlas holds them all: (atlas, width, height, tpu), or None."""
    for _ in range(SQUARE_TRIES):
        atlas = _xatlas_pack(vert_uv, idx, tpu, pad, target)
        keep.append(atlas)
        if int(atlas.atlas_count) == 1:
            return atlas, int(atlas.width), int(atlas.height), tpu
        tpu *= 0.96
    return None


def _placed_as_is(raw: np.ndarray, rigid: np.ndarray, w: int, h: int) -> bool:
    """Whether a fixed-square packing holds every chart as given: the rigid placement inside the square
    and within a texel of xatlas's own UVs, as in its growing packings (a chart too large for the
    square is shrunk or left outside it by xatlas, and its raster is then not where the chart goes)."""
    side = max(w, h, 1)
    if rigid.min() < 0.0 or rigid.max() > 1.0:
        return False
    return bool(np.abs(raw * np.array([w, h], float) - rigid * side).max() <= 1.0)


def _generate(vert_uv, idx, tpu, pad, target, rotate, max_rounds, keep):
    """xatlas packings of the charts at `tpu` texels per unit, made smaller until the atlas fits
    `target` (up to `max_rounds`): (atlas, width, height, tpu, rounds). Every Atlas goes to `keep`."""
    for rounds in range(1, max_rounds + 1):
        atlas = _xatlas_pack(vert_uv, idx, tpu, pad, 0, rotate)   # one atlas, grown: its size says if the gap holds
        keep.append(atlas)
        w, h = int(atlas.width), int(atlas.height)
        if max(w, h) <= target or rounds == max_rounds:
            return atlas, w, h, tpu, rounds
        tpu *= target / max(w, h) * 0.98
    raise AssertionError("unreachable")


def xatlas_module():
    """xatlas, imported where it packs (a packing child): the parent never loads it."""
    import xatlas  # lazy: in the packing child only
    return xatlas


def _swapped(out: np.ndarray, local: np.ndarray, chart: np.ndarray, nc: int) -> np.ndarray:
    """Per chart: whether xatlas swapped its u and v (its packed faces' signed area has the other sign)."""
    def signed(q):
        return (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1]) - (q[:, 2, 0] - q[:, 0, 0]) * (q[:, 1, 1] - q[:, 0, 1])
    return np.bincount(chart, weights=signed(out) * signed(local), minlength=nc) < 0


ROTATE = True   # pack_xatlas: let xatlas choose which charts to turn (see there)


def pack_xatlas(uv: np.ndarray, chart: np.ndarray, nc: int, corner_vertex: np.ndarray, resolution: int,
                padding: int, *, scale: int | None = None, fill: float = PACK_FILL, max_rounds: int = 4,
                rotate: bool | None = None, orient: bool = False, square: bool = False):
    """Pack the charts' planar coordinates with xatlas (`Atlas.add_uv_mesh`, no re-charting). xatlas
    turns a chart by swapping u and v, which mirrors it; with `rotate`, it packs once so, the charts it
    swapped are turned a quarter (a true rotation, whose box is the swapped one) and all is packed again
    without xatlas's turning: its packer stacks equal long charts into one column when none may turn.
    `orient`: each chart first turned to its smallest box (bake.atlas.charts.orient_boxes). With
    `square`, a packing whose sides differ by more than SQUARE_BELOW is packed again into the fixed
    square (`_generate_square`) and kept if it covers more of it. Returns (per-corner UV (F, 3, 2) stretched
    onto [0,1]^2, gap in final texels, xatlas's utilisation, rounds)."""
    if orient:
        uv = orient_boxes(uv, chart, nc)
    flat = np.ascontiguousarray(uv.reshape(-1, 2))
    cid = np.repeat(chart, 3)
    total = float(uv_areas(uv).sum())
    scale = int(scale) if scale else max(1, -(-int(resolution) // PACK_RES))
    target = max(16, int(resolution) // scale)
    pad = -(-int(padding) // (2 * scale)) if HALF_PAD else -(-int(padding) // scale)
    tpu = math.sqrt(fill * target * target / max(total, 1e-300))
    keep = []      # every Atlas stays alive: xatlas::Destroy can deadlock joining its task threads
    passes = (True, False) if (ROTATE if rotate is None else rotate) else (False,)
    rounds_all = 0
    for turn in passes:
        local, vert_uv, idx = _apart(flat, cid, nc, corner_vertex)
        atlas, w, h, tpu, rounds = _generate(vert_uv, idx, tpu, pad, target, turn, max_rounds, keep)
        rounds_all += rounds
        vmap, ix, out = atlas[0]
        packed = np.asarray(out, np.float64)[np.asarray(ix, np.int64)]      # (F, 3, 2), normalised by w, h
        if not np.array_equal(np.asarray(vmap, np.int64)[np.asarray(ix, np.int64)], corner_vertex):
            raise RuntimeError("xatlas reordered the charts' vertices")
        if turn:
            quarter = _swapped(packed, local.reshape(-1, 3, 2), chart, nc)[cid]
            if not quarter.any():
                break                   # xatlas turned nothing: this packing is the one
            flat = np.where(quarter[:, None], np.column_stack([-flat[:, 1], flat[:, 0]]), flat)
    packed = _rigid(packed, local.reshape(-1, 3, 2) * tpu, chart, nc, w, h)
    gap = (2 if HALF_PAD else 1) * pad * resolution / max(w, h, 1)
    util = float(np.mean(atlas.utilization))
    if square and min(w, h) < SQUARE_BELOW * max(w, h):
        sq = _generate_square(vert_uv, idx, tpu * math.sqrt(target * target / max(w * h, 1)) * 0.98, pad, target,
                              keep)
        if sq is not None:
            atlas, w2, h2, tpu2 = sq
            vmap, ix, out = atlas[0]
            if np.array_equal(np.asarray(vmap, np.int64)[np.asarray(ix, np.int64)], corner_vertex):
                raw = np.asarray(out, np.float64)[np.asarray(ix, np.int64)]
                p2 = _rigid(raw, local.reshape(-1, 3, 2) * tpu2, chart, nc, w2, h2)
                rounds_all += 1
                if _placed_as_is(raw, p2, w2, h2) and _uv_area(p2) > _uv_area(packed):
                    packed, util = p2, float(np.mean(atlas.utilization))
                    gap = (2 if HALF_PAD else 1) * pad * resolution / max(w2, h2, 1)
    return packed, float(gap), util, rounds_all


@njit(cache=True)
def _rigid_kernel(packed, local, chart, nc, w, h):
    """`_rigid`'s work: per chart the median offset (texels, per axis) of its corners placed inside the
    atlas, then every corner = its local position + its chart's offset, over the larger of (w, h): xatlas
    normalises u by the width and v by the height, which stretched a non-square packing's texels (a 20 m
    beam's by 10x, a cube's by 1.26)."""
    nf = chart.shape[0]
    count = np.zeros(nc + 1, np.int64)
    for f in range(nf):
        for j in range(3):
            u, v = packed[f, j, 0], packed[f, j, 1]
            if 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0:
                count[chart[f] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    buf = np.empty((start[-1], 2))
    for f in range(nf):
        c = chart[f]
        for j in range(3):
            u, v = packed[f, j, 0], packed[f, j, 1]
            if 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0:
                buf[fill[c], 0] = u * w - local[f, j, 0]
                buf[fill[c], 1] = v * h - local[f, j, 1]
                fill[c] += 1
    res = np.zeros((nc, 2))
    for c in range(nc):
        if start[c + 1] > start[c]:
            for a in range(2):
                res[c, a] = np.median(buf[start[c]:start[c + 1], a])
    out = np.empty_like(local)
    side = max(w, h, 1.0)     # both axes by the larger side: square texels whatever the packing's shape
    for f in range(nf):
        c = chart[f]
        for j in range(3):
            out[f, j, 0] = (local[f, j, 0] + res[c, 0]) / side
            out[f, j, 1] = (local[f, j, 1] + res[c, 1]) / side
    return out


@njit(cache=True)
def _chart_boxes(flat, cid, nc):
    """Per chart: the (lo, hi) corners of its points' bounding box."""
    lo = np.full((nc, 2), np.inf)
    hi = np.full((nc, 2), -np.inf)
    for k in range(cid.shape[0]):
        c = cid[k]
        for a in range(2):
            x = flat[k, a]
            if x < lo[c, a]:
                lo[c, a] = x
            if x > hi[c, a]:
                hi[c, a] = x
    return lo, hi


def _rigid(packed: np.ndarray, local: np.ndarray, chart: np.ndarray, nc: int, w: int, h: int) -> np.ndarray:
    """The packing as what it is, one translation per chart: each chart's offset (the median over its
    corners that xatlas placed inside the atlas) applied to all its corners, in float64. xatlas leaves
    a vertex only sliver faces (zero area in float32) use where it was, far outside the atlas, and
    rounds the rest to float32; a chart moved rigidly has neither fault."""
    return _rigid_kernel(np.ascontiguousarray(packed, np.float64), np.ascontiguousarray(local, np.float64),
                         np.ascontiguousarray(chart, np.int64), int(nc), float(w), float(h))


def pack_pages(uv: np.ndarray, chart: np.ndarray, nc: int, corner_vertex: np.ndarray, page: int, padding: int,
               px_per_unit: float):
    """The charts at `px_per_unit` texels per unit of their planar coordinates, packed into as many
    `page` x `page` squares as they need (xatlas at a fixed resolution and scale opens another atlas
    for what does not fit), unturned, each page with a border of half the chart gap so that pages laid
    side by side keep the gap. Every chart must fit a page. Returns (per-corner UV (F, 3, 2) in its
    page's [0, 1]^2, page of each face (F,), gap in texels, page count)."""
    flat = np.ascontiguousarray(uv.reshape(-1, 2))
    cid = np.repeat(chart, 3)
    scale = max(1, -(-int(page) // PACK_RES))
    target = max(16, int(page) // scale)
    pad = -(-int(padding) // (2 * scale)) if HALF_PAD else -(-int(padding) // scale)
    inner = target - 2 * pad
    tpu = float(px_per_unit) / scale
    lo, hi = _chart_boxes(flat, cid, nc)
    if float((hi - lo).max()) * tpu > inner - 2:
        raise ValueError("a chart is larger than a page")
    local, vert_uv, idx = _apart(flat, cid, nc, corner_vertex)
    atlas = _xatlas_pack(vert_uv, idx, tpu, pad, inner)
    vmap, ix, out = atlas[0]
    ix = np.asarray(ix, np.int64)
    if not np.array_equal(np.asarray(vmap, np.int64)[ix], corner_vertex):
        raise RuntimeError("xatlas reordered the charts' vertices")
    vpage = np.asarray(atlas.get_mesh_vertex_assignment(0)[0], np.int64)
    face_page = vpage[ix[:, 0]]
    w, h = int(atlas.width), int(atlas.height)
    packed = _rigid(np.asarray(out, np.float64)[ix], local.reshape(-1, 3, 2) * tpu, chart, nc, w, h)
    packed = (packed * max(w, h, 1) + pad) * scale / float(page)
    gap = (2 if HALF_PAD else 1) * pad * scale
    return packed, face_page, float(gap), int(atlas.atlas_count)


PACK_TIMEOUT_S = 60.0   # a packing child that has not answered by then is killed (and tried once more)


def pack_xatlas_isolated(*args, timeout: float = PACK_TIMEOUT_S, **kw):
    """`pack_xatlas` in a forked child that sends its result back and leaves with os._exit, so xatlas's
    Atlas is never destroyed: its destructor joins xatlas's task threads and was seen to deadlock
    (a bake hung in xatlas::Destroy -> TaskScheduler::~TaskScheduler). A child that hangs anyway is
    killed after `timeout` and the packing tried once more. Without fork (Windows), in this process."""

    for _attempt in range(2):
        kind, value = run_forked([(pack_xatlas, args, kw)], timeout)[0]
        if kind == "ok":
            return value
        if value.startswith("no answer"):             # xatlas is deterministic: a hang would hang again
            raise RuntimeError(f"xatlas packing did not answer within {timeout:g} s")
        if value == "the child died" or value.startswith("unreadable answer"):
            value = "xatlas packing died"
        else:
            raise RuntimeError(value)                 # pack_xatlas itself failed: again would not help
    raise RuntimeError(value)


class Variant(NamedTuple):
    """One way pack_xatlas_best packs: the scale guess, xatlas's turns, the smallest boxes, the square repacking."""
    fill: float
    rotate: bool = ROTATE
    orient: bool = False
    square: bool = False


# pack_xatlas_best: one packing per variant, side by side (one per core), the largest UV area wins: turned,
# oriented and squared at 0.45, and as before this (principal axes, unturned, as xatlas grew it) at 0.5
# (docs/unwrap.md). The square repacking brute-forces a whole square: in the first variant only.
PACK_FILLS = (Variant(0.45, True, True, True), Variant(0.5, False))


def _variants(fills) -> list:
    """Packing variants: a Variant, a tuple of its fields, or a bare fill."""
    return [Variant(*((f,) if np.isscalar(f) else tuple(f))) for f in fills]


def _uv_area(packed: np.ndarray) -> float:
    """The UV area of a packing's corner UVs (F, 3, 2): the fraction of the square it covers."""
    return float(uv_areas(packed).sum())


ONE_CHILD_FACES = 4096   # pack_xatlas_best: up to this many faces, the packings share one child per core


def _pack_each(args, fills) -> list:
    """[("ok", pack_xatlas(*args, **variant)) | ("error", text) for each variant of fills], one after the other (in one
    child: for a small mesh a second fork costs about what a packing does, 20-30 ms)."""
    out = []
    for v in fills:
        try:
            out.append(("ok", pack_xatlas(*args, **v._asdict())))
        except Exception as exc:  # noqa: BLE001 - reported as run_forked reports a child's error
            out.append(("error", f"{type(exc).__name__}: {exc}"))
    return out


def pack_xatlas_best(uv: np.ndarray, chart: np.ndarray, nc: int, corner_vertex: np.ndarray, resolution: int,
                     padding: int, *, fills=None, timeout: float = PACK_TIMEOUT_S):
    """`pack_xatlas` once per variant in `fills` (PACK_FILLS; Variants, their tuples or bare fills), in
    forked children at the same time (one per variant; bake.atlas.forked), and the packing that covers
    the most of the square kept (ties: the first). xatlas's layout is sensitive to the scale and the
    charts' turns, so a few tries lift the UV area for about the wall time of the slowest. If no child
    answers, `pack_xatlas_isolated` (which tries once more) with the first variant."""

    args = (uv, chart, nc, corner_vertex, resolution, padding)
    fills = _variants(PACK_FILLS if fills is None else fills)
    results = None
    if len(chart) <= ONE_CHILD_FACES:   # a few faces: the packings shared by one child per core, each in turn
        k = max(1, min(len(fills), cpu_count()))
        answers = run_forked([(_pack_each, (args, tuple(fills[i::k])), {}) for i in range(k)], timeout)
        if all(kind == "ok" for kind, _ in answers):
            results = [None] * len(fills)
            for i, (_, value) in enumerate(answers):
                results[i::k] = value
        # else a child that died or hung: one child per variant below
    if results is None:
        results = run_forked([(pack_xatlas, args, v._asdict()) for v in fills], timeout)
    best = None
    for kind, value in results:
        if kind == "ok" and (best is None or _uv_area(value[0]) > _uv_area(best[0])):
            best = value
    if best is None:
        if all(kind == "error" and value.startswith("no answer") for kind, value in results):
            raise RuntimeError(f"xatlas packing did not answer within {timeout:g} s")
        return pack_xatlas_isolated(*args, **fills[0]._asdict(), timeout=timeout)
    return best
