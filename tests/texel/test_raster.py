"""Texel raster set-up: the affine texel -> texture-space maps, tile binning and the overlap count,
checked against the geometry written out directly."""

from __future__ import annotations

import numpy as np

from bake.texel.raster import TexelPlan, triangle_setup, uv_overlaps


def _tri(rng, n):
    uv = rng.uniform(0.05, 0.95, (3 * n, 2))
    pts = rng.normal(size=(3 * n, 3))
    return uv, np.arange(3 * n).reshape(n, 3), pts


def test_affine_map_reproduces_corners_and_barycentric_points():
    rng = np.random.default_rng(1)
    uv, faces, pts = _tri(rng, 20)
    res = 256
    q, geom, ok = triangle_setup(uv, faces, pts, res)
    assert ok.all()
    for f in range(len(faces)):
        x0, dx, dy = geom.x0[f], geom.dxdx[f], geom.dxdy[f]
        q0x, q0y = geom.q0[f]
        for k in range(3):
            # X(q_k) = X0 + dXdx (x - q0x) + dXdy (y - q0y) must be the corner itself
            got = x0 + dx * (q[f, k, 0] - q0x) + dy * (q[f, k, 1] - q0y)
            assert np.allclose(got, pts[faces[f, k]], atol=1e-9)
        # and a barycentric interior point maps to the barycentric mix of the corners
        w = rng.dirichlet([1, 1, 1])
        qx, qy = w @ q[f]
        got = x0 + dx * (qx - q0x) + dy * (qy - q0y)
        assert np.allclose(got, w @ pts[faces[f]], atol=1e-9)
    # texel y runs down: v = 1 is row 0
    assert np.allclose(q[..., 1], (1 - uv[faces, 1]) * res)


def test_degenerate_uv_triangles_are_never_rasterised():
    uv = np.array([[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]])      # collinear in UV
    q, geom, ok = triangle_setup(uv, np.array([[0, 1, 2]]), np.eye(3), 64)
    assert not ok[0] and not geom.dxdx[0].any() and not geom.dxdy[0].any()
    plan = TexelPlan(uv, np.array([[0, 1, 2]]), np.eye(3), 64, 16, 2)
    assert len(plan.items) == 0


def test_tiles_list_every_triangle_whose_box_touches_them():
    rng = np.random.default_rng(2)
    uv, faces, pts = _tri(rng, 40)
    res, tile, pad = 256, 32, 3
    plan = TexelPlan(uv, faces, pts, res, tile, pad)
    nt = plan.tiles_per_side
    halo = pad + 1
    for f in range(len(faces)):
        lo = np.floor((plan.q[f].min(axis=0) - halo) / tile).clip(0, nt - 1).astype(int)
        hi = np.floor((plan.q[f].max(axis=0) + halo) / tile).clip(0, nt - 1).astype(int)
        for ty in range(nt):
            for tx in range(nt):
                k = ty * nt + tx
                listed = f in plan.items[plan.start[k]:plan.start[k + 1]]
                want = lo[0] <= tx <= hi[0] and lo[1] <= ty <= hi[1]
                assert listed == want, (f, tx, ty)


def test_overlap_count_is_the_doubly_covered_texel_centres():
    res = 64
    a = np.array([[0.1, 0.1], [0.6, 0.1], [0.1, 0.6]])
    disjoint = np.concatenate([a, [[0.9, 0.9], [0.65, 0.9], [0.9, 0.65]]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    assert uv_overlaps(disjoint, faces, res) == 0
    same = np.concatenate([a, a])
    # two copies of one triangle: every texel centre strictly inside it is covered twice
    cx, cy = np.meshgrid(np.arange(res) + 0.5, np.arange(res) + 0.5)
    u, v = cx / res, 1 - cy / res
    inside = (u > 0.1) & (v > 0.1) & (u + v < 0.7)
    n = uv_overlaps(same, faces, res)
    assert abs(n - int(inside.sum())) <= 2 * res * 0.05 and n > 0     # edges: strictness within a few texels
