"""Fast charts (`--charts fast`): normal-cone region growing over the face graph, one planar
projection per chart, verified injective (packed by xatlas in bake.atlas.pack).

A chart grows best-first from a seed face over shared (manifold) edges and takes a face only while
its (lightly smoothed) normal stays within `cone_deg` of the chart's running mean normal. Each chart
is projected orthographically onto the plane of its area-weighted mean true normal, so texel density
on a face is cos(angle to that normal): the cone bounds the stretch. A chart is kept only if every
projected triangle has positive area (a face at more than `FLIP_COS` to the projection normal is cut
off into its own chart) and no two of its boundary edges cross (else it is split in two along its
principal axis, repeatedly). Small charts are merged into a neighbour when the union still fits the
cone, and boundary "teeth" (a face with two or three neighbours in another chart that fits its cone)
move over, which shortens the boundaries (less padding in the atlas). Each chart is then scaled to
the same texel density (UV area = 3D area), so only the spread within a chart shows as stretch.
For packing, `orient_boxes` turns a chart to its smallest bounding box and `split_long` halves charts
longer than a given side (bake.atlas.pack, bake.atlas.unwrap try both).
Everything is deterministic (no randomness, fixed orders).
"""

from __future__ import annotations

import heapq
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.atlas.crossings import crossing_charts
from bake.atlas.stretch import uv_areas
from bake.mesh.topology import components, face_adjacency

CONE_DEG = 45.0          # max angle between a face's (smoothed) normal and its chart's mean normal
FLIP_COS = 0.2           # a face must be within acos(0.2) = 78 deg of its chart's projection normal
SMOOTH_ITERS = 2         # normal smoothing rounds (face + its 3 neighbours) used for the growth test
MERGE_FACES = 200        # charts with fewer faces try to merge into a neighbour
MERGE_CONE_DEG = 65.0    # ... whose mean normal is within this angle of all their faces
SMOOTH_PASSES = 8        # boundary smoothing passes (0: off)
SMOOTH_SLACK_DEG = 10.0  # a boundary tooth may join a chart this much beyond the cone
SMOOTH_FLIP_COS = 0.5    # ... if its true normal is within acos(0.5) = 60 deg of the chart's mean
FILL_MIN = 0.3          # a chart filling less of its bounding box than this is split (split_sparse)
SPARSE_MIN_FACES = 2    # ... unless it has this many faces or fewer
SPARSE_ROUNDS = 0       # ... up to this many halvings
HARD_EDGES = True        # edges whose faces' true normals differ by more than the cone are never inside a chart


class ChartFaces(NamedTuple):
    """The welded mesh's faces as the charting kernels read them (numba takes the record whole)."""

    normal: np.ndarray     # (F, 3) float64 unit true normals (0 for a degenerate face)
    smoothed: np.ndarray   # (F, 3) float64 unit normals smoothed over the neighbours (the growth test)
    area: np.ndarray       # (F,) float64
    nbr: np.ndarray        # (F, 3) int64 neighbour across edge k (bake.mesh.topology.face_adjacency)


@njit(cache=True)
def _smooth(fn, area, nbr, iters):
    """Unit normals averaged (area-weighted) over each face and its edge neighbours, `iters` times."""
    nf = fn.shape[0]
    cur = np.empty((nf, 3))
    for f in range(nf):
        for a in range(3):
            cur[f, a] = fn[f, a] * area[f]
    nxt = np.empty_like(cur)
    for _ in range(iters):
        for f in range(nf):
            for a in range(3):
                nxt[f, a] = cur[f, a]
            for k in range(3):
                g = nbr[f, k]
                if g >= 0:
                    for a in range(3):
                        nxt[f, a] += cur[g, a]
        cur, nxt = nxt, cur
    for f in range(nf):
        ln = math.sqrt(cur[f, 0] ** 2 + cur[f, 1] ** 2 + cur[f, 2] ** 2)
        if ln > 0:
            for a in range(3):
                cur[f, a] /= ln
    return cur


@njit(cache=True)
def _grow(nrm, area, nbr, cos_cone, seed_order, chart, nc):
    """Best-first region growing of the unassigned faces (chart -1), in place; returns the chart count."""
    for s in seed_order:
        if chart[s] >= 0:
            continue
        cid = nc
        nc += 1
        chart[s] = cid
        sx, sy, sz = nrm[s, 0] * area[s], nrm[s, 1] * area[s], nrm[s, 2] * area[s]
        ln = math.sqrt(sx * sx + sy * sy + sz * sz) + 1e-300
        mx, my, mz = sx / ln, sy / ln, sz / ln
        heap = [(0.0, s)]
        heap.pop()
        for k in range(3):
            g = nbr[s, k]
            if g >= 0 and chart[g] < 0:
                heapq.heappush(heap, (1.0 - (nrm[g, 0] * mx + nrm[g, 1] * my + nrm[g, 2] * mz), g))
        while len(heap) > 0:
            c, g = heapq.heappop(heap)
            if chart[g] >= 0:
                continue
            d = nrm[g, 0] * mx + nrm[g, 1] * my + nrm[g, 2] * mz
            if d < cos_cone:
                continue
            chart[g] = cid
            sx += nrm[g, 0] * area[g]
            sy += nrm[g, 1] * area[g]
            sz += nrm[g, 2] * area[g]
            ln = math.sqrt(sx * sx + sy * sy + sz * sz) + 1e-300
            mx, my, mz = sx / ln, sy / ln, sz / ln
            for k in range(3):
                h = nbr[g, k]
                if h >= 0 and chart[h] < 0:
                    heapq.heappush(heap, (1.0 - (nrm[h, 0] * mx + nrm[h, 1] * my + nrm[h, 2] * mz), h))
    return nc


@njit(cache=True)
def _merge_small(chart, nc, fc, cos_cone, min_faces):
    """Merge each chart of < min_faces faces (smallest first) into the neighbouring chart whose mean
    smoothed normal is within the cone of all its faces (best worst-case); relabel 0..n-1 in first-face order."""
    nrm, area, nbr = fc.smoothed, fc.area, fc.nbr
    nf = chart.shape[0]
    count = np.zeros(nc, np.int64)
    sums = np.zeros((nc, 3))
    for f in range(nf):
        c = chart[f]
        count[c] += 1
        for a in range(3):
            sums[c, a] += nrm[f, a] * area[f]
    start = np.zeros(nc + 1, np.int64)
    for c in range(nc):
        start[c + 1] = start[c] + count[c]
    fill = start[:-1].copy()
    items = np.empty(nf, np.int64)
    for f in range(nf):
        items[fill[chart[f]]] = f
        fill[chart[f]] += 1
    parent = np.arange(nc)
    order = np.argsort(count, kind="mergesort")
    for c in order:
        if count[c] >= min_faces:
            break
        best = -1
        best_d = -2.0
        for t in range(start[c], start[c + 1]):
            f = items[t]
            for k in range(3):
                g = nbr[f, k]
                if g < 0:
                    continue
                r = chart[g]
                while parent[r] != r:
                    r = parent[r]
                if r == c or r == best:
                    continue
                ln = math.sqrt(sums[r, 0] ** 2 + sums[r, 1] ** 2 + sums[r, 2] ** 2) + 1e-300
                mx, my, mz = sums[r, 0] / ln, sums[r, 1] / ln, sums[r, 2] / ln
                worst = 2.0
                for u in range(start[c], start[c + 1]):
                    h = items[u]
                    d = nrm[h, 0] * mx + nrm[h, 1] * my + nrm[h, 2] * mz
                    if d < worst:
                        worst = d
                if worst >= cos_cone and worst > best_d:
                    best_d = worst
                    best = r
        if best >= 0:
            parent[c] = best
            for a in range(3):
                sums[best, a] += sums[c, a]
            count[best] += count[c]
    label = np.full(nc, -1, np.int64)
    out = np.empty(nf, np.int64)
    n = 0
    for f in range(nf):
        r = chart[f]
        while parent[r] != r:
            r = parent[r]
        if label[r] < 0:
            label[r] = n
            n += 1
        out[f] = label[r]
    return out, n


@njit(cache=True)
def _smooth_boundary(chart, nc, fc, cos_cone, cos_flip, passes):
    """Move "teeth" off chart boundaries, in place: a face with two or three of its edge neighbours in
    one other chart joins that chart when its (smoothed) normal is within the cone of that chart's
    mean and its true normal within `cos_flip` of the chart's mean true normal. Such a face hangs on
    its own chart by at most one edge, so no chart is cut in two. Fewer, shorter boundaries: less
    padding per chart in the atlas. Returns the faces moved."""
    nrm, fn, area, nbr = fc.smoothed, fc.normal, fc.area, fc.nbr
    nf = chart.shape[0]
    sm = np.zeros((nc, 3))
    st = np.zeros((nc, 3))
    for f in range(nf):
        c = chart[f]
        for a in range(3):
            sm[c, a] += nrm[f, a] * area[f]
            st[c, a] += fn[f, a] * area[f]
    moved = 0
    for _ in range(passes):
        changed = 0
        for f in range(nf):
            c = chart[f]
            g0, g1, g2 = nbr[f, 0], nbr[f, 1], nbr[f, 2]
            c0 = chart[g0] if g0 >= 0 else -1
            c1 = chart[g1] if g1 >= 0 else -1
            c2 = chart[g2] if g2 >= 0 else -1
            t = -1
            if c0 >= 0 and c0 != c and (c0 == c1 or c0 == c2):
                t = c0
            elif c1 >= 0 and c1 != c and c1 == c2:
                t = c1
            if t < 0:
                continue
            ls = math.sqrt(sm[t, 0] ** 2 + sm[t, 1] ** 2 + sm[t, 2] ** 2) + 1e-300
            lt = math.sqrt(st[t, 0] ** 2 + st[t, 1] ** 2 + st[t, 2] ** 2) + 1e-300
            ds = (nrm[f, 0] * sm[t, 0] + nrm[f, 1] * sm[t, 1] + nrm[f, 2] * sm[t, 2]) / ls
            dt = (fn[f, 0] * st[t, 0] + fn[f, 1] * st[t, 1] + fn[f, 2] * st[t, 2]) / lt
            if ds < cos_cone or dt < cos_flip:
                continue
            for a in range(3):
                sm[c, a] -= nrm[f, a] * area[f]
                st[c, a] -= fn[f, a] * area[f]
                sm[t, a] += nrm[f, a] * area[f]
                st[t, a] += fn[f, a] * area[f]
            chart[f] = t
            changed += 1
        moved += changed
        if changed == 0:
            break
    return moved


def _face_pairs(nbr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each pair of edge neighbours once, (f, g) with f < g."""
    f = np.repeat(np.arange(len(nbr), dtype=np.int64), 3)
    g = nbr.reshape(-1)
    once = f < g          # also drops the -1 of boundary edges
    return f[once], g[once]


def _connected_charts(chart: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, int]:
    """Relabel so every chart is edge-connected (`pairs`: `_face_pairs`): (ids 0..n-1 in first-face order, n)."""
    f, g = pairs
    same = chart[f] == chart[g]
    return components(len(chart), f[same], g[same])


@njit(cache=True)
def _project(verts, faces, fn, area, chart, nc):
    """Per-corner planar coordinates (F, 3, 2) on each chart's mean-normal plane, principal axis along u,
    and each face's cosine to its chart's projection normal."""
    nf = faces.shape[0]
    sums = np.zeros((nc, 3))
    for f in range(nf):
        for a in range(3):
            sums[chart[f], a] += fn[f, a] * area[f]
    tan = np.zeros((nc, 3))   # each chart's plane: u along tan, v along bit, projection normal nor
    bit = np.zeros((nc, 3))
    nor = np.zeros((nc, 3))
    for c in range(nc):
        ln = math.sqrt(sums[c, 0] ** 2 + sums[c, 1] ** 2 + sums[c, 2] ** 2)
        if ln == 0.0:
            nx, ny, nz = 0.0, 0.0, 1.0
        else:
            nx, ny, nz = sums[c, 0] / ln, sums[c, 1] / ln, sums[c, 2] / ln
        # a helper axis least aligned with n
        if abs(nx) <= abs(ny) and abs(nx) <= abs(nz):
            hx, hy, hz = 1.0, 0.0, 0.0
        elif abs(ny) <= abs(nz):
            hx, hy, hz = 0.0, 1.0, 0.0
        else:
            hx, hy, hz = 0.0, 0.0, 1.0
        tx, ty, tz = hy * nz - hz * ny, hz * nx - hx * nz, hx * ny - hy * nx
        lt = math.sqrt(tx * tx + ty * ty + tz * tz)
        tx, ty, tz = tx / lt, ty / lt, tz / lt
        bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
        tan[c, 0], tan[c, 1], tan[c, 2] = tx, ty, tz
        bit[c, 0], bit[c, 1], bit[c, 2] = bx, by, bz
        nor[c, 0], nor[c, 1], nor[c, 2] = nx, ny, nz
    uv = np.empty((nf, 3, 2))
    cosn = np.empty(nf)
    for f in range(nf):
        c = chart[f]
        for j in range(3):
            v = faces[f, j]
            uv[f, j, 0] = verts[v, 0] * tan[c, 0] + verts[v, 1] * tan[c, 1] + verts[v, 2] * tan[c, 2]
            uv[f, j, 1] = verts[v, 0] * bit[c, 0] + verts[v, 1] * bit[c, 1] + verts[v, 2] * bit[c, 2]
        cosn[f] = fn[f, 0] * nor[c, 0] + fn[f, 1] * nor[c, 1] + fn[f, 2] * nor[c, 2]
    # principal axis per chart (area-weighted corner covariance) onto u: packs tighter
    mw, msx, msy = np.zeros(nc), np.zeros(nc), np.zeros(nc)        # weight, sum x, sum y
    msxx, msxy, msyy = np.zeros(nc), np.zeros(nc), np.zeros(nc)    # sums of x x, x y, y y
    for f in range(nf):
        c = chart[f]
        w = area[f] / 3.0
        for j in range(3):
            x, y = uv[f, j, 0], uv[f, j, 1]
            mw[c] += w
            msx[c] += w * x
            msy[c] += w * y
            msxx[c] += w * x * x
            msxy[c] += w * x * y
            msyy[c] += w * y * y
    cos_a, sin_a = np.zeros(nc), np.zeros(nc)
    for c in range(nc):
        w = max(mw[c], 1e-300)
        mx, my = msx[c] / w, msy[c] / w
        cxx = msxx[c] / w - mx * mx
        cxy = msxy[c] / w - mx * my
        cyy = msyy[c] / w - my * my
        ang = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
        cos_a[c], sin_a[c] = math.cos(ang), math.sin(ang)
    for f in range(nf):
        c = chart[f]
        co, si = cos_a[c], sin_a[c]
        for j in range(3):
            x, y = uv[f, j, 0], uv[f, j, 1]
            uv[f, j, 0] = co * x + si * y
            uv[f, j, 1] = -si * x + co * y
    return uv, cosn


@njit(cache=True)
def _box_angles(pts, starts):
    """Per chart (its points `pts[starts[c]:starts[c + 1]]`, sorted by x then y): (cos, sin) of the turn
    that lays its smallest-area bounding box axis-aligned, long side along u. The box's sides lie along
    a convex hull edge (tried in turn); a rectangle or a square then fills its box, where the principal
    axis of a two-triangle square is its diagonal (a diamond filling half its box). A chart whose
    principal axes' box is as small stays as it is."""
    nc = starts.shape[0] - 1
    cos_a = np.ones(nc)
    sin_a = np.zeros(nc)
    hull = np.empty((pts.shape[0] + 1, 2))
    for c in range(nc):
        a, b = starts[c], starts[c + 1]
        k = 0
        for i in range(a, b):            # lower hull (Andrew's monotone chain)
            while k >= 2 and ((hull[k - 1, 0] - hull[k - 2, 0]) * (pts[i, 1] - hull[k - 2, 1])
                              - (hull[k - 1, 1] - hull[k - 2, 1]) * (pts[i, 0] - hull[k - 2, 0])) <= 0.0:
                k -= 1
            hull[k, 0], hull[k, 1] = pts[i, 0], pts[i, 1]
            k += 1
        low = k + 1
        for i in range(b - 2, a - 1, -1):    # upper hull
            while k >= low and ((hull[k - 1, 0] - hull[k - 2, 0]) * (pts[i, 1] - hull[k - 2, 1])
                                - (hull[k - 1, 1] - hull[k - 2, 1]) * (pts[i, 0] - hull[k - 2, 0])) <= 0.0:
                k -= 1
            hull[k, 0], hull[k, 1] = pts[i, 0], pts[i, 1]
            k += 1
        n = k - 1                         # the last point repeats the first
        if n < 2:
            continue
        step = max(1, n // 256)           # a hull of thousands of points: 256 of its edges are enough
        u0, u1, v0, v1 = np.inf, -np.inf, np.inf, -np.inf
        for j in range(n):
            u0, u1, v0, v1 = min(u0, hull[j, 0]), max(u1, hull[j, 0]), min(v0, hull[j, 1]), max(v1, hull[j, 1])
        best = (u1 - u0) * (v1 - v0)      # the principal axes' box, kept unless larger
        for e in range(0, n, step):
            dx, dy = hull[e + 1, 0] - hull[e, 0], hull[e + 1, 1] - hull[e, 1]
            ln = math.sqrt(dx * dx + dy * dy)
            if ln == 0.0:
                continue
            co, si = dx / ln, dy / ln
            u0, u1, v0, v1 = np.inf, -np.inf, np.inf, -np.inf
            for j in range(n):
                u = co * hull[j, 0] + si * hull[j, 1]
                v = -si * hull[j, 0] + co * hull[j, 1]
                u0, u1, v0, v1 = min(u0, u), max(u1, u), min(v0, v), max(v1, v)
            if (u1 - u0) * (v1 - v0) < best * (1.0 - 1e-9):
                best = (u1 - u0) * (v1 - v0)
                if v1 - v0 > u1 - u0:     # long side along u
                    co, si = -si, co
                cos_a[c], sin_a[c] = co, si
    return cos_a, sin_a


def orient_boxes(uv: np.ndarray, chart: np.ndarray, nc: int) -> np.ndarray:
    """Each chart turned in its plane (no mirror) so its smallest bounding box is axis-aligned with the
    long side along u: xatlas packs the charts unrotated, by their rasters' boxes."""
    flat = uv.reshape(-1, 2)
    cid = np.repeat(chart, 3)
    order = np.lexsort((flat[:, 1], flat[:, 0], cid))
    starts = np.searchsorted(cid[order], np.arange(nc + 1))
    co, si = _box_angles(np.ascontiguousarray(flat[order]), starts.astype(np.int64))
    c, s = co[chart][:, None], si[chart][:, None]
    x, y = uv[..., 0], uv[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def _split(chart, nc, uv, bad):
    """Split every bad chart in two at the median of its faces' centroids along its principal (u) axis."""
    chart = chart.copy()
    cen = uv[:, :, 0].mean(axis=1)
    for c in np.flatnonzero(bad):
        sel = np.flatnonzero(chart == c)
        x = cen[sel]
        med = np.median(x)
        chart[sel[x > med]] = nc
        nc += 1
    return chart, nc


EQUALISE = True          # scale each chart to the atlas's mean texel density (see _equalise)


def _equalise(uv: np.ndarray, chart: np.ndarray, nc: int, area: np.ndarray) -> np.ndarray:
    """Scale each chart's projection about its origin so its UV area / 3D area is 1: a projected chart
    is denser the flatter it is (cos of its faces), and equal chart densities leave only the spread
    within each chart in the atlas's texel stretch."""
    a3 = np.bincount(chart, weights=area, minlength=nc)
    a2 = np.bincount(chart, weights=uv_areas(uv), minlength=nc)
    k = np.sqrt(np.where(a2 > 0, a3 / np.where(a2 > 0, a2, 1.0), 1.0))
    return uv * k[chart][:, None, None]


class Charting(NamedTuple):
    """A welded mesh as the charting reads it: positions, faces, face records, double areas, the
    face-pair list of the chart graph, and the cone's cosine."""

    verts: np.ndarray
    faces: np.ndarray
    fc: ChartFaces
    dbl: np.ndarray
    pairs: tuple
    cos_cone: float


def charting_of(verts: np.ndarray, faces: np.ndarray, cone_deg: float = CONE_DEG) -> Charting:
    """The face records of a welded mesh; edges whose two faces' true normals are more than the cone
    apart (hard edges: a box's, a CAD part's) are cut from the chart graph, so no chart, smoothing
    or merge crosses them."""
    verts = np.ascontiguousarray(verts, np.float64)
    faces = np.ascontiguousarray(faces, np.int64)
    p = verts[faces]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    cr = np.stack([d1[:, 1] * d2[:, 2] - d1[:, 2] * d2[:, 1], d1[:, 2] * d2[:, 0] - d1[:, 0] * d2[:, 2],
                   d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]], axis=1)
    dbl = np.linalg.norm(cr, axis=1)
    area = 0.5 * dbl
    fn = cr / np.where(dbl > 0, dbl, 1.0)[:, None]
    nbr = face_adjacency(faces)
    cos_cone = math.cos(math.radians(cone_deg))
    if HARD_EDGES:
        g = np.maximum(nbr, 0)
        hard = (nbr >= 0) & (np.einsum("fa,fka->fk", fn, fn[g]) < cos_cone)
        nbr = np.where(hard, -1, nbr)
    fc = ChartFaces(fn, _smooth(fn, area, nbr, SMOOTH_ITERS), area, nbr)
    return Charting(verts, faces, fc, dbl, _face_pairs(nbr), cos_cone)


def _singles(chart: np.ndarray, nc: int, bad: np.ndarray) -> tuple[np.ndarray, int]:
    """Every face of a bad chart becomes a chart of its own (a single triangle is always injective)."""
    chart = chart.copy()
    sel = np.flatnonzero(bad[chart].astype(bool))
    chart[sel] = nc + np.arange(len(sel))
    return chart, nc + len(sel)


def verified(cg: Charting, chart: np.ndarray, nc: int, max_rounds: int = 32, bad: np.ndarray | None = None,
             alone: np.ndarray | None = None):
    """Charts made injective: connected, no face steeper than FLIP_COS to its chart's plane (regrown on
    its own), no boundary crossing (split in two along the principal axis, repeatedly; after
    `max_rounds` a chart still crossing is cut into single faces, so this always ends). `bad`: charts
    to split first; `alone`: faces to make charts of their own first (found overlapping after packing:
    a scan's wrinkle whose one-ring wraps twice round a vertex, all triangles positive, no boundary
    crossing). Returns (chart, equalised planar UV, count, splits)."""
    fc, verts, faces, dbl = cg.fc, cg.verts, cg.faces, cg.dbl
    splits = 0
    if alone is not None and alone.any():
        chart = chart.copy()
        sel = np.flatnonzero(alone)
        chart[sel] = nc + np.arange(len(sel))
        nc += len(sel)
    if bad is not None and bad.any():
        uv, _ = _project(verts, faces, fc.normal, fc.area, chart, nc)
        splits += int(bad.sum())
        chart, nc = _split(chart, nc, uv, bad)
    for rnd in range(max_rounds + 1):
        chart, nc = _connected_charts(chart, cg.pairs)
        uv, cosn = _project(verts, faces, fc.normal, fc.area, chart, nc)
        flip = (cosn < FLIP_COS) & (dbl > 0)
        if flip.any():
            # faces too steep for their chart's plane: regrow them as charts of their own
            chart[flip] = -1
            nc = _grow(fc.normal, fc.area, fc.nbr, cg.cos_cone, np.flatnonzero(flip).astype(np.int64), chart, nc)
            continue
        bad = crossing_charts(uv, faces, fc.nbr, chart, nc)
        if not bad.any():
            return chart, (_equalise(uv, chart, nc, fc.area) if EQUALISE else uv), nc, splits
        splits += int(bad.sum())
        chart, nc = _split(chart, nc, uv, bad) if rnd < max_rounds else _singles(chart, nc, bad)
    chart, nc = _connected_charts(chart, cg.pairs)      # only singles and injective charts are left
    uv, _ = _project(verts, faces, fc.normal, fc.area, chart, nc)
    return chart, (_equalise(uv, chart, nc, fc.area) if EQUALISE else uv), nc, splits


def chart_fill(uv: np.ndarray, chart: np.ndarray, nc: int) -> np.ndarray:
    """Per chart: its UV area over the area of its bounding box (axis-aligned, as xatlas packs it
    without rotation); a U- or ring-shaped chart is mostly empty box."""
    order = np.argsort(chart, kind="stable")
    starts = np.searchsorted(chart[order], np.arange(nc))
    q = uv[order]
    lo = np.minimum.reduceat(q.min(axis=1), starts, axis=0)
    hi = np.maximum.reduceat(q.max(axis=1), starts, axis=0)
    box = np.prod(hi - lo, axis=1)
    a2 = np.bincount(chart, weights=uv_areas(uv), minlength=nc)
    return a2 / np.where(box > 0, box, 1.0)


def split_sparse(cg: Charting, chart: np.ndarray, uv: np.ndarray, nc: int, rounds: int = SPARSE_ROUNDS):
    """Charts that fill less than FILL_MIN of their box (a frame, a curved rail: wasted atlas) split
    along their principal axis until they fill it or are a few faces. Returns verified charts as
    `verified` does."""
    splits = 0
    for _ in range(rounds):
        faces_per = np.bincount(chart, minlength=nc)
        bad = (chart_fill(uv, chart, nc) < FILL_MIN) & (faces_per > SPARSE_MIN_FACES)
        if not bad.any():
            break
        chart, uv, nc, k = verified(cg, chart, nc, bad=bad.astype(np.uint8))
        splits += k
    return chart, uv, nc, splits


def chart_boxes(uv: np.ndarray, chart: np.ndarray, nc: int) -> np.ndarray:
    """Per chart: the (width, height) of its points' axis-aligned bounding box."""
    flat = uv.reshape(-1, 2)
    cid = np.repeat(chart, 3)
    lo = np.full((nc, 2), np.inf)
    hi = np.full((nc, 2), -np.inf)
    np.minimum.at(lo, cid, flat)
    np.maximum.at(hi, cid, flat)
    return hi - lo


def halve(chart: np.ndarray, nc: int, uv: np.ndarray, bad: np.ndarray, axis: int | None = 0) -> tuple[np.ndarray, int]:
    """Every bad chart cut in two across `axis` of its box (None: its longer side) at the middle (by face
    centroid; at the median centroid if the middle leaves one side empty)."""
    chart = chart.copy()
    for c in np.flatnonzero(bad):
        sel = np.flatnonzero(chart == c)
        pts = uv[sel].reshape(-1, 2)
        a = int(np.argmax(np.ptp(pts, axis=0))) if axis is None else axis
        x = uv[sel, :, a].mean(axis=1)
        cut = 0.5 * (pts[:, a].min() + pts[:, a].max())
        far = x > cut
        if far.all() or not far.any():
            far = x > np.median(x)
        if far.any() and not far.all():
            chart[sel[far]] = nc
            nc += 1
    return chart, nc


def split_long(cg: Charting, chart: np.ndarray, uv: np.ndarray, nc: int, max_side: float, rounds: int = 4):
    """Charts (as projected: principal axis along u) longer than `max_side` halved across u, and
    again, up to `rounds` times: a chart near the atlas's side leaves the rest of its row or column
    empty (two big squares stack into a 2:1 packing, a cylinder's wall strips into a long one).
    Returns verified charts as `verified` does."""
    splits = 0
    for _ in range(rounds):
        long = (chart_boxes(uv, chart, nc)[:, 0] > max_side) & (np.bincount(chart, minlength=nc) > 1)
        if not long.any():
            break
        chart, nc = halve(chart, nc, uv, long)
        chart, uv, nc, k = verified(cg, chart, nc)
        splits += int(long.sum()) + k
    return chart, uv, nc, splits


def make_charts(verts: np.ndarray, faces: np.ndarray, cone_deg: float = CONE_DEG, merge_faces: int = MERGE_FACES,
                merge_cone_deg: float = MERGE_CONE_DEG,
                max_rounds: int = 32, cg: Charting | None = None):
    """Chart a welded triangle mesh. Returns (chart id per face, per-corner planar UV (F, 3, 2) in mesh
    units, chart count, splits made). Charts are injective planar projections."""
    cg = cg or charting_of(verts, faces, cone_deg)
    fc = cg.fc
    nf = len(cg.faces)
    chart = np.full(nf, -1, np.int64)
    order = np.arange(nf, dtype=np.int64)
    nc = _grow(fc.smoothed, fc.area, fc.nbr, cg.cos_cone, order, chart, 0)
    chart, nc = _merge_small(chart, nc, fc, math.cos(math.radians(merge_cone_deg)), merge_faces)
    if SMOOTH_PASSES:
        _smooth_boundary(chart, nc, fc, math.cos(math.radians(cone_deg + SMOOTH_SLACK_DEG)), SMOOTH_FLIP_COS,
                         SMOOTH_PASSES)
    chart, uv, nc, splits = verified(cg, chart, nc, max_rounds)
    chart, uv, nc, more = split_sparse(cg, chart, uv, nc)
    return chart, uv, nc, splits + more
