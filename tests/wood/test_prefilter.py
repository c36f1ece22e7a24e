"""Area sampling: footprints, prefilter tables, and the default bake against a dense
reference (32 x 32 point samples per texel) on an aliasing and a non-aliasing case."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks import aliasing   # the benchmark's cases (the repository root is on pytest's sys.path)
from contract import solid, srgb_encode, to_texture_space
from helpers import specimen_linear

from bake.errors import UsageError
from bake.options import BakeOptions
from bake.texel.raster import TriangleMaps
from bake.wood import footprint as fpm
from bake.wood import prefilter as pf
from bake.wood import pyramid, taps
from bake.wood.model import PAPER_PERTURB, bilinear

RES = 64   # 8 specimen px per texel


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("alias")


@pytest.fixture(scope="module")
def cases(folder):
    return {}


def _case(cases, folder, name):
    if name not in cases:
        geometry, content = name.split("/")
        case = aliasing.Case(folder, geometry, content, RES)
        ref, mask, _ = case.bake(aliasing.REFERENCE_SAMPLES, "none")
        cases[name] = (case, ref, mask == 1)
    return cases[name]


@pytest.mark.parametrize("name", ["endgrain/aliasing", "flatsawn/aliasing"])
def test_default_halves_rms_on_aliasing_case(cases, folder, name):
    """Rings 2-3 px apart, texels over 8 px: the default 16-sample bake at least halves plain 16's RMS error."""
    case, ref, covered = _case(cases, folder, name)
    plain = aliasing.rms(case.bake(16, "none")[0], ref, covered)
    filt = aliasing.rms(case.bake(16, pf.DEFAULT_FILTER)[0], ref, covered)
    assert filt <= 0.5 * plain, (filt, plain)


@pytest.mark.parametrize("name", ["endgrain/smooth", "flatsawn/smooth"])
def test_default_loses_nothing_on_smooth_case(cases, folder, name):
    """Rings 24-36 px apart: the default 16-sample bake is within 0.3 dB of plain 16 (or better)."""
    case, ref, covered = _case(cases, folder, name)
    plain = aliasing.psnr(case.bake(16, "none")[0], ref, covered)
    filt = aliasing.psnr(case.bake(16, pf.DEFAULT_FILTER)[0], ref, covered)
    assert filt >= plain - 0.3, (filt, plain)


@pytest.mark.parametrize("samples", [1, 4, 64])
@pytest.mark.parametrize("name", ["endgrain/aliasing", "endgrain/smooth", "flatsawn/aliasing", "flatsawn/smooth"])
def test_default_is_never_worse_than_plain(cases, folder, name, samples):
    """At the other sample counts too the default filter is at least as close to the dense reference
    as plain point sampling (the merged 2 x 2 cells of filter box included)."""
    case, ref, covered = _case(cases, folder, name)
    plain = aliasing.psnr(case.bake(samples, "none")[0], ref, covered)
    filt = aliasing.psnr(case.bake(samples, pf.DEFAULT_FILTER)[0], ref, covered)
    assert filt >= plain - 0.3, (filt, plain)


def _contract_point_bake(case, samples):
    """The contract's point-sample bake of an aliasing.Case quad, computed here: each texel the
    linear-light mean of the contract at its n x n cell centres, encoded to 8-bit sRGB."""
    res, n = case.resolution, int(round(math.sqrt(samples)))
    spec = specimen_linear(case.specimen)
    s = spec.shape[1] / case.base["specimen_width"]
    plane = aliasing.CASES[case.name.split("/")[0]][0]
    place = {k: case.base[k] for k in ("offset", "tilt", "spin") if k in case.base}
    half = aliasing.QUAD_UNITS / 2
    bounds = np.array([[-half, -half, 0.0], [half, half, 0.0]]) if plane == "xy" else \
        np.array([[-half, 0.0, -half], [half, 0.0, half]])
    j, i = np.mgrid[0:res, 0:res]
    acc = 0.0
    for sj in range(n):
        for si in range(n):
            u = (i + (si + 0.5) / n) / res                   # texel row 0 is the top: v = 1 there
            v = 1.0 - (j + (sj + 0.5) / n) / res
            a, b = (2 * u - 1).ravel() * half, (2 * v - 1).ravel() * half
            p = np.column_stack([a, b, 0 * a]) if plane == "xy" else np.column_stack([a, 0 * a, b])
            tp = to_texture_space(p, bounds, case.base["axis"], s, **place)
            acc = acc + solid(tp, spec, "perturbed", PAPER_PERTURB)
    return np.round(srgb_encode(acc / (n * n)) * 255).reshape(res, res, 3).astype(int)


@pytest.mark.parametrize("samples", [1, 4])
def test_filter_none_is_the_point_sample_bake(cases, folder, samples):
    """--filter none is the contract's point sample, to 8-bit rounding, where the prefilter
    measurably differs (rings 2-3 px apart, 8 specimen px per texel): a `none` that still
    filtered, or a contract point sample that drifted, fails here."""
    case, _, _ = _case(cases, folder, "endgrain/aliasing")
    want = _contract_point_bake(case, samples)
    tex, mask, _ = case.bake(samples, "none")
    covered = mask == 1
    assert covered.mean() > 0.99                             # the quad fills the texture
    diff = np.abs(tex.astype(int) - want)[covered]
    assert diff.max() <= 1, (diff.max(), (diff > 1).mean())
    # the same texels prefiltered are far from the point sample: the check above can tell them apart
    boxed = np.abs(case.bake(samples, pf.DEFAULT_FILTER)[0].astype(int) - want)[covered]
    assert boxed.mean() > 5 and (boxed > 1).mean() > 0.5, (boxed.mean(), (boxed > 1).mean())


def test_small_footprints_reproduce_the_contract(folder):
    """Where a sub-sample covers under a specimen px, every filter is the contract's bilinear tap
    (to 8-bit rounding): nothing is blurred that does not alias."""
    case = aliasing.Case(folder, "endgrain", "smooth", RES, px_per_texel=0.5)
    none = case.bake(16, "none")[0].astype(int)
    for f in ("box", "sat", "aniso", "trilinear"):
        got = case.bake(16, f)[0].astype(int)
        assert np.abs(got - none).max() <= 1, f


def _paper_terms():
    """The paper's eq. 4 terms as float32 (amps, freqs)."""
    return (np.array([a for a, _ in PAPER_PERTURB], np.float32), np.array([f for _, f in PAPER_PERTURB], np.float32))


def _along(f, x, y, h, eps):
    """Central difference of f(x, y) along the 2-D direction h[:2]."""
    return (f(x + eps * h[0], y + eps * h[1]) - f(x - eps * h[0], y - eps * h[1])) / (2 * eps)


def _off_pith(rng, count, reach, min_r):
    """Up to `count` random (x, y) in [-reach, reach]^2 at least `min_r` from the pith."""
    for x, y in rng.uniform(-reach, reach, (count, 2)):
        if math.hypot(x, y) >= min_r:
            yield x, y


def _rho(x, y, amps, freqs):
    r = math.hypot(x, y)
    th = math.atan2(abs(y), x)
    return r * (1 + sum(float(a) * math.sin(float(f) * th) for a, f in zip(amps, freqs)))   # float64


def test_footprint_matches_finite_differences():
    """Away from the pith the footprint's u half-axes are the mapping's derivative along the cell
    half extents (eq. 1-6 with the perturbation), and its v half-axes are dz."""
    amps, freqs = _paper_terms()
    rng = np.random.default_rng(3)
    for x, y in _off_pith(rng, 200, 400, 50):
        hx = rng.normal(0, 0.5, 3)
        hy = rng.normal(0, 0.5, 3)
        rho_m, dux, duy, dvx, dvy = fpm.footprint(x, y, hx, hy, amps, freqs, 3)
        if abs(y) < 2.0:   # theta = atan2(|y|, x) folds at y = 0: the gradient jumps there
            continue
        eps = 1e-4
        fx, fy = (_along(lambda a, b: _rho(a, b, amps, freqs), x, y, h, eps) for h in (hx, hy))
        r = math.hypot(x, y)
        t = abs((x * hx[1] - y * hx[0]) / r) + abs((x * hy[1] - y * hy[0]) / r)
        bend = (_rho(x, y, amps, freqs) / r) * min(t * t / (2 * r), t)    # the rings' curvature over the cell
        # same direction as the derivative, total extent = linear extent + half the bend
        assert dux * fy == pytest.approx(duy * fx, abs=1e-3)
        assert abs(dux) + abs(duy) == pytest.approx(abs(fx) + abs(fy) + bend / 2, rel=1e-3, abs=1e-3)
        assert dux * fx >= 0 and duy * fy >= 0
        assert (dvx, dvy) == (hx[2], hy[2])
        assert rho_m == pytest.approx(_rho(x, y, amps, freqs), abs=0.05)


def test_footprint_folds_at_the_pith():
    """A cell over r = 0 reads the radius interval [0, rho + e]: centre moves out, width stays bounded."""
    amps = np.zeros(0, np.float32)
    freqs = np.zeros(0, np.float32)
    for x, y in ((0.0, 0.0), (0.1, -0.05), (0.3, 0.2)):
        rho_m, dux, duy, _, _ = fpm.footprint(x, y, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), amps, freqs, 0)
        r = math.hypot(x, y)
        e = abs(dux) + abs(duy)
        assert rho_m - e == pytest.approx(0.0, abs=1e-9)        # the interval starts at the pith
        assert r <= rho_m + e + 1e-9 and rho_m + e <= r + 2 * math.sqrt(2) + 1e-9
        assert e <= 2.0 + 1e-9


def test_pyramid_levels_are_area_averages_at_odd_sizes():
    rng = np.random.default_rng(0)
    spec = rng.random((37, 53, 3)).astype(np.float32)
    for kernel in ("box", "tent"):
        pyr, levels, scales = pyramid.build_pyramid(spec, kernel)
        size = [pyramid.LEVEL_WIDTH, pyramid.LEVEL_HEIGHT]
        assert tuple(levels[-1, size]) == (1, 1)
        assert tuple(levels[1, size]) == (27, 19)
        top = pyr[levels[-1, pyramid.LEVEL_OFFSET]]
        # area averages keep the mean up to the clamped edge weights of odd sizes
        np.testing.assert_allclose(top, spec.reshape(-1, 3).mean(0), atol=0.02)


def test_sat_one_pixel_box_is_the_bilinear_tap():
    """A 1 x 1 px box over the pixel image is the contract's bilinear lookup, borders clamped."""
    from numba import njit

    rng = np.random.default_rng(1)
    spec = rng.random((20, 30, 3)).astype(np.float32)
    sat = pyramid.build_sat(spec)

    @njit
    def sat_taps(sat, us, vs):
        out = np.empty((us.shape[0], 3))
        for k in range(us.shape[0]):
            r, g, b = taps.tap_sat(sat, pyramid.SAT_MARGIN, us[k], vs[k], 0.5, 0.5)
            out[k] = (r, g, b)
        return out

    us = rng.uniform(-3, 33, 500)
    vs = rng.uniform(-3, 23, 500)
    np.testing.assert_allclose(sat_taps(sat, us, vs), bilinear(spec, us, vs), atol=2e-5)


def test_filter_option_validated_and_reported(cases, folder):
    with pytest.raises(UsageError):
        BakeOptions(filter="gauss").validate()
    assert BakeOptions().filter == pf.DEFAULT_FILTER
    case, _, _ = _case(cases, folder, "endgrain/aliasing")
    from bake.pipeline import bake_mesh

    res = bake_mesh(case.mesh, BakeOptions(samples=4, filter="aniso", **case.base), ".obj")
    assert res.summary["filter"] == "aniso"


def test_footprint_of_a_tabulated_ring_shape():
    """Disc specimens tabulate eta(phi) at the full angle (wood.model.shape_eta): the footprint takes its
    derivative, with no fold at y = 0."""
    from bake.wood.model import shape_eta

    n = 360
    phi = -math.pi + 2 * math.pi * np.arange(n) / n
    tab = (0.08 * np.sin(3 * phi) + 0.03 * np.cos(7 * phi)).astype(np.float32)
    empty = np.zeros(0, np.float32)

    def rho(x, y):
        return math.hypot(x, y) * (1 + float(shape_eta(x, y, tab)[0]))

    rng = np.random.default_rng(5)
    for x, y in _off_pith(rng, 100, 300, 60):
        h = rng.normal(0, 0.5, 3)
        _, du, dv_zero, _, _ = fpm.footprint(x, y, h, np.zeros(3), tab, empty, n)
        eps = 1e-3
        fd = _along(rho, x, y, h, eps)
        assert abs(du) == pytest.approx(abs(fd), rel=0.05, abs=0.02)


def _box_reference(spec, xa, xb, ya, yb):
    """Integral of the pixel image (pixel (i, j) = [i, i+1) x [j, j+1), edges extended) over a box,
    by exact 1-D overlaps on a grid wide enough to hold it (numpy, float64)."""
    h, w = spec.shape[:2]
    i = np.arange(int(np.floor(xa)) - 1, int(np.ceil(xb)) + 1)
    j = np.arange(int(np.floor(ya)) - 1, int(np.ceil(yb)) + 1)
    wx = np.clip(np.minimum(xb, i + 1) - np.maximum(xa, i), 0, None)
    wy = np.clip(np.minimum(yb, j + 1) - np.maximum(ya, j), 0, None)
    pix = spec[np.clip(j, 0, h - 1)][:, np.clip(i, 0, w - 1)].astype(np.float64)
    return np.einsum("j,i,jic->c", wy, wx, pix)


def _box_taps(spec, max_half, us, vs, hus, hvs):
    from numba import njit
    from bake.wood.model import prepare_specimen

    spec4 = prepare_specimen(spec)
    base = spec4.reshape(-1, 4)
    pyr, rows = pyramid.build_box_levels(spec, pyramid.box_levels_needed(max_half))

    @njit
    def box_taps(base, pyr, rows, us, vs, hus, hvs):
        out = np.empty((us.shape[0], 3))
        for k in range(us.shape[0]):
            r, g, b = taps.tap_box(base, pyr, rows, np.float32(us[k]), np.float32(vs[k]),
                                 np.float32(hus[k]), np.float32(hvs[k]))
            out[k] = (r, g, b)
        return out

    return box_taps(base, pyr, rows, us, vs, hus, hvs), rows


def test_box_is_the_exact_pixel_integral_up_to_its_span():
    """Filter box below BOX_SPAN: the exact average of the pixel image over the box (what the SAT
    gives), edges extended, at any position, near borders and past them."""
    rng = np.random.default_rng(2)
    spec = rng.random((40, 50, 3)).astype(np.float32)
    n = 400
    us = rng.uniform(-6, 56, n)
    vs = rng.uniform(-6, 46, n)
    hus = rng.uniform(0.5, pyramid.BOX_SPAN / 2, n)
    hvs = rng.uniform(0.5, pyramid.BOX_SPAN / 2, n)
    got, rows = _box_taps(spec, pyramid.BOX_SPAN / 2, us, vs, hus, hvs)
    assert rows.shape[0] == 1          # nothing that wide needs a coarse level: no table is built
    for k in range(n):
        u = min(max(us[k], -0.5), 50.5)
        v = min(max(vs[k], -0.5), 40.5)
        ref = _box_reference(spec, u - hus[k], u + hus[k], v - hvs[k], v + hvs[k]) / (4 * hus[k] * hvs[k])
        np.testing.assert_allclose(got[k], ref, atol=2e-5)
    # a 1 x 1 px box is the contract's bilinear tap
    one, _ = _box_taps(spec, 1.0, us, vs, np.full(n, 0.5), np.full(n, 0.5))
    np.testing.assert_allclose(one, bilinear(spec, us, vs), atol=2e-5)


def test_box_on_coarse_levels():
    """Boxes wider than BOX_SPAN use the 2 x 2 box pyramid: exact where the box's edges fall on the
    level's pixel edges, and close to the exact integral elsewhere."""
    rng = np.random.default_rng(4)
    spec = rng.random((96, 128, 3)).astype(np.float32)
    # aligned: level 2 pixels are 4 px; a 24 x 16 px box on multiples of 4 is read on level 2
    us = np.array([40.0, 64.0, 100.0])
    vs = np.array([24.0, 48.0, 72.0])
    got, rows = _box_taps(spec, 16.0, us, vs, np.full(3, 12.0), np.full(3, 8.0))
    assert rows.shape[0] == 3
    for k in range(3):
        ref = _box_reference(spec, us[k] - 12, us[k] + 12, vs[k] - 8, vs[k] + 8) / (24 * 16)
        np.testing.assert_allclose(got[k], ref, atol=2e-5)
    # unaligned: only the part-covered border pixels of the level are averages
    n = 200
    us = rng.uniform(20, 108, n)
    vs = rng.uniform(20, 76, n)
    hus = rng.uniform(5, 16, n)
    hvs = rng.uniform(5, 16, n)
    got, _ = _box_taps(spec, 16.0, us, vs, hus, hvs)
    ref = np.array([_box_reference(spec, u - a, u + a, v - b, v + b) / (4 * a * b)
                    for u, v, a, b in zip(us, vs, hus, hvs)])
    assert np.abs(got - ref).max() < 0.03         # the pixels are uniform in [0, 1]: sd 0.29


def _maps(dxdx, dxdy):
    """raster.TriangleMaps with these Jacobians (the rest unused here)."""
    n = len(dxdx)
    return TriangleMaps(np.zeros((n, 2)), np.zeros((n, 3)), np.asarray(dxdx, np.float64), np.asarray(dxdy, np.float64))


def test_sub_grid_merges_only_box_grids_of_large_cells():
    """Filter box merges 4 x 4 grids of >= 1 px cells to 2 x 2; finer grids, smaller cells and other
    filters keep n x n."""
    dxdx, dxdy = np.zeros((2, 3)), np.zeros((2, 3))
    dxdx[0, 0], dxdy[0, 1] = 8.0, 6.0          # cells of 2 x 1.5 px at n = 4
    dxdx[1, 0], dxdy[1, 1] = 8.0, 3.0          # 0.75 px along y: not merged
    geom = _maps(dxdx, dxdy)
    np.testing.assert_array_equal(fpm.sub_grid(geom, 4, "box"), [2, 4])
    np.testing.assert_array_equal(fpm.sub_grid(geom, 8, "box"), [8, 8])
    np.testing.assert_array_equal(fpm.sub_grid(geom, 4, "sat"), [4, 4])
    np.testing.assert_array_equal(fpm.sub_grid(geom, 1, "box"), [1, 1])


def test_footprint_bound_holds():
    """footprint_bound is >= every half width the footprint gives for the triangles' cells."""
    rng = np.random.default_rng(6)
    amps, freqs = _paper_terms()
    jac = rng.normal(0, 6, (50, 6))
    geom = _maps(jac[:, :3], jac[:, 3:])
    for samples in (1, 16, 64):
        n = int(round(math.sqrt(samples)))
        sub = fpm.sub_grid(geom, n, "box")
        bound = fpm.footprint_bound(geom, sub, amps, freqs)
        worst = 0.0
        for t in range(50):
            hx, hy = geom.dxdx[t] / (2 * sub[t]), geom.dxdy[t] / (2 * sub[t])
            for x, y in rng.uniform(-30, 30, (40, 2)):
                _, dux, duy, dvx, dvy = fpm.footprint(x, y, hx, hy, amps, freqs, 3)
                worst = max(worst, math.hypot(dux, duy), abs(dux) + abs(duy), abs(dvx) + abs(dvy))
        assert worst <= bound, (samples, worst, bound)


def test_footprint_skip_bound_holds():
    """Where the baker skips the footprint pass (baker._needs_footprints is False), the footprint
    really is within the 1 px box that equals the plain tap: every half width <= 1/2."""
    from bake.texture.bake import _needs_footprints
    from bake.wood.model import Batch

    rng = np.random.default_rng(7)
    amps, freqs = _paper_terms()
    g, k = fpm.footprint_gain(amps, freqs)
    skipped = 0
    for _ in range(3000):
        x, y = rng.uniform(-3, 3, 2) * 10.0 ** rng.uniform(-2, 2)
        jac = rng.normal(0, 1.0, 6) * 10.0 ** rng.uniform(-1, 0.5)
        dxdx, dxdy = jac[:3], jac[3:]
        fp = np.zeros((fpm.FP_ROWS, 1), np.float32)
        fp[fpm.FP_HALF, 0] = 0.125                                   # 4 x 4 cells
        px, py = np.array([x], np.float32), np.array([y], np.float32)
        pts = Batch(px, py, *(np.zeros(1, np.float32) for _ in range(5)))
        cj = np.array([np.linalg.norm(dxdx) + np.linalg.norm(dxdy)], np.float32)
        if _needs_footprints(cj, np.zeros(1, np.int32), fp, pts, 0, 1, g, k):
            continue
        skipped += 1
        _, dux, duy, dvx, dvy = fpm.footprint(float(px[0]), float(py[0]), dxdx * 0.125, dxdy * 0.125, amps, freqs, 3)
        assert abs(dux) + abs(duy) <= 0.5 + 1e-6 and abs(dvx) + abs(dvy) <= 0.5 + 1e-6
    assert skipped > 300          # the bound is not vacuous
