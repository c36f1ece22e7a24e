"""Eq. 7 both ways: C = 2 for an object twice the specimen cylinder; quilting keeps ring scale, no seams."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import synthetic_specimen

from bake.specimen import library as sp
from bake.specimen import quilt as synthesis
from bake.specimen.scale import choose_scale, enlargement
from bake.options import BakeOptions


def test_twice_as_wide_gets_c_2():
    spec = synthetic_specimen(w=256, h=512)
    ang = np.linspace(0, 2 * np.pi, 64)
    # a cylinder of radius 2 units, height 1, at 128 px per unit: 256 px, twice the 128 px specimen radius
    pts = np.column_stack([2 * np.cos(ang), 2 * np.sin(ang), np.linspace(-0.5, 0.5, 64)])
    s, src, radius, half_h = choose_scale(pts, spec, specimen_width=2.0)
    assert src == "specimen-width" and s == pytest.approx(128.0)
    c = enlargement(spec, s, radius, half_h)
    assert c == pytest.approx(2.0, rel=0.01)
    for method in ("bspline", "synthesize"):
        e = sp.enlarge_bspline(spec, c) if method == "bspline" else sp.enlarge_synthesize(spec, c)
        assert e.enlarge_method == method and e.enlarge == pytest.approx(2.0, rel=0.01)
        assert e.usable_radius >= radius * s - 1 and e.height >= 2 * half_h * s - 1


@pytest.mark.parametrize("style", ["pine_straight", "ash_dense", "oak_twisted", "walnut_knotty"])
def test_synthesis_keeps_ring_frequency_and_hides_seams(style):
    """A bundled specimen enlarged 2x: the extension (radius r..2r) has the rim's rings (the ring
    frequency of the specimen's rim zone, outside its heartwood boundary, within 10 %), seam lines
    no steeper than the wood beside them, and stays mirrored about the centre line."""
    spec = sp.load(style)           # the bundled specimen itself (1024 x 2048)
    q = synthesis.synthesize_enlarge(spec.pixels, spec.uc, 2.0, seed=1)
    r, cu = q.radius_in, int(q.centre_u)
    assert q.pixels.shape[1] == 2 * q.radius_out and q.radius_out >= 2 * r
    lo, hi = q.source
    assert r // 2 <= lo <= r - 24 and hi == r
    src = spec.pixels[:, int(spec.uc) + lo:int(spec.uc) + hi]            # the specimen's rim zone
    ext = q.pixels[:, cu + r:cu + 2 * r]                                  # the synthesised extension
    hp = max(8.0, src.shape[1] / 8)                                        # the same band for both
    f_src = synthesis.ring_frequency(src, highpass_px=hp)
    f_ext = synthesis.ring_frequency(ext, highpass_px=hp)
    assert abs(f_ext - f_src) / f_src < 0.10, (f_src, f_ext)
    v, h = synthesis.seam_ratio(q)
    assert v < 1.35 and h < 1.35, (v, h)
    # the extension stays mirrored about the centre line
    ext_l = q.pixels[:, cu - 2 * r:cu - r][:, ::-1]
    assert np.abs(ext_l - ext).mean() < 0.05 * ext.mean()


def test_same_seed_same_synthesis():
    spec = synthetic_specimen(w=256, h=256)
    a = synthesis.synthesize_enlarge(spec.pixels, spec.uc, 1.5, seed=4).pixels
    b = synthesis.synthesize_enlarge(spec.pixels, spec.uc, 1.5, seed=4).pixels
    assert np.array_equal(a, b)


def test_rim_zone_stops_at_the_heartwood_boundary():
    """stationary_rim: with a sharp colour change at 0.8 r the strips' source starts outside it."""
    rng = np.random.default_rng(0)
    h, r = 64, 200
    radius = np.arange(r)[None, :, None]
    rings = 0.05 * np.sin(2 * np.pi * radius / 9.0)
    base = np.where(radius < 160, 0.1, 0.5)
    half = (base + rings + 0.01 * rng.standard_normal((h, r, 1))).repeat(3, axis=2).astype(np.float32)
    lo = synthesis.stationary_rim(half, half)
    assert 160 <= lo <= 170, lo
    flat = (0.3 + rings + 0.01 * rng.standard_normal((h, r, 1))).repeat(3, axis=2).astype(np.float32)
    assert synthesis.stationary_rim(flat, flat) == r // 2       # no boundary: the outer half
