"""Packing of the fast charts with xatlas (`Atlas.add_uv_mesh`: packing only, no re-charting, no
rotation): brute force at a capped resolution, two scale guesses side by side in forked children and
the larger UV area kept; a child never destroys its Atlas (xatlas's destructor was seen to deadlock)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bake.atlas.forked import run_forked
from bake.atlas.stretch import uv_areas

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


def pack_xatlas(uv: np.ndarray, chart: np.ndarray, nc: int, corner_vertex: np.ndarray, resolution: int,
                padding: int, *, scale: int | None = None, fill: float = PACK_FILL, max_rounds: int = 4):
    """Pack the charts' planar coordinates with xatlas (`Atlas.add_uv_mesh`, no re-charting, no rotation,
    so no chart is mirrored). Returns (per-corner UV (F, 3, 2) stretched onto [0,1]^2, gap in final
    texels, xatlas's utilisation, rounds)."""
    import xatlas  # in the packing child only: the parent never loads xatlas

    flat = uv.reshape(-1, 2)
    cid = np.repeat(chart, 3)
    lo, hi = _chart_boxes(np.ascontiguousarray(flat), cid, nc)
    step = float((hi - lo).max()) * 1.25 + 1e-12
    local = flat - lo[cid]
    local[:, 0] += cid * step       # charts apart in the input: xatlas must not see two charts as one
    total = float(uv_areas(uv).sum())
    scale = int(scale) if scale else max(1, -(-int(resolution) // PACK_RES))
    target = max(16, int(resolution) // scale)
    pad = -(-int(padding) // (2 * scale)) if HALF_PAD else -(-int(padding) // scale)
    nv = int(corner_vertex.max()) + 1
    vert_uv = np.zeros((nv, 2))
    vert_uv[corner_vertex.reshape(-1)] = local
    idx = np.ascontiguousarray(corner_vertex, np.uint32)
    tpu = math.sqrt(fill * target * target / max(total, 1e-300))
    keep = []      # every Atlas stays alive: xatlas::Destroy can deadlock joining its task threads
    for rounds in range(1, max_rounds + 1):
        atlas = xatlas.Atlas()
        keep.append(atlas)
        atlas.add_uv_mesh(np.ascontiguousarray(vert_uv * tpu, np.float32), idx)
        po = xatlas.PackOptions()
        po.resolution = 0           # one atlas, grown as needed; its size tells whether the gap holds
        po.padding = pad
        po.bilinear = False          # the gap is `pad` texels between conservative chart rasters
        po.texels_per_unit = 1.0
        po.rotate_charts = False
        po.rotate_charts_to_axis = False
        po.bruteForce = BRUTE_FORCE
        atlas.generate(xatlas.ChartOptions(), po)
        w, h = int(atlas.width), int(atlas.height)
        if max(w, h) <= target or rounds == max_rounds:
            break
        tpu *= target / max(w, h) * 0.98
    vmap, ix, out = atlas[0]
    packed = np.asarray(out, np.float64)[np.asarray(ix, np.int64)]      # (F, 3, 2), normalised by w, h
    if not np.array_equal(np.asarray(vmap, np.int64)[np.asarray(ix, np.int64)], corner_vertex):
        raise RuntimeError("xatlas reordered the charts' vertices")
    packed = _rigid(packed, local.reshape(-1, 3, 2) * tpu, chart, nc, w, h)
    gap = (2 if HALF_PAD else 1) * pad * resolution / max(w, h, 1)
    return packed, float(gap), float(np.mean(atlas.utilization)), rounds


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


PACK_FILLS = (0.45, 0.5)   # pack_xatlas_best: one packing per fill, side by side; the largest UV area wins


def _uv_area(packed: np.ndarray) -> float:
    """The UV area of a packing's corner UVs (F, 3, 2): the fraction of the square it covers."""
    return float(uv_areas(packed).sum())


ONE_CHILD_FACES = 4096   # pack_xatlas_best: up to this many faces, the packings share one child


def _pack_each(args, fills) -> list:
    """[("ok", pack_xatlas(*args, fill=f)) | ("error", text) for f in fills], one after the other (in one
    child: for a small mesh a second fork costs about what a packing does, 20-30 ms)."""
    out = []
    for f in fills:
        try:
            out.append(("ok", pack_xatlas(*args, fill=float(f))))
        except Exception as exc:  # noqa: BLE001 - reported as run_forked reports a child's error
            out.append(("error", f"{type(exc).__name__}: {exc}"))
    return out


def pack_xatlas_best(uv: np.ndarray, chart: np.ndarray, nc: int, corner_vertex: np.ndarray, resolution: int,
                     padding: int, *, fills=PACK_FILLS, timeout: float = PACK_TIMEOUT_S):
    """`pack_xatlas` once per packing scale guess in `fills`, in forked children at the same time (one
    per core; bake.atlas.forked), and the packing that covers the most of the square kept (ties: the
    first). xatlas's layout is sensitive to the scale (its chart rasters change), so two tries lift
    the UV area by ~0.01-0.03 for the wall time of one. If no child answers, `pack_xatlas_isolated`
    (which tries once more) with the first fill."""

    args = (uv, chart, nc, corner_vertex, resolution, padding)
    results = None
    if len(chart) <= ONE_CHILD_FACES:   # a few faces: both packings in one child, one after the other
        kind, value = run_forked([(_pack_each, (args, tuple(fills)), {})], timeout)[0]
        results = value if kind == "ok" else None    # a child that died or hung: one child per fill below
    if results is None:
        results = run_forked([(pack_xatlas, args, {"fill": float(f)}) for f in fills], timeout)
    best = None
    for kind, value in results:
        if kind == "ok" and (best is None or _uv_area(value[0]) > _uv_area(best[0])):
            best = value
    if best is None:
        if all(kind == "error" and value.startswith("no answer") for kind, value in results):
            raise RuntimeError(f"xatlas packing did not answer within {timeout:g} s")
        return pack_xatlas_isolated(*args, fill=float(fills[0]), timeout=timeout)
    return best
