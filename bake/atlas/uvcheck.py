"""Keep or refuse a mesh's own UVs: in [0, 1], no degenerate or overlapping UV triangle (a texel
must stand for one surface point), charts at least a texel apart (room for the gutters)."""

from __future__ import annotations

import math

import numpy as np

from bake.atlas.stretch import uv_areas
from bake.errors import UsageError, WoodbakeError
from bake.mesh.load import MeshData
from bake.mesh.topology import components, halfedges
from bake.texel.raster import uv_overlaps


def _uv_charts(mesh: MeshData) -> np.ndarray:
    """Chart id of each face: faces joined by corners that share both position and UV (ids in first-face order)."""
    key = np.concatenate([mesh.vertices, mesh.uv], axis=1)
    _, vid = np.unique(key, axis=0, return_inverse=True)
    fv = vid.reshape(-1)[mesh.faces]
    nf, nv = len(fv), int(fv.max()) + 1
    return components(nf + nv, np.repeat(np.arange(nf), 3), nf + fv.reshape(-1))[0][:nf]


def _chart_gap_texels(mesh: MeshData, charts: np.ndarray, resolution: int) -> float:
    """Smallest UV distance (texels) between two different charts, from points along their borders."""
    from scipy.spatial import cKDTree  # lazy: scipy (~0.2-0.3 s of imports) only for a mesh with UVs to check
    if charts.max() == 0:
        return math.inf
    f = mesh.faces
    he = halfedges(f)
    ch = np.tile(charts, 3)
    q = mesh.uv[he]                                  # (E, 2, 2)
    und = np.sort(np.round(q.reshape(len(q), 4) * 2**30).astype(np.int64).reshape(-1, 2, 2), axis=1)
    _, inv, cnt = np.unique(und.reshape(len(q), 4), axis=0, return_inverse=True, return_counts=True)
    border = cnt[inv.reshape(-1)] == 1
    q, ch = q[border], ch[border]
    length = np.linalg.norm(q[:, 1] - q[:, 0], axis=1) * resolution
    steps = np.clip(np.ceil(length * 2), 1, 64).astype(int)
    t = [np.linspace(0, 1, n + 1) for n in steps]
    pts = np.concatenate([q[i, 0] + (q[i, 1] - q[i, 0]) * ti[:, None] for i, ti in enumerate(t)]) * resolution
    ids = np.concatenate([np.full(len(ti), ch[i]) for i, ti in enumerate(t)])
    tree = cKDTree(pts)
    pairs = tree.query_pairs(1.0, output_type="ndarray")
    pairs = pairs[ids[pairs[:, 0]] != ids[pairs[:, 1]]]
    if not len(pairs):
        return math.inf
    return float(np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1).min())


def _overlapping_faces(mesh: MeshData, limit: int = 3) -> list[tuple[int, int]]:
    """Some face pairs whose UV triangles overlap (a face's UV centroid strictly inside another)."""
    from scipy.spatial import cKDTree  # lazy: as in _chart_gap_texels
    q = mesh.uv[mesh.faces]
    cen = q.mean(axis=1)
    rad = np.linalg.norm(q - cen[:, None], axis=2).max(axis=1)
    tree = cKDTree(cen)
    found = []
    for i in np.argsort(-rad)[:20000]:
        a, b, c = q[i]
        d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(d) < 1e-18:
            continue
        for j in tree.query_ball_point(cen[i], rad[i]):
            if j == i:
                continue
            p = cen[j]
            l1 = ((b[1] - c[1]) * (p[0] - c[0]) + (c[0] - b[0]) * (p[1] - c[1])) / d
            l2 = ((c[1] - a[1]) * (p[0] - c[0]) + (a[0] - c[0]) * (p[1] - c[1])) / d
            if min(l1, l2, 1 - l1 - l2) > 1e-6:
                found.append((int(min(i, j)), int(max(i, j))))
                if len(found) >= limit:
                    return sorted(set(found))
    return sorted(set(found))


def _missing_uvs(mesh: MeshData, without_uv: tuple[str, ...], n_parts: int) -> str:
    """What lacks UVs, truly: the whole mesh, or which of its parts (as loaded)."""
    if not without_uv or len(without_uv) >= n_parts:
        return "the mesh has no UVs"
    without_uv = sorted(without_uv)
    names = ", ".join(without_uv[:4]) + (f" and {len(without_uv) - 4} more" if len(without_uv) > 4 else "")
    return f"{len(without_uv)} of its {n_parts} parts have no UVs ({names})"


def uv_decision(mesh: MeshData, mode: str, resolution: int, without_uv: tuple[str, ...] = (),
                n_parts: int = 1) -> tuple[bool, str, dict]:
    """Whether to keep the asset's UVs, why (one line), and the kept UVs' charts and gap.

    Kept when they lie in [0, 1], no UV triangle is degenerate or overlaps another (a texel
    must have one 3D point) and different charts lie at least a texel apart (room for gutters).
    `without_uv`/`n_parts`: the loaded parts that had no UVs, of how many.
    """
    if mode == "unwrap":
        return False, "unwrapped (--uv unwrap)", {}
    if mesh.uv is None:
        what = _missing_uvs(mesh, without_uv, n_parts)
        if mode == "keep" and what == "the mesh has no UVs":
            raise UsageError(f"mesh {mesh.name} has no UVs to keep: use --uv auto or --uv unwrap")
        if mode == "keep":
            raise UsageError(f"mesh {mesh.name} cannot keep its UVs: {what}; use --uv auto or --uv unwrap")
        return False, f"unwrapped: {what}", {}
    uv = mesh.uv[mesh.faces]
    uv_area2 = 2.0 * uv_areas(uv) * resolution ** 2      # twice the area in texels^2
    reason, kept = "", {}
    if not np.all(np.isfinite(uv)) or uv.min() < -1e-6 or uv.max() > 1 + 1e-6:
        reason = "its UVs leave the [0, 1] square"
    elif np.any(uv_area2 < 1e-9):
        bad = np.nonzero(uv_area2 < 1e-9)[0]
        reason = (f"{len(bad)} of its UV triangles are degenerate (zero UV area, e.g. face {int(bad[0])}): "
                  "a texel would stand for many surface points")
    else:
        n = uv_overlaps(mesh.uv, mesh.faces, resolution)
        if n:
            pairs = _overlapping_faces(mesh)
            named = ", ".join(f"{a} and {b}" for a, b in pairs)
            reason = f"its UVs overlap ({n} texels are covered twice{', e.g. faces ' + named if named else ''})"
        else:
            charts = _uv_charts(mesh)
            gap = _chart_gap_texels(mesh, charts, resolution)
            kept = {"charts": int(charts.max()) + 1, "gap_px": gap}
            if gap < 1.0:
                reason = (f"two of its UV charts are only {gap:.2f} texels apart at {resolution}x"
                          f"{resolution}, leaving no room for gutters")
    if not reason:
        return True, "kept the mesh's own UVs", kept
    if mode == "keep":
        raise WoodbakeError(f"--uv keep: mesh {mesh.name} cannot be baked on its own UVs: {reason}; use --uv auto")
    return False, f"unwrapped: {reason}", {}
