"""Eq. 7 by B-spline, evaluated at lookup time, against the specimen actually enlarged.

The independent statement is the README's: the specimen resized C times with OpenImageIO's
B-spline filter, then the contract's lookups at s px per mesh unit in that enlarged image.
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
import trimesh
from PIL import Image

from contract import solid, srgb_decode, srgb_encode, to_texture_space
from helpers import load_baked, mesh_bounds, psnr, specimen_linear, surface_samples, texture_lookup, torus, write_png

from bake.pipeline import bake_file

from bake.options import BakeOptions


@pytest.fixture(scope="module")
def detailed_specimen(tmp_path_factory):
    """256 x 384, detail at several scales across the whole image, halves different."""
    h, w = 384, 256
    u = (np.arange(w) + 0.5)[None, :]
    v = (np.arange(h) + 0.5)[::-1, None]
    rng = np.random.default_rng(3)
    r = 0.5 + 0.25 * np.sin(np.abs(u - 120) / 2.7 + v / 90.0) + 0.1 * np.sin(u / 9.0)
    g = 0.4 + 0.2 * np.cos(np.abs(u - 120) / 5.3) * np.cos(v / 31.0)
    b = 0.3 + 0.15 * np.sin(u / 13.0 + v / 7.0) + 0.1 * (u > 120)
    img = np.stack(np.broadcast_arrays(r, g, b), axis=-1) + rng.uniform(-0.01, 0.01, (h, w, 3))
    return write_png(tmp_path_factory.mktemp("enl") / "detailed.png", np.clip(img, 0, 1))


def _enlarged_linear(path, c):
    """The specimen (linear, bottom-up) resized C times with OpenImageIO's B-spline filter."""
    img = srgb_decode(np.asarray(Image.open(path).convert("RGB"), float) / 255.0).astype(np.float32)
    h, w = img.shape[:2]
    nw, nh = int(round(w * c)), int(round(h * c))
    dst = oiio.ImageBufAlgo.resize(oiio.ImageBuf(np.ascontiguousarray(img)), filtername="bspline",
                                   roi=oiio.ROI(0, nw, 0, nh, 0, 1, 0, 3))
    big = np.asarray(dst.get_pixels(oiio.FLOAT), np.float64).reshape(nh, nw, 3)
    return big[::-1], nw / w


@pytest.mark.parametrize("mode", ["revolve", "blend"])
def test_bspline_enlargement_matches_enlarged_specimen(tmp_path, detailed_specimen, mode):
    """A torus that needs C ~ 2.7: lookups equal the contract on the really enlarged specimen."""
    mesh_path = tmp_path / "t.obj"
    torus().export(mesh_path)
    width = 1.08           # specimen width in mesh units: the torus (diameter 2.7) needs C ~ 2.7
    out = tmp_path / "t.glb"
    summary = bake_file(mesh_path, out, BakeOptions(specimen=str(detailed_specimen), specimen_width=width, mode=mode,
                                                    resolution=512, samples=4, uv="unwrap", padding=4,
                                                    filter="none"))
    c = summary["specimen"]["enlarge"]
    assert summary["specimen"]["enlarge_method"] == "bspline"
    uc = summary["specimen"]["centre_u"]        # detected (the halves differ): ~120 px
    assert c == pytest.approx(2.7 * 256 / width / (2 * min(uc, 256 - uc)), rel=1e-3)
    assert summary["specimen"]["px_per_unit"] == pytest.approx(256 / width / c, rel=1e-9)   # original px
    big, sx = _enlarged_linear(detailed_specimen, c)
    mesh, texture = load_baked(out)
    bounds = mesh_bounds(mesh_path)
    pts, uv, _ = surface_samples(mesh, 20000, seed=5)
    tpts = to_texture_space(pts, bounds, summary["placement"]["axis"], summary["specimen"]["px_per_unit"] * sx)
    want = solid(tpts, big, mode, (), centre_u=uc * sx)
    got = texture_lookup(texture, uv)
    value = psnr(srgb_encode(got), srgb_encode(want))
    # C ignored (the object at s px per unit on the specimen as it is: rings C times too fine)
    small = specimen_linear(detailed_specimen)
    wrong = psnr(srgb_encode(got), srgb_encode(solid(tpts / sx * c, small, mode, (), centre_u=uc)))
    print(f"eq. 7 bspline {mode}: {value:.1f} dB (C ignored: {wrong:.1f} dB)")
    assert value >= 52.0, value     # measured 54.6 dB (revolve), 54.9 dB (blend): what the image OIIO builds gives
    assert wrong < 30.0, wrong


def test_huge_enlargement_is_not_refused(tmp_path):
    """A 20 m beam on the default specimen (C ~ 17) bakes: nothing C^2-sized is built."""
    mesh_path = tmp_path / "beam.glb"
    trimesh.creation.box((20.0, 3.0, 2.0)).export(mesh_path)
    out = tmp_path / "beam_wood.glb"
    summary = bake_file(mesh_path, out, BakeOptions(resolution=64, samples=1))
    assert summary["specimen"]["enlarge"] > 10
    assert out.is_file()
    t = summary["timings"]                      # every second accounted for: the stages
    stages = sum(v for k, v in t.items() if k != "total_s")   # sum to >= 95 % of the total
    assert "enlarge_s" in t and stages >= 0.95 * t["total_s"], t
