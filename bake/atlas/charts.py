"""Fast charts (`--charts fast`): normal-cone region growing over the face graph, one planar
projection per chart, verified injective, packed by xatlas.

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
xatlas packs the charts (brute force, at most PACK_RES^2, two scale guesses side by side, the larger
UV area kept). Everything is deterministic (no randomness, fixed orders).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from bake.atlas.forked import run_forked
from bake.mesh.topology import face_adjacency

CONE_DEG = 45.0          # max angle between a face's (smoothed) normal and its chart's mean normal
FLIP_COS = 0.2           # a face must be within acos(0.2) = 78 deg of its chart's projection normal
SMOOTH_ITERS = 2         # normal smoothing rounds (face + its 3 neighbours) used for the growth test
MERGE_FACES = 200        # charts with fewer faces try to merge into a neighbour
MERGE_CONE_DEG = 65.0    # ... whose mean normal is within this angle of all their faces
SMOOTH_PASSES = 8        # boundary smoothing passes (0: off)
SMOOTH_SLACK_DEG = 10.0  # a boundary tooth may join a chart this much beyond the cone
SMOOTH_FLIP_COS = 0.5    # ... if its true normal is within acos(0.5) = 60 deg of the chart's mean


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
def _merge_small(chart, nc, nrm, area, nbr, cos_cone, min_faces):
    """Merge each chart of < min_faces faces (smallest first) into the neighbouring chart whose mean
    normal is within the cone of all its faces (best worst-case); relabel 0..n-1 in first-face order."""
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
def _smooth_boundary(chart, nc, nrm, fn, area, nbr, cos_cone, cos_flip, passes):
    """Move "teeth" off chart boundaries, in place: a face with two or three of its edge neighbours in
    one other chart joins that chart when its (smoothed) normal is within the cone of that chart's
    mean and its true normal within `cos_flip` of the chart's mean true normal. Such a face hangs on
    its own chart by at most one edge, so no chart is cut in two. Fewer, shorter boundaries: less
    padding per chart in the atlas. Returns the faces moved."""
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


@njit(cache=True)
def _components(chart, nbr):
    """Relabel so every chart is edge-connected: ids 0..n-1 in first-face order."""
    nf = chart.shape[0]
    out = np.full(nf, -1, np.int64)
    stack = np.empty(nf, np.int64)
    n = 0
    for s in range(nf):
        if out[s] >= 0:
            continue
        out[s] = n
        top = 0
        stack[0] = s
        top = 1
        while top > 0:
            top -= 1
            f = stack[top]
            for k in range(3):
                g = nbr[f, k]
                if g >= 0 and out[g] < 0 and chart[g] == chart[s]:
                    out[g] = n
                    stack[top] = g
                    top += 1
        n += 1
    return out, n


@njit(cache=True)
def _project(verts, faces, fn, area, chart, nc):
    """Per-corner planar coordinates (F, 3, 2) on each chart's mean-normal plane, principal axis along u,
    and each face's cosine to its chart's projection normal."""
    nf = faces.shape[0]
    sums = np.zeros((nc, 3))
    for f in range(nf):
        for a in range(3):
            sums[chart[f], a] += fn[f, a] * area[f]
    basis = np.zeros((nc, 3, 3))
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
        basis[c, 0, 0], basis[c, 0, 1], basis[c, 0, 2] = tx, ty, tz
        basis[c, 1, 0], basis[c, 1, 1], basis[c, 1, 2] = bx, by, bz
        basis[c, 2, 0], basis[c, 2, 1], basis[c, 2, 2] = nx, ny, nz
    uv = np.empty((nf, 3, 2))
    cosn = np.empty(nf)
    for f in range(nf):
        c = chart[f]
        for j in range(3):
            v = faces[f, j]
            uv[f, j, 0] = verts[v, 0] * basis[c, 0, 0] + verts[v, 1] * basis[c, 0, 1] + verts[v, 2] * basis[c, 0, 2]
            uv[f, j, 1] = verts[v, 0] * basis[c, 1, 0] + verts[v, 1] * basis[c, 1, 1] + verts[v, 2] * basis[c, 1, 2]
        cosn[f] = fn[f, 0] * basis[c, 2, 0] + fn[f, 1] * basis[c, 2, 1] + fn[f, 2] * basis[c, 2, 2]
    # principal axis per chart (area-weighted corner covariance) onto u: packs tighter
    m = np.zeros((nc, 6))   # w, sx, sy, sxx, sxy, syy
    for f in range(nf):
        c = chart[f]
        w = area[f] / 3.0
        for j in range(3):
            x, y = uv[f, j, 0], uv[f, j, 1]
            m[c, 0] += w
            m[c, 1] += w * x
            m[c, 2] += w * y
            m[c, 3] += w * x * x
            m[c, 4] += w * x * y
            m[c, 5] += w * y * y
    rot = np.zeros((nc, 2))
    for c in range(nc):
        w = max(m[c, 0], 1e-300)
        mx, my = m[c, 1] / w, m[c, 2] / w
        cxx = m[c, 3] / w - mx * mx
        cxy = m[c, 4] / w - mx * my
        cyy = m[c, 5] / w - my * my
        ang = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
        rot[c, 0], rot[c, 1] = math.cos(ang), math.sin(ang)
    for f in range(nf):
        c = chart[f]
        co, si = rot[c, 0], rot[c, 1]
        for j in range(3):
            x, y = uv[f, j, 0], uv[f, j, 1]
            uv[f, j, 0] = co * x + si * y
            uv[f, j, 1] = -si * x + co * y
    return uv, cosn


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)



@njit(cache=True)
def _segment_cells(uv, f, k, x0, y0, cw, ch, g):
    """Grid cells (i0, i1, j0, j1) of a g x g grid over the chart's box that boundary edge k of face
    f overlaps (the bucket range of the crossing test)."""
    k2 = (k + 1) % 3
    i0 = min(int((min(uv[f, k, 0], uv[f, k2, 0]) - x0) / cw), g - 1)
    i1 = min(int((max(uv[f, k, 0], uv[f, k2, 0]) - x0) / cw), g - 1)
    j0 = min(int((min(uv[f, k, 1], uv[f, k2, 1]) - y0) / ch), g - 1)
    j1 = min(int((max(uv[f, k, 1], uv[f, k2, 1]) - y0) / ch), g - 1)
    return i0, i1, j0, j1


@njit(cache=True)
def _crossing_charts(uv, faces, nbr, chart, nc):
    """Charts two of whose boundary edges properly cross in the projection (1 = crosses)."""
    nf = faces.shape[0]
    bad = np.zeros(nc, np.uint8)
    # boundary edges per chart (CSR)
    count = np.zeros(nc + 1, np.int64)
    for f in range(nf):
        for k in range(3):
            g = nbr[f, k]
            if g < 0 or chart[g] != chart[f]:
                count[chart[f] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    seg = np.empty((start[-1], 2), np.int64)   # (face, edge k)
    for f in range(nf):
        for k in range(3):
            g = nbr[f, k]
            if g < 0 or chart[g] != chart[f]:
                c = chart[f]
                seg[fill[c], 0] = f
                seg[fill[c], 1] = k
                fill[c] += 1
    for c in range(nc):
        s0, s1 = start[c], start[c + 1]
        m = s1 - s0
        if m < 4:
            continue
        x0, y0, x1, y1 = 1e300, 1e300, -1e300, -1e300
        for t in range(s0, s1):
            f, k = seg[t, 0], seg[t, 1]
            for j in (k, (k + 1) % 3):
                x0 = min(x0, uv[f, j, 0])
                x1 = max(x1, uv[f, j, 0])
                y0 = min(y0, uv[f, j, 1])
                y1 = max(y1, uv[f, j, 1])
        g = max(1, int(math.sqrt(m) / 2))
        cw = (x1 - x0) / g + 1e-300
        ch = (y1 - y0) / g + 1e-300
        cnt = np.zeros(g * g + 1, np.int64)
        for t in range(s0, s1):
            i0, i1, j0, j1 = _segment_cells(uv, seg[t, 0], seg[t, 1], x0, y0, cw, ch, g)
            for jj in range(j0, j1 + 1):
                for ii in range(i0, i1 + 1):
                    cnt[jj * g + ii + 1] += 1
        cst = np.cumsum(cnt)
        cf = cst[:-1].copy()
        cell = np.empty(cst[-1], np.int64)
        for t in range(s0, s1):
            i0, i1, j0, j1 = _segment_cells(uv, seg[t, 0], seg[t, 1], x0, y0, cw, ch, g)
            for jj in range(j0, j1 + 1):
                for ii in range(i0, i1 + 1):
                    cell[cf[jj * g + ii]] = t
                    cf[jj * g + ii] += 1
        found = False
        for q in range(g * g):
            for a in range(cst[q], cst[q + 1]):
                ta = cell[a]
                fa, ka = seg[ta, 0], seg[ta, 1]
                ka2 = (ka + 1) % 3
                va0, va1 = faces[fa, ka], faces[fa, ka2]
                ax, ay = uv[fa, ka, 0], uv[fa, ka, 1]
                bx, by = uv[fa, ka2, 0], uv[fa, ka2, 1]
                for b in range(a + 1, cst[q + 1]):
                    tb = cell[b]
                    fb, kb = seg[tb, 0], seg[tb, 1]
                    kb2 = (kb + 1) % 3
                    vb0, vb1 = faces[fb, kb], faces[fb, kb2]
                    if va0 == vb0 or va0 == vb1 or va1 == vb0 or va1 == vb1:
                        continue
                    cx, cy = uv[fb, kb, 0], uv[fb, kb, 1]
                    dx, dy = uv[fb, kb2, 0], uv[fb, kb2, 1]
                    o1 = _orient(ax, ay, bx, by, cx, cy)
                    o2 = _orient(ax, ay, bx, by, dx, dy)
                    o3 = _orient(cx, cy, dx, dy, ax, ay)
                    o4 = _orient(cx, cy, dx, dy, bx, by)
                    if ((o1 > 0) != (o2 > 0) or o1 == 0 or o2 == 0) and ((o3 > 0) != (o4 > 0) or o3 == 0 or o4 == 0):
                        found = True
                        break
                if found:
                    break
            if found:
                break
        if found:
            bad[c] = 1
    return bad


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
    e1 = uv[:, 1] - uv[:, 0]
    e2 = uv[:, 2] - uv[:, 0]
    auv = np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]))
    a3 = np.bincount(chart, weights=area, minlength=nc)
    a2 = np.bincount(chart, weights=auv, minlength=nc)
    k = np.sqrt(np.where(a2 > 0, a3 / np.where(a2 > 0, a2, 1.0), 1.0))
    return uv * k[chart][:, None, None]


def make_charts(verts: np.ndarray, faces: np.ndarray, cone_deg: float = CONE_DEG, merge_faces: int = MERGE_FACES,
                merge_cone_deg: float = MERGE_CONE_DEG,
                max_rounds: int = 32):
    """Chart a welded triangle mesh. Returns (chart id per face, per-corner planar UV (F, 3, 2) in mesh
    units, chart count, splits made). Charts are injective planar projections."""
    verts = np.ascontiguousarray(verts, np.float64)
    faces = np.ascontiguousarray(faces, np.int64)
    nf = len(faces)
    p = verts[faces]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    cr = np.stack([d1[:, 1] * d2[:, 2] - d1[:, 2] * d2[:, 1], d1[:, 2] * d2[:, 0] - d1[:, 0] * d2[:, 2],
                   d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]], axis=1)
    dbl = np.linalg.norm(cr, axis=1)
    area = 0.5 * dbl
    fn = cr / np.where(dbl > 0, dbl, 1.0)[:, None]
    nbr = face_adjacency(faces, len(verts))
    sm = _smooth(fn, area, nbr, SMOOTH_ITERS)
    cos_cone = math.cos(math.radians(cone_deg))
    chart = np.full(nf, -1, np.int64)
    order = np.arange(nf, dtype=np.int64)
    nc = _grow(sm, area, nbr, cos_cone, order, chart, 0)
    chart, nc = _merge_small(chart, nc, sm, area, nbr, math.cos(math.radians(merge_cone_deg)), merge_faces)
    if SMOOTH_PASSES:
        _smooth_boundary(chart, nc, sm, fn, area, nbr, math.cos(math.radians(cone_deg + SMOOTH_SLACK_DEG)), SMOOTH_FLIP_COS, SMOOTH_PASSES)
    splits = 0
    for _ in range(max_rounds):
        chart, nc = _components(chart, nbr)
        uv, cosn = _project(verts, faces, fn, area, chart, nc)
        flip = (cosn < FLIP_COS) & (dbl > 0)
        if flip.any():
            # faces too steep for their chart's plane: regrow them as charts of their own
            chart[flip] = -1
            nc = _grow(fn, area, nbr, cos_cone, np.flatnonzero(flip).astype(np.int64), chart, nc)
            continue
        bad = _crossing_charts(uv, faces, nbr, chart, nc)
        if not bad.any():
            return chart, (_equalise(uv, chart, nc, area) if EQUALISE else uv), nc, splits
        splits += int(bad.sum())
        chart, nc = _split(chart, nc, uv, bad)
    raise RuntimeError("charting did not converge")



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
                padding: int, scale: int | None = None, fill: float = PACK_FILL, max_rounds: int = 4):
    """Pack the charts' planar coordinates with xatlas (`Atlas.add_uv_mesh`, no re-charting, no rotation,
    so no chart is mirrored). Returns (per-corner UV (F, 3, 2) stretched onto [0,1]^2, gap in final
    texels, xatlas's utilisation, rounds)."""
    import xatlas  # in the packing child only: the parent never loads xatlas

    flat = uv.reshape(-1, 2)
    cid = np.repeat(chart, 3)
    lo = np.full((nc, 2), np.inf)
    hi = np.full((nc, 2), -np.inf)
    np.minimum.at(lo, cid, flat)
    np.maximum.at(hi, cid, flat)
    step = float((hi - lo).max()) * 1.25 + 1e-12
    local = flat - lo[cid]
    local[:, 0] += cid * step       # charts apart in the input: xatlas must not see two charts as one
    e1 = uv[:, 1] - uv[:, 0]
    e2 = uv[:, 2] - uv[:, 0]
    total = float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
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
    gap = (2 if HALF_PAD else 1) * pad * min(resolution / max(w, 1), resolution / max(h, 1))
    return packed, float(gap), float(np.mean(atlas.utilization)), rounds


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
        if value.startswith("no answer"):
            value = f"xatlas packing did not answer within {timeout:g} s"
        elif value == "the child died" or value.startswith("unreadable answer"):
            value = "xatlas packing died"
        else:
            raise RuntimeError(value)                 # pack_xatlas itself failed: again would not help
    raise RuntimeError(value)


PACK_FILLS = (0.45, 0.5)   # pack_xatlas_best: one packing per fill, side by side; the largest UV area wins


def _uv_area(packed: np.ndarray) -> float:
    e1 = packed[:, 1] - packed[:, 0]
    e2 = packed[:, 2] - packed[:, 0]
    return float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())


ONE_CHILD_FACES = 4096   # pack_xatlas_best: up to this many faces, the packings share one child (issue 12)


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
                     padding: int, fills=PACK_FILLS, timeout: float = PACK_TIMEOUT_S):
    """`pack_xatlas` once per packing scale guess in `fills`, in forked children at the same time (one
    per core; bake/atlas/forked.py), and the packing that covers the most of the square kept (ties: the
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
        return pack_xatlas_isolated(*args, fill=float(fills[0]), timeout=timeout)
    return best


def uv_stats(points: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> dict:
    """UV area (fraction of [0,1]^2 covered), and texel stretch: per triangle (3D area / UV area)
    normalised by the atlas's (sum 3D / sum UV), its mean and 95th percentile weighted by 3D area."""
    p = points[faces]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    a3 = 0.5 * np.sqrt((d1[:, 1] * d2[:, 2] - d1[:, 2] * d2[:, 1]) ** 2 + (d1[:, 2] * d2[:, 0] - d1[:, 0] * d2[:, 2]) ** 2
                       + (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) ** 2)
    q = uv[faces]
    e1 = q[:, 1] - q[:, 0]
    e2 = q[:, 2] - q[:, 0]
    auv = np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]))
    ok = (auv > 0) & (a3 > 0)
    if not ok.any():
        return {"uv_area": 0.0, "stretch_mean": float("nan"), "stretch_p95": float("nan")}
    s = (a3[ok] / auv[ok]) / (a3[ok].sum() / auv[ok].sum())
    w = a3[ok] / a3[ok].sum()
    o = np.argsort(s, kind="stable")
    cw = np.cumsum(w[o])
    p95 = float(s[o][min(int(np.searchsorted(cw, 0.95)), len(o) - 1)])
    return {"uv_area": float(auv.sum()), "stretch_mean": float((s * w).sum()), "stretch_p95": p95}
