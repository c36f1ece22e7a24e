"""The compiled kernel against the contract (tests/contract.py), and tiles against no tiles."""

from __future__ import annotations

import numpy as np
import pytest

from contract import solid, srgb_encode
from helpers import torus

from bake.texture import bake as baker

from bake.mesh import load as mesh_mod

from bake.atlas import unwrap as unwrap_mod
from bake.colour import encode_srgb8, encode_srgb8_lut, srgb8_luts
from bake.texture.pad import fill_empty
from bake.texel.raster import TexelPlan
from bake.wood.model import MODES, PAPER_PERTURB, WoodParams, prepare_specimen, wood_points


def _specimen(h=512, w=256, seed=0):
    """Linear, bottom-up: smooth rings plus pixel noise (so bilinear weights matter)."""
    rng = np.random.default_rng(seed)
    u = (np.arange(w) + 0.5)[None, :]
    v = (np.arange(h) + 0.5)[:, None]
    base = 0.5 + 0.35 * np.sin(np.abs(u - w / 2) / 3.0) * np.cos(v / 40.0)
    img = np.stack([base, 0.8 * base + 0.1 * u / w, 0.3 + 0.2 * np.cos(v / 17.0) + 0 * u], axis=-1)
    img = img + rng.uniform(-0.08, 0.08, img.shape)
    return np.clip(img, 0, 1).astype(np.float32)


@pytest.mark.parametrize("mode,perturb", [(m, PAPER_PERTURB) for m in MODES] + [("perturbed", ())])
def test_kernel_matches_contract(mode, perturb):
    """>= 1 M random points, inside and beyond the specimen, through the pith: |sRGB diff| <= 1/255.

    ("perturbed", no terms) is eq. 3 with eta = 0: it once read an empty disc table instead."""
    spec = _specimen()
    h, w = spec.shape[:2]
    centre_u = 117.25
    rng = np.random.default_rng(1)
    n = 1_000_000
    pts = np.column_stack([rng.uniform(-1.3, 1.3, n) * w / 2, rng.uniform(-1.3, 1.3, n) * w / 2,
                           rng.uniform(-0.6, 0.6, n) * h]).astype(np.float32)
    pts[:1000, :2] *= 1e-3                       # near r = 0
    pts[1000:1100, :2] = 0.0                     # at r = 0
    pts[1100:1200, 1] = 0.0                      # on y = 0, where theta folds
    params = WoodParams(mode, perturb)
    amps, freqs = params.terms()
    got = wood_points(pts, prepare_specimen(spec), np.float32(centre_u), params.mode_id, amps, freqs)
    want = solid(pts.astype(np.float64), spec.astype(np.float64), mode, perturb, centre_u=centre_u)
    diff = np.abs(srgb_encode(got) - srgb_encode(want)).max()
    assert diff <= 1 / 255, diff


def test_srgb_tables_equal_encoder():
    lut, thr = srgb8_luts()
    x = np.concatenate([np.random.default_rng(2).random(20000), thr, np.nextafter(thr, 0), [0, 1, -1, 2, np.nan]])
    for c in x.astype(np.float32):
        assert encode_srgb8_lut(lut, thr, c) == encode_srgb8(c), c


@pytest.fixture(scope="module")
def atlas_plan():
    tm = torus(24, 12)
    mesh = mesh_mod.MeshData(vertices=np.asarray(tm.vertices, float), faces=np.asarray(tm.faces, np.int64),
                             normals=np.asarray(tm.vertex_normals, np.float32), uv=None, name="torus")
    atlas = unwrap_mod.unwrap(mesh, 256, 4)
    pts = atlas.vertices * 100.0
    return atlas, pts


@pytest.mark.parametrize("mode", ["revolve", "perturbed"])
def test_tiled_equals_untiled(atlas_plan, mode):
    """Tile sizes 16 .. >= resolution give the same bytes (texture, mask, padded texture)."""
    atlas, pts = atlas_plan
    spec = _specimen()
    params = WoodParams(mode)
    amps, freqs = params.terms()
    outs = []
    for tile in (16, 48, 100, 256, 1000):
        plan = TexelPlan(atlas.uv, atlas.faces, pts, 256, tile, 4)
        rgb, mask, count = baker.bake_texture(plan, 9, spec, 128.0, params.mode_id, amps, freqs)
        outs.append((rgb, mask, count, fill_empty(rgb, mask)))
    rgb0, mask0, count0, pad0 = outs[0]
    assert (mask0 == 1).sum() > 1000 and (mask0 == 2).sum() > 100
    for rgb, mask, count, pad in outs[1:]:
        assert count == count0
        assert np.array_equal(mask, mask0)
        assert np.array_equal(rgb, rgb0)
        assert np.array_equal(pad, pad0)
    assert (pad0[mask0 > 0] == rgb0[mask0 > 0]).all()


def test_one_thread_equals_threads(atlas_plan, monkeypatch):
    """A small atlas bakes on one thread (run_tiles, SERIAL_SAMPLES); the threaded run of the same
    plan, colour and maps, gives the same bytes."""
    atlas, pts = atlas_plan
    spec = _specimen()
    amps, freqs = WoodParams("perturbed").terms()
    plan = TexelPlan(atlas.uv, atlas.faces, pts, 256, 32, 4)
    from bake.texture import pbr

    tg = pbr.vertex_tangents(atlas.vertices, atlas.faces, atlas.normals, atlas.uv)
    frames = pbr.frame_table(pts, atlas.vertices, atlas.faces, atlas.normals, tg)
    fin = pbr.FINISHES["varnished"]
    runs = []
    for serial in (1 << 40, 0):
        monkeypatch.setattr(baker, "SERIAL_SAMPLES", serial)
        rgb, mask, count = baker.bake_texture(plan, 4, spec, 128.0, 2, amps, freqs)
        _, _, _, maps = baker.bake_pbr(plan, 4, spec, 128.0, 2, amps, freqs, frames=frames, finish=fin)
        runs.append((rgb, mask, count, maps))
    (a, b) = runs
    assert a[2] == b[2] and np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    for k in ("mr", "normal", "anisotropy"):
        assert np.array_equal(a[3][k], b[3][k])
