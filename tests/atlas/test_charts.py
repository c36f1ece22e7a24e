"""Fast charts (bake/atlas/charts.py, packed by bake/atlas/pack.py): overlap-free with gutters, positive
UV area, utilisation, stretch, determinism, a chart that must be split, and seam continuity of a bake against xatlas charts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from numba import njit
from scipy import ndimage

from contract import solid, srgb_encode, to_texture_space
from helpers import (load_baked, mesh_bounds, psnr, shared_path, specimen_linear, surface_samples, texture_lookup,
                     torus, uv_seams)

from bake.atlas import charts as charts_mod
from bake.atlas.crossings import crossing_charts

from bake.mesh import load as mesh_mod
from bake.mesh.topology import face_adjacency

from bake.atlas import unwrap as unwrap_mod
from bake.pipeline import bake_file
from bake.options import BakeOptions
from bake.texel.raster import uv_overlaps
from bake.wood.model import PAPER_PERTURB


def _mesh(tm: trimesh.Trimesh, name="m") -> mesh_mod.MeshData:
    v = np.asarray(tm.vertices, np.float64)
    f = np.asarray(tm.faces, np.int64)
    return mesh_mod.check(mesh_mod.MeshData(v, f, np.asarray(tm.vertex_normals, np.float32), None, name,
                                            [mesh_mod.Part(name, 0, len(f))]))


def _icosphere():
    return _mesh(trimesh.creation.icosphere(5), "ico")


def _torus():
    return _mesh(torus(120, 60), "torus")


def _helix_strip(turns=1.6, n=400):
    """A narrow ramp winding 1.6 times around the z axis with a tiny pitch: every normal is within a few
    degrees of +z, so one normal cone holds it all, but its plane projection overlaps itself."""
    t = np.linspace(0, 2 * np.pi * turns, n)
    rows = []
    for r in (1.0, 1.1, 1.2, 1.3):
        rows.append(np.column_stack([r * np.cos(t), r * np.sin(t), 0.02 * t]))
    v = np.concatenate(rows)
    faces = []
    for j in range(3):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            faces += [(a, b, d), (a, d, c)]
    return _mesh(trimesh.Trimesh(v, np.array(faces), process=False), "helix")


@njit(cache=False)
def _chart_ids(q, chart, resolution):
    """Texel (centre) -> chart id of a triangle covering it (-1: none; -2: two different charts)."""
    out = np.full((resolution, resolution), -1, np.int64)
    for f in range(q.shape[0]):
        ax, ay, bx, by, cx, cy = q[f, 0, 0], q[f, 0, 1], q[f, 1, 0], q[f, 1, 1], q[f, 2, 0], q[f, 2, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0:
            continue
        sg = 1.0 if area > 0 else -1.0
        for k in range(max(int(min(ay, by, cy)) - 1, 0), min(int(max(ay, by, cy)) + 2, resolution)):
            for i in range(max(int(min(ax, bx, cx)) - 1, 0), min(int(max(ax, bx, cx)) + 2, resolution)):
                px, py = i + 0.5, k + 0.5
                w0 = sg * ((bx - px) * (cy - py) - (by - py) * (cx - px))
                w1 = sg * ((cx - px) * (ay - py) - (cy - py) * (ax - px))
                w2 = sg * ((ax - px) * (by - py) - (ay - py) * (bx - px))
                if w0 >= 0 and w1 >= 0 and w2 >= 0:
                    c = chart[f]
                    if out[k, i] == -1 or out[k, i] == c:
                        out[k, i] = c
                    else:
                        out[k, i] = -2
    return out


def _face_charts(atlas):
    """Chart id per atlas face: connected components over shared atlas vertices (UV islands)."""
    import scipy.sparse as sp

    f = atlas.faces
    n = len(atlas.uv)
    rows = np.repeat(np.arange(len(f)), 3)
    m = sp.csr_matrix((np.ones(rows.size), (rows, f.reshape(-1))), shape=(len(f), n))
    adj = m @ m.T
    _, lab = sp.csgraph.connected_components(adj, directed=False)
    return lab


def assert_overlap_free(atlas, resolution, padding):
    """Every texel centre lies in at most one chart's triangles, and texels of two different charts are
    at least `padding` texels apart (Euclidean, centres); no sub-texel overlap at 4x resolution either."""
    chart = _face_charts(atlas)
    q = np.empty((len(atlas.faces), 3, 2))
    q[..., 0] = atlas.uv[atlas.faces, 0] * resolution
    q[..., 1] = (1 - atlas.uv[atlas.faces, 1]) * resolution
    ids = _chart_ids(q, chart, resolution)
    assert (ids != -2).all(), "a texel is covered by two charts"
    assert uv_overlaps(atlas.uv, atlas.faces, 4 * resolution) == 0
    for c in np.unique(ids[ids >= 0]):
        ys, xs = np.nonzero(ids == c)
        y0, y1 = max(ys.min() - padding, 0), min(ys.max() + padding + 1, resolution)
        x0, x1 = max(xs.min() - padding, 0), min(xs.max() + padding + 1, resolution)
        crop = ids[y0:y1, x0:x1]
        dist = ndimage.distance_transform_edt(crop != c)
        others = (crop >= 0) & (crop != c)
        if others.any():
            assert dist[others].min() >= padding - 1e-9, (int(c), float(dist[others].min()))


def _signed_areas(atlas):
    q = atlas.uv[atlas.faces]
    e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


@pytest.mark.parametrize("make", [_icosphere, _torus, _helix_strip], ids=["icosphere", "torus", "helix"])
def test_fast_charts_overlap_free_positive(make):
    m = make()
    atlas = unwrap_mod.unwrap(m, 1024, 8, charts="fast")
    assert atlas.charting == "fast"
    assert atlas.uv.min() >= 0 and atlas.uv.max() <= 1
    assert (_signed_areas(atlas) > 0).all()          # no flipped or degenerate triangle, no mirrored chart
    assert atlas.gap_px >= 8
    assert_overlap_free(atlas, 1024, 8)


def test_self_overlapping_chart_is_split():
    m = _helix_strip()
    v, f = unwrap_mod._welded(m)
    chart, planar, nc, splits = charts_mod.make_charts(v, f)
    assert splits >= 1 and nc >= 2
    assert not crossing_charts(planar, f, face_adjacency(f), chart, nc).any()


@pytest.mark.parametrize("make", [_icosphere, _torus], ids=["icosphere", "torus"])
def test_fast_charts_utilisation_and_stretch(make):
    atlas = unwrap_mod.unwrap(make(), 2048, 8, charts="fast")
    print(f"{atlas.charts} charts, utilisation {atlas.utilization:.3f}, UV area {atlas.uv_area:.3f}, "
          f"stretch {atlas.stretch_mean:.3f} / p95 {atlas.stretch_p95:.3f}")
    assert atlas.utilization >= 0.55
    assert atlas.uv_area >= 0.45
    assert atlas.stretch_p95 <= 1.3 * atlas.stretch_mean


def test_fast_charts_deterministic():
    a = unwrap_mod.unwrap(_torus(), 1024, 8, charts="fast")
    b = unwrap_mod.unwrap(_torus(), 1024, 8, charts="fast")
    assert a.uv.tobytes() == b.uv.tobytes() and a.faces.tobytes() == b.faces.tobytes()
    assert a.source_vertex.tobytes() == b.source_vertex.tobytes()


def test_bunny_targets():
    """The fast charts' targets on a real 69k-face scan (time is not asserted: the machine is shared)."""
    m = mesh_mod.check(mesh_mod.load(shared_path("meshes", "stanford-bunny.obj")))
    atlas = unwrap_mod.unwrap(m, 2048, 8, charts="fast")
    assert atlas.charting == "fast"
    assert atlas.utilization >= 0.60
    assert atlas.stretch_p95 <= 1.3 * atlas.stretch_mean
    assert (_signed_areas(atlas) > 0).all()
    assert uv_overlaps(atlas.uv, atlas.faces, 2048) == 0


# ----------------------------------------------------------------------------- seams of a bake

def _seam_psnrs(tmp_path, mesh_path, charts, spec_path, res=1024):
    width = 6.0
    out = tmp_path / f"{charts}.glb"
    summary = bake_file(mesh_path, out, BakeOptions(specimen=str(spec_path), specimen_width=width, resolution=res,
                                                     samples=16, uv="unwrap", padding=8, charts=charts,
                                                     filter="none"))
    assert summary["atlas"]["charting"] == charts
    mesh, texture = load_baked(out)
    bounds = mesh_bounds(mesh_path)
    spec = specimen_linear(spec_path)
    axis = summary["placement"]["axis"]

    def want(p):
        return srgb_encode(solid(to_texture_space(p, bounds, axis, spec.shape[1] / width), spec, "perturbed",
                                 PAPER_PERTURB))

    def got(uv):
        return srgb_encode(texture_lookup(texture, uv))

    pts, uvs, _ = surface_samples(mesh, 20000, seed=5)
    surface = psnr(got(uvs), want(pts))
    uv, x = mesh.visual.uv, mesh.vertices
    t = np.linspace(0.05, 0.95, 9)[:, None]
    seam_uv, seam_p, gap_uv, gap_p = [], [], [], []
    for a0, a1, ac, fa, b0, b1, bc, fb in uv_seams(mesh):
        p3 = x[a0] + t * (x[a1] - x[a0])
        for e0, e1, ec in ((a0, a1, ac), (b0, b1, bc)):
            puv = uv[e0] + t * (uv[e1] - uv[e0])
            seam_uv.append(puv)
            seam_p.append(p3)
            # 0.75 texel outside the chart, across the edge; the 3D point extrapolated on the triangle's plane
            d = uv[e1] - uv[e0]
            nrm = np.array([d[1], -d[0]]) / max(np.linalg.norm(d), 1e-12)
            if np.dot(uv[ec] - uv[e0], nrm) > 0:
                nrm = -nrm
            quv = puv + nrm * (0.75 / res)
            m2 = np.column_stack([uv[e1] - uv[e0], uv[ec] - uv[e0]])
            ab = np.linalg.solve(m2, (quv - uv[e0]).T).T
            gap_uv.append(quv)
            gap_p.append(x[e0] + ab[:, :1] * (x[e1] - x[e0]) + ab[:, 1:] * (x[ec] - x[e0]))
    seam = psnr(got(np.concatenate(seam_uv)), want(np.concatenate(seam_p)))
    gap = psnr(got(np.concatenate(gap_uv)), want(np.concatenate(gap_p)))
    return surface, seam, gap, summary["atlas"]


@pytest.mark.parametrize("shape", ["torus", "spot"])
def test_seam_psnr_fast_vs_xatlas(tmp_path, smooth_specimen, shape):
    """At 1024^2 the fast charts' surface / seam / gap PSNRs match xatlas charts' (within 1 dB) and stay high."""
    if shape == "torus":
        path = tmp_path / "torus.obj"
        torus(64, 32).export(path)
    else:
        path = shared_path("meshes", "spot.obj")
    fast = _seam_psnrs(tmp_path, path, "fast", smooth_specimen)
    ref = _seam_psnrs(tmp_path, path, "xatlas", smooth_specimen)
    print(f"{shape} 1024²: fast surface {fast[0]:.1f} / seam {fast[1]:.1f} / gap {fast[2]:.1f} dB "
          f"({fast[3]['charts']} charts); xatlas {ref[0]:.1f} / {ref[1]:.1f} / {ref[2]:.1f} dB ({ref[3]['charts']} charts)")
    for got, base in zip(fast[:3], ref[:3]):
        assert got >= base - 1.0 and got >= 55.0, (fast[:3], ref[:3])


def test_charts_option_is_validated():
    from bake.errors import UsageError

    assert BakeOptions().charts == "fast"
    BakeOptions(charts="xatlas").validate()
    with pytest.raises(UsageError, match="--charts"):
        BakeOptions(charts="smart").validate()


def _boundary_edges(chart, nbr):
    g = nbr
    return int(((g < 0) | (chart[np.maximum(g, 0)] != chart[:, None])).sum())


def test_charts_have_equal_texel_density():
    """Every chart's UV area equals its 3D area (each chart scaled to the same mean density)."""
    m = mesh_mod.check(mesh_mod.load(shared_path("meshes", "spot.obj")))
    v, f = unwrap_mod._welded(m)
    chart, planar, nc, _ = charts_mod.make_charts(v, f)
    p = v[f]
    a3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    e1, e2 = planar[:, 1] - planar[:, 0], planar[:, 2] - planar[:, 0]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    np.testing.assert_allclose(np.bincount(chart, a2, nc), np.bincount(chart, a3, nc), rtol=1e-9)


def test_boundary_smoothing_shortens_boundaries(monkeypatch):
    """Boundary smoothing moves teeth over: fewer chart-boundary edges on a scan, charts stay connected."""
    m = mesh_mod.check(mesh_mod.load(shared_path("meshes", "spot.obj")))
    v, f = unwrap_mod._welded(m)
    nbr = face_adjacency(f)
    smooth = charts_mod.make_charts(v, f)
    monkeypatch.setattr(charts_mod, "SMOOTH_PASSES", 0)
    rough = charts_mod.make_charts(v, f)
    assert _boundary_edges(smooth[0], nbr) < 0.95 * _boundary_edges(rough[0], nbr)
    assert charts_mod._connected_charts(smooth[0], charts_mod._face_pairs(nbr))[1] == smooth[2]
