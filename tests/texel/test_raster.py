"""Texel raster set-up: the affine texel -> texture-space maps, tile binning, sub-sample coverage and the
overlap count, checked against the geometry written out directly."""

from __future__ import annotations

import numpy as np
import pytest

from bake.texel.raster import TexelPlan, raster_subsamples, triangle_setup, uv_overlaps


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


def _raster_every_sample(q, f, sid, wx0, wy0, n):
    """The coverage rule written out: every sub-sample of the window tested against the triangle's three
    edge functions (>= 0 on the triangle's side: edges and corners belong to it), last writer wins."""
    a, b, c = q[f]
    area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if area == 0:
        return
    sgn = 1.0 if area > 0 else -1.0
    hs, ws = sid.shape
    py = (wy0 + (np.arange(hs) + 0.5) * (1.0 / n))[:, None]     # the sample positions as the kernel rounds them
    px = (wx0 + (np.arange(ws) + 0.5) * (1.0 / n))[None, :]
    w0 = sgn * ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px))
    w1 = sgn * ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px))
    w2 = sgn * ((a[0] - px) * (b[1] - py) - (a[1] - py) * (b[0] - px))
    sid[(w0 >= 0) & (w1 >= 0) & (w2 >= 0)] = f


@pytest.mark.parametrize("n", [1, 3, 4])
def test_row_spans_cover_exactly_the_samples_inside(n):
    """raster_subsamples (per row: the edges' crossings solved, the ends settled by the exact test, the
    span between filled) writes the owners a test of every sub-sample writes: random triangles, slivers,
    edges along sample rows and columns, corners on samples, triangles past the window, both windings."""
    rng = np.random.default_rng(5)
    wx0, wy0, size = 3, 5, 12
    tris = [rng.uniform(wx0 - 2, wx0 + size + 2, (3, 2)) for _ in range(300)]
    tris += [rng.uniform(wx0, wx0 + size, (3, 2)) * [1, 1] for _ in range(100)]
    tris = [t[::-1] if k % 2 else t for k, t in enumerate(tris)]                     # both windings
    on = lambda k: wy0 + (k + 0.5) * (1.0 / n)                                        # noqa: E731 a sample row
    onx = lambda k: wx0 + (k + 0.5) * (1.0 / n)                                       # noqa: E731 a sample column
    for k in range(40):
        y, x = on(k % (size * n)), onx((3 * k) % (size * n))
        tris.append(np.array([[wx0 + 0.3, y], [wx0 + size - 0.7, y], [x, y + 2.2 + k % 3]]))   # edge on a row
        tris.append(np.array([[x, wy0 + 0.2], [x, wy0 + size - 0.4], [x + 1.7, y]]))         # edge on a column
        tris.append(np.array([[x, y], [x + 1.0 / n, y], [x, y + 1.0 / n]]))                  # corners on samples
        tris.append(np.array([[wx0, y], [wx0 + size, y + 1e-7 * (k + 1)], [wx0 + size, y + 2e-7]]))   # slivers
        tris.append(np.array([[wx0 + 1, wy0 + 1], [wx0 + 9, wy0 + 1 + 1e-9 * k], [wx0 + 5, y]]))     # near-flat edge
    q = np.array(tris, np.float64)
    got = np.full((size * n, size * n), -1, np.int32)
    want = got.copy()
    for f in range(len(q)):
        raster_subsamples(q, f, got, wx0, wy0, n)
        _raster_every_sample(q, f, want, wx0, wy0, n)
        assert np.array_equal(got, want), f
