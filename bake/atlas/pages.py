"""Several atlases for one asset (`--texel-density` past `--max-resolution`): the fast charts at the
density asked for, none larger than a page (long faces cut first, bake.mesh.subdivide; long charts
halved), packed by xatlas into as many pages as they need (bake.atlas.pack.pack_pages). The pages
lie side by side as the cells of a `grid` x `grid` square, which the bake sees as one texture (the
wood is a function of the 3D point, so it runs on across pages as across any seam); the export cuts
it into one texture set and material per page (glTF has no UDIM)."""

from __future__ import annotations

import math
import time

import numpy as np

from bake.atlas.charts import chart_boxes, charting_of, halve, make_charts, orient_boxes, verified
from bake.atlas.forked import run_forked
from bake.atlas.overlaps import overlapping_faces
from bake.atlas.pack import PACK_TIMEOUT_S, chart_vertices, pack_pages
from bake.atlas.unwrap import OVERLAP_ROUNDS, Atlas, _split_atlas, _timed_out, _welded, _with_stats
from bake.mesh.load import MeshData
from bake.mesh.subdivide import split_long_edges
from bake.texel.raster import uv_overlaps
from bake.texture.grid import grid_for

FIT_ROUNDS = 24   # charts larger than a page halved, up to this many times (each halves the largest side)


def room(page: int, padding: int, px_per_unit: float) -> float:
    """The longest side (mesh units) a chart may have to fit a page with its gutters."""
    return max(page - 2 * padding - 4, 1) / float(px_per_unit)


def fit_charts(cg, chart: np.ndarray, planar: np.ndarray, nc: int, side: float):
    """The charts halved until each one's smallest box (as packed: bake.atlas.charts.orient_boxes) has
    no side longer than `side`; verified as bake.atlas.charts.verified makes them. A one-face chart
    cannot be halved: the caller cuts the faces first. Returns (chart, oriented planar UV, count)."""
    for _ in range(FIT_ROUNDS):
        oriented = orient_boxes(planar, chart, nc)
        big = (chart_boxes(oriented, chart, nc).max(axis=1) > side) & (np.bincount(chart, minlength=nc) > 1)
        if not big.any():
            return chart, oriented, nc
        chart, nc = halve(chart, nc, oriented, big, axis=None)
        chart, planar, nc, _ = verified(cg, chart, nc)
    return chart, orient_boxes(planar, chart, nc), nc


def unwrap_pages(mesh: MeshData, px_per_unit: float, page: int, padding: int,
                 timeout: float = PACK_TIMEOUT_S) -> tuple[Atlas, MeshData, int]:
    """The fast charts of `mesh` at `px_per_unit` texels per mesh unit, packed into `page`-sized pages
    laid out as the cells of the square (`Atlas.grid`, `Atlas.pages`). Returns (atlas, the mesh it was
    made of: `mesh` with faces longer than a page cut, faces added)."""
    t0 = time.perf_counter()
    side = room(page, padding, px_per_unit)
    mesh, added = split_long_edges(mesh, side / 2)   # a face of edges <= side / 2 fits a page in any turn
    welded, wfaces = _welded(mesh)
    cg = charting_of(welded, wfaces)
    chart, planar, nc, _ = make_charts(welded, wfaces, cg=cg)
    chart, planar, nc = fit_charts(cg, chart, planar, nc, side)
    _timed_out(mesh, timeout, t0)
    t1 = time.perf_counter()
    for rnd in range(OVERLAP_ROUNDS + 1):
        _keys, cv = chart_vertices(chart, cg.faces, len(cg.verts))
        left = max(1.0, timeout - (time.perf_counter() - t0))
        kind, value = run_forked([(pack_pages, (planar, chart, nc, cv, page, padding, px_per_unit), {})],
                                 min(PACK_TIMEOUT_S, left))[0]
        if kind != "ok":
            raise RuntimeError(f"xatlas packing of the pages failed: {value}")
        _timed_out(mesh, timeout, t0)
        packed, face_page, gap, pages = value
        grid = grid_for(pages)
        cell = np.column_stack([face_page % grid, face_page // grid]).astype(np.float64)
        on_grid = (packed + cell[:, None, :]) / grid
        sv, faces, uv = _split_atlas(mesh, cv, on_grid)
        if not uv_overlaps(uv, faces, grid * page):
            break
        if rnd == OVERLAP_ROUNDS:
            raise RuntimeError("fast charts overlap")
        # a chart that folds over itself without a boundary crossing: its overlapping faces alone, packed again
        chart, planar, nc, _ = verified(cg, chart, nc, alone=overlapping_faces(on_grid, grid * page))
        chart, planar, nc = fit_charts(cg, chart, planar, nc, side)
    atlas = Atlas(vertices=mesh.vertices[sv], faces=faces, normals=mesh.normals[sv], uv=uv, source_vertex=sv,
                  charts=int(nc), utilization=float("nan"), gap_px=gap, method="xatlas", charting="fast",
                  charting_s=t1 - t0, packing_s=time.perf_counter() - t1, grid=grid, pages=pages)
    return _with_stats(atlas), mesh, added
