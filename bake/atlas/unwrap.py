"""UV atlas: charts packed into ONE atlas.

`charts="xatlas"` (default): xatlas charts and packs, in a child process so it cannot take us down.
`charts="fast"` (`--charts fast`): bake.atlas.charts grows normal-cone charts and projects each onto
its plane (compiled, verified injective), and xatlas packs them in forked children (bake.atlas.pack,
`Atlas.add_uv_mesh`: packing only).

xatlas's `resolution` does not fix the atlas size (it may come back larger or smaller), so its
normalised UVs are stretched onto the requested square texture; the chart gap it was asked
for shrinks or grows by that stretch and is reported as `gap_px`.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from bake.atlas.charts import chart_boxes, charting_of, make_charts, split_long, verified
from bake.atlas.overlaps import overlapping_faces
from bake.atlas.pack import PACK_FILL, PACK_TIMEOUT_S, chart_vertices, pack_xatlas_best
from bake.atlas.stretch import uv_areas, uv_stats
from bake.errors import UsageError, WoodbakeError
from bake.mesh.load import MeshData
from bake.texel.raster import uv_overlaps


@dataclass
class Atlas:
    """The mesh split along UV seams: per-vertex positions, normals, UVs (V up, [0,1])."""

    vertices: np.ndarray      # (N, 3) float64
    faces: np.ndarray         # (F, 3) int64, same face order as the input mesh
    normals: np.ndarray       # (N, 3) float32
    uv: np.ndarray            # (N, 2) float64, OBJ-style (v up)
    source_vertex: np.ndarray  # (N,) index of the input vertex each atlas vertex came from
    charts: int
    utilization: float
    gap_px: float
    method: str               # "xatlas" or "kept"
    attempts: int = 1         # xatlas runs (> 1: it crashed and was retried with jitter)
    charting: str = "xatlas"  # who made the charts: "fast" (bake.atlas.charts) or "xatlas"; "" when kept
    uv_area: float = float("nan")        # fraction of [0,1]^2 covered by UV triangles
    stretch_mean: float = float("nan")   # texel stretch (3D area / UV area, normalised), mean by 3D area
    stretch_p95: float = float("nan")    # ... its 95th percentile by 3D area
    charting_s: float | None = None      # seconds making the charts / packing them (--charts fast; xatlas
    packing_s: float | None = None       # does both in one call, reported as charting_s)
    notes: tuple[str, ...] = ()          # what the user must know (a fallback and why), for `notes` and stderr
    grid: int = 1                        # several atlases (bake.atlas.pages): the square is grid x grid pages,
    pages: int = 1                       # `pages` of them used, one texture set each at export


DEFAULT_TIMEOUT_S = 300.0
OVERLAP_ROUNDS = 4      # unwrap_fast: charts found overlapping after packing are split and packed again
# xatlas option defaults (README "Performance", measured with `woodbake bench --unwrap`): pack at
# resolution / PACK_SCALE with the padding scaled alike (the UVs are stretched onto the requested
# square afterwards, so the gap in final texels stays ~padding); packing time falls ~2x on small
# meshes with no loss of utilisation. Chart options are xatlas's own (max_iterations 1 already).
PACK_SCALE = 2
DEFAULT_CHART: dict = {}
DEFAULT_PACK: dict = {"bruteForce": False, "blockAlign": False}
# Relative jitter (of the mesh extent) of the retries after a crash; deterministic (seed 0).
# xatlas's known segfault on icosphere(6) needs about 1e-4: smaller ones still crash or run for minutes.
JITTERS = (1e-4, 1e-3)


def weld(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident positions so xatlas sees the surface's topology (STL soups, split normals)."""
    uniq, inverse = np.unique(vertices, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)[faces]


def run_xatlas_child(vertices: np.ndarray, faces: np.ndarray, options: dict, timeout: float) -> dict:
    """Run xatlas charting + packing in a child process (`_xatlas_child`), so a crash cannot take the
    bake down; returns its arrays, raises on a crash or after `timeout` seconds."""
    with tempfile.TemporaryDirectory(prefix="woodbake-xatlas-") as tmp:
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(src, vertices=vertices, faces=faces, options=json.dumps(options))
        try:
            proc = subprocess.run([sys.executable, "-m", "bake.atlas._xatlas_child", src, dst, str(os.getpid())],
                                  capture_output=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"status": "timeout"}
        if proc.returncode != 0 or not os.path.exists(dst):
            return {"status": "crash", "code": proc.returncode, "stderr": proc.stderr.decode(errors="replace")[-300:]}
        with np.load(dst) as out:
            return {"status": "ok", **{k: out[k] for k in out.files}}


CHARTS = ("fast", "xatlas")


def _welded(mesh: MeshData) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's welded topology for charting: (positions, faces into them)."""
    if mesh.topology is not None:   # the repair's welded topology (non-manifold vertices split)
        ids, inverse = np.unique(mesh.topology, return_inverse=True)
        first = np.zeros(len(ids), np.int64)
        first[inverse[::-1]] = np.arange(len(inverse))[::-1]
        if np.array_equal(mesh.vertices[first][inverse.reshape(-1)], mesh.vertices):
            return mesh.vertices[first], inverse.reshape(-1)[mesh.faces]
        # a topology that welds different positions would chart faces of no area (they once hung xatlas):
        # weld by position instead
    if mesh.face_group is not None:   # boards (bake.mesh.boards): welded within a board only
        board = np.zeros(len(mesh.vertices))
        board[mesh.faces.reshape(-1)] = np.repeat(mesh.face_group, 3)
        _, inverse = np.unique(np.column_stack([board, mesh.vertices]), axis=0, return_inverse=True)
        first = np.zeros(inverse.max() + 1, np.int64)
        first[inverse[::-1]] = np.arange(len(inverse))[::-1]
        return mesh.vertices[first], inverse.reshape(-1)[mesh.faces]
    return weld(mesh.vertices, mesh.faces)


def _split_atlas(mesh: MeshData, corner_key: np.ndarray, corner_uv: np.ndarray):
    """Atlas vertex = (chart vertex, input vertex): keeps the file's own hard-edge normals."""
    keys = corner_key.reshape(-1).astype(np.int64) * np.int64(len(mesh.vertices)) + mesh.faces.reshape(-1)
    uniq, inverse = np.unique(keys, return_inverse=True)
    sv = uniq % len(mesh.vertices)
    uv = np.zeros((len(uniq), 2))
    uv[inverse] = corner_uv.reshape(-1, 2)
    return sv.astype(np.int64), inverse.reshape(-1, 3).astype(np.int64), uv


def _with_stats(atlas: Atlas) -> Atlas:
    st = uv_stats(atlas.vertices, atlas.faces, atlas.uv)
    atlas.uv_area, atlas.stretch_mean, atlas.stretch_p95 = st["uv_area"], st["stretch_mean"], st["stretch_p95"]
    return atlas


def _timed_out(mesh: MeshData, timeout: float, t0: float) -> None:
    if time.perf_counter() - t0 > timeout:
        raise WoodbakeError(f"unwrapping {mesh.name} (--charts fast) took longer than {timeout:g} s and was stopped: "
                            "raise --unwrap-timeout, simplify the mesh, or bake its own UVs with --uv keep")


def _pack_charts(mesh: MeshData, cg, chart, planar, nc, resolution, padding, timeout, t0):
    """The charts packed, overlaps split off and packed again (OVERLAP_ROUNDS): (atlas vertices' source
    vertex, faces, UV, chart count, xatlas utilisation, gap)."""
    wfaces = cg.faces
    for rnd in range(OVERLAP_ROUNDS + 1):
        if not np.all(uv_areas(planar) > 0):
            raise RuntimeError("a chart's projection has a triangle of no area")
        _keys, cv = chart_vertices(chart, wfaces, len(cg.verts))
        left = max(1.0, timeout - (time.perf_counter() - t0))    # the packing children are killed when time is up
        packed, gap, util, _rounds = pack_xatlas_best(planar, chart, nc, cv, resolution, padding,
                                                      timeout=min(PACK_TIMEOUT_S, left))
        _timed_out(mesh, timeout, t0)
        sv, faces, uv = _split_atlas(mesh, cv, packed)
        if not uv_overlaps(uv, faces, resolution):
            return sv, faces, uv, nc, util, gap
        # a chart folds over itself without a boundary crossing (a scan's wrinkle: a one-ring wrapping
        # twice round its vertex): the faces that overlap become charts of their own, and all is packed again
        if rnd == OVERLAP_ROUNDS:
            raise RuntimeError("fast charts overlap")
        chart, planar, nc, _ = verified(cg, chart, nc, alone=overlapping_faces(packed, resolution))
    raise AssertionError("unreachable")


SPLIT_SIDES = (0.5, 0.3)   # unwrap_fast also packs the charts split to at most these fractions of the atlas side ...
SPLIT_BELOW = 0.55         # ... while its best packing covers less of the square than this ...
SPLIT_SHARE = 0.5          # ... and the charts longer than that hold at least this share of the charts' area


def long_share(chart: np.ndarray, planar: np.ndarray, nc: int, max_side: float) -> float:
    """The share of the charts' area in charts longer (along u, as projected) than `max_side`: splitting
    them pays where they are most of it (testplate 0.98, round 0.99; on meshes where splits gained
    nothing, the ogre and beast scans, 0.38 and 0.26, it only cost a packing)."""
    area = np.bincount(chart, weights=uv_areas(planar), minlength=nc)
    long = chart_boxes(planar, chart, nc)[:, 0] > max_side
    return float(area[long].sum() / max(area.sum(), 1e-300))


def unwrap_fast(mesh: MeshData, resolution: int, padding: int, timeout: float = DEFAULT_TIMEOUT_S) -> Atlas:
    """Fast charts (bake.atlas.charts) packed by xatlas (bake.atlas.pack); checked overlap-free at `resolution`.
    While the best packing covers less than SPLIT_BELOW of the square, the charts split to at most a
    fraction of the atlas's side (SPLIT_SIDES, of the side at PACK_FILL) are packed too, where the
    charts longer than that hold SPLIT_SHARE of the area; the packing that covers the most of the
    square is kept.
    The timeout is checked after charting and after packing (neither is interrupted)."""

    t0 = time.perf_counter()
    welded, wfaces = _welded(mesh)
    cg = charting_of(welded, wfaces)
    chart, planar, nc, _splits = make_charts(welded, wfaces, cg=cg)
    _timed_out(mesh, timeout, t0)
    t1 = time.perf_counter()
    side = math.sqrt(float(uv_areas(planar).sum()) / PACK_FILL)
    best, best_area, seen = None, -1.0, set()
    for frac in (None, *SPLIT_SIDES):
        if frac is not None and best_area >= SPLIT_BELOW:
            break
        if frac is not None:
            if long_share(chart, planar, nc, frac * side) < SPLIT_SHARE:
                continue                 # the long charts are not what leaves the square empty
            c2, p2, n2, _ = split_long(cg, chart, planar, nc, frac * side)
            if n2 in seen:
                continue                 # nothing (more) to split
            cand = (c2, p2, n2)
        else:
            cand = (chart, planar, nc)
        seen.add(cand[2])
        out = _pack_charts(mesh, cg, *cand, resolution, padding, timeout, t0)
        area = float(uv_areas(out[2][out[1]]).sum())
        if area > best_area:
            best, best_area = out, area
    sv, faces, uv, nc, util, gap = best
    return _with_stats(Atlas(vertices=mesh.vertices[sv], faces=faces, normals=mesh.normals[sv], uv=uv,
                             source_vertex=sv, charts=int(nc), utilization=util, gap_px=gap, method="xatlas",
                             charting="fast", charting_s=t1 - t0, packing_s=time.perf_counter() - t1))


def unwrap(mesh: MeshData, resolution: int, padding: int, timeout: float = DEFAULT_TIMEOUT_S,
           chart: dict | None = None, pack: dict | None = None, charts: str = "xatlas") -> Atlas:
    """Chart and pack `mesh` into one atlas of `resolution` x `resolution` texels.

    charts="fast": bake.atlas.charts's charts, xatlas packing (falls back to xatlas charting if the
    result is not overlap-free, which the charter's checks should make impossible).
    charts="xatlas": xatlas charts and packs in a child process. On a crash the positions are
    jittered by a tiny deterministic amount and xatlas retried (a known upstream segfault is avoided
    so); a timeout stops with advice.
    """
    if charts not in CHARTS:
        raise UsageError(f"--charts {charts!r} is unknown: use fast or xatlas")
    if charts == "fast":
        t0 = time.perf_counter()
        try:
            return unwrap_fast(mesh, resolution, padding, timeout)
        except (RuntimeError, ValueError, IndexError) as exc:
            left = max(1.0, timeout - (time.perf_counter() - t0))
            atlas = unwrap(mesh, resolution, padding, left, chart, pack, charts="xatlas")
            atlas.charting = f"xatlas (fast charts failed: {exc})"
            note = f"{mesh.name}: the fast charts failed ({exc}), so xatlas charted it (more charts, less UV area)"
            atlas.notes = (note,)
            sys.stderr.write(f"woodbake: note: {note}\n")
            return atlas
    welded, wfaces = _welded(mesh)
    pack_res, pack_pad = max(16, int(resolution) // PACK_SCALE), -(-int(padding) // PACK_SCALE)
    options = {"chart": {**DEFAULT_CHART, **(chart or {})},
               "pack": {"resolution": pack_res, "padding": pack_pad, "bilinear": True, **DEFAULT_PACK, **(pack or {})}}
    pack_pad = int(options["pack"]["padding"])
    extent = float(np.ptp(welded, axis=0).max()) or 1.0
    noise = np.random.default_rng(0).uniform(-1, 1, welded.shape)
    result = None
    attempts = 0
    for jitter in (0.0, *JITTERS):
        attempts += 1
        pos = welded + noise * (extent * jitter)
        result = run_xatlas_child(pos.astype(np.float32), wfaces.astype(np.uint32), options, timeout)
        if result["status"] == "ok":
            break
        if result["status"] == "timeout":
            raise WoodbakeError(f"unwrapping {mesh.name} with xatlas took longer than {timeout:g} s and was stopped: "
                                "raise --unwrap-timeout, simplify the mesh, or bake its own UVs with --uv keep")
    if result["status"] != "ok":
        raise WoodbakeError(f"xatlas crashed unwrapping {mesh.name} (exit {result.get('code')}), also after "
                            f"{attempts - 1} jittered retries: repair or simplify the mesh, or bake its own UVs "
                            "with --uv keep")
    if int(result["atlas_count"]) == 0:
        raise WoodbakeError(f"xatlas could not chart {mesh.name} (it made no atlas; faces of no area or a broken "
                            "topology do that): let woodbake repair it (without --no-repair), or use --charts fast")
    if int(result["atlas_count"]) != 1:
        raise WoodbakeError(f"xatlas made {int(result['atlas_count'])} atlases for {mesh.name}, not one: "
                            "raise --resolution or lower --padding")
    xfaces, uvn = result["faces"], result["uv"]
    sv, faces, uv = _split_atlas(mesh, xfaces, np.asarray(uvn, np.float64)[xfaces])
    width, height = int(result["width"]), int(result["height"])
    gap = pack_pad * min(resolution / max(width, 1), resolution / max(height, 1))
    return _with_stats(Atlas(
        vertices=mesh.vertices[sv],
        faces=faces,
        normals=mesh.normals[sv],
        uv=uv,
        source_vertex=sv,
        charts=int(result["charts"]),
        utilization=float(result["utilization"]),
        gap_px=float(gap),
        method="xatlas",
        attempts=attempts,
    ))


def keep_uvs(mesh: MeshData, charts: int = 0, gap_px: float = math.inf) -> Atlas:
    """Use the asset's own UVs as the atlas (they were checked by the caller: in [0, 1], no overlaps).

    Utilisation is the UV area of the triangles (the fraction of the square they cover, as
    xatlas reports it); `charts` and `gap_px` are the caller's measures (the gap between charts is
    measured only up to a texel, the least a kept atlas needs: infinite, i.e. null in the summary,
    when no two charts are closer).
    """
    if mesh.uv is None:
        raise UsageError(f"mesh {mesh.name} has no UVs to keep: use --uv auto or --uv unwrap")
    area = float(uv_areas(mesh.uv[mesh.faces]).sum())
    return _with_stats(Atlas(mesh.vertices, mesh.faces, mesh.normals, mesh.uv, np.arange(len(mesh.vertices)),
                             charts=int(charts), utilization=min(area, 1.0), gap_px=float(gap_px), method="kept",
                             charting=""))
