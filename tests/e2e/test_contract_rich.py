"""End-to-end contract tests that a wrong mapping cannot pass.

The specimen (the `rich_specimen` fixture) has detail over its whole width and height, halves that
differ and an off-centre centre line; the mesh fills the specimen cylinder, so every part of the
mapping (axis, eq. 6 placement, eq. 3 blend, eq. 4-5 perturbation, v, centre line) moves the
colours. The bake uses `--filter none` (the contract's point samples) and the bar sits 3 dB below
the worst correct bake (measured values beside CASES); which wrong variant of `tests/mutants/` each
test catches is in the README ("Tests that catch wrong wood").
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from contract import solid, srgb_decode, srgb_encode, to_texture_space
from helpers import ROOT, load_baked, psnr, shared_path, surface_samples, specimen_linear, texture_lookup

from bake.pipeline import bake_file

from bake.options import BakeOptions
from bake.wood.model import PAPER_PERTURB

STRONG = ((0.12, 3.0), (0.06, 7.0))   # a perturbation big enough to move rings by several px


def _torus(tmp_path):
    return ROOT / "examples" / "torus.obj"


def _spot(tmp_path):
    return shared_path("meshes", "spot.obj")


def _fit_width(vertices, bounds, axis, placement, spec_w, spec_h, centre_u, perturb=()):
    """--specimen-width at which the placed object, its radius grown by the perturbation's reach
    1 + sum |A| (eq. 5 reads r (1 + eta)), fills ~92 % of the specimen cylinder (no eq. 7)."""
    q = to_texture_space(vertices, bounds, axis, 1.0, **placement)
    radius = float(np.hypot(q[:, 0], q[:, 1]).max()) * (1.0 + sum(abs(a) for a, _ in perturb))
    half_h = float(np.abs(q[:, 2]).max())
    usable = min(centre_u, spec_w - centre_u)
    s = 0.92 * min(usable / radius, spec_h / 2 / half_h)
    return spec_w / s


# (id, mesh, mode, perturb, axis, placement, centre_u or None = the fixture's). PSNR (dB, 8-bit sRGB of the
# texture lookups vs the contract at 20 000 surface points) of the correct bake, measured 2026-12-15 with
# `pytest -s tests/e2e/test_contract_rich.py`: 60.1 (torus-revolve-z), 61.9, 61.1, 61.0, 62.1, 61.5 (spot-perturbed-
# placed), 61.6, 61.3, 61.0 (spot-strong-z-tilt); the 8-bit texture alone caps it near 59-62 dB.
CASES = [
    ("torus-revolve-z", _torus, "revolve", PAPER_PERTURB, "z", {}, None),
    ("torus-blend-x-placed", _torus, "blend", PAPER_PERTURB, "x", dict(offset=(0.15, -0.1), tilt=14.0, spin=-30.0), None),
    ("torus-perturbed-y-placed", _torus, "perturbed", PAPER_PERTURB, "y", dict(tilt=-9.0, spin=50.0), None),
    ("torus-perturbed-none", _torus, "perturbed", (), "auto", {}, None),
    ("torus-strong-z-offset", _torus, "perturbed", STRONG, "z", dict(offset=(0.2, 0.1), spin=20.0), 176.0),
    ("spot-perturbed-placed", _spot, "perturbed", PAPER_PERTURB, "auto", dict(offset=(0.05, -0.04), tilt=11.0, spin=-40.0), None),
    ("spot-blend-x", _spot, "blend", (), "x", {}, None),
    ("spot-perturbed-none-y", _spot, "perturbed", (), "y", dict(spin=75.0), None),
    ("spot-strong-z-tilt", _spot, "perturbed", STRONG, "z", dict(tilt=-13.0), 170.0),
]
BAR_DB = 57.0   # 3 dB under the worst correct case (60.1 dB)


def rich_bake(tmp_path, rich_specimen, make, mode, perturb, axis, placement, centre_u, resolution=512):
    """Bake `make`'s mesh with the rich specimen; return PSNR (dB) of lookups vs the contract."""
    spec_path, uc_default = rich_specimen
    uc = uc_default if centre_u is None else centre_u
    spec = specimen_linear(spec_path)
    hs, ws = spec.shape[:2]
    mesh_path = make(tmp_path)
    src = trimesh.load(str(mesh_path), process=False, force="mesh")
    bounds = np.array([src.vertices.min(0), src.vertices.max(0)])
    ax = "xyz"[int(np.argmax(bounds[1] - bounds[0]))] if axis == "auto" else axis
    width = _fit_width(src.vertices, bounds, ax, placement, ws, hs, uc, perturb if mode == "perturbed" else ())
    out = tmp_path / "m.glb"
    summary = bake_file(mesh_path, out, BakeOptions(
        specimen=str(spec_path), specimen_width=width, centre_u=uc, mode=mode, perturb=perturb, axis=axis,
        resolution=resolution, samples=4, padding=4, uv="unwrap", filter="none", **placement))
    assert summary["placement"]["axis"] == ax
    assert summary["specimen"]["enlarge"] == 1.0 and summary["specimen"]["centre_u"] == uc
    mesh, texture = load_baked(out)
    pts, uv, _ = surface_samples(mesh, 20000, seed=5)
    want = solid(to_texture_space(pts, bounds, ax, ws / width, **placement), spec, mode, perturb, centre_u=uc)
    return psnr(srgb_encode(texture_lookup(texture, uv)), srgb_encode(want))


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_rich_lookups_match_contract(tmp_path, rich_specimen, case):
    name, make, mode, perturb, axis, placement, centre_u = case
    value = rich_bake(tmp_path, rich_specimen, make, mode, perturb, axis, placement, centre_u)
    print(f"rich contract {name}: {value:.2f} dB")
    assert value >= BAR_DB, value


def test_texels_split_by_edges_are_srgb_of_their_linear_average(tmp_path):
    """Every texel of a quad over a black/white checker (edges cutting texels at 1/4, 1/2, 3/4 ...) is
    the sRGB encoding of the mean of its 4 x 4 sub-samples' linear colours (README: each sub-sample at
    its cell's centre, averaged in linear light), within 1 code: checked per texel, not on average."""
    j = np.arange(64)
    cols = (j // 3) % 2          # edges every 3 px: not aligned with the 4 px texels
    rows = (j // 5) % 2
    spec = (cols[None, :] ^ rows[:, None]).astype(float)
    sp = tmp_path / "checker.png"
    Image.fromarray((np.repeat(spec[..., None], 3, axis=2) * 255).astype(np.uint8)).save(sp)
    quad = tmp_path / "q.obj"
    quad.write_text("v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                    "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    out = tmp_path / "q.glb"
    res, n = 16, 4
    summary = bake_file(quad, out, BakeOptions(specimen=str(sp), specimen_width=2.0, centre_u=32.0, axis="z",
                                               mode="blend", resolution=res, samples=n * n, padding=0,
                                               filter="none", uv="auto"))
    assert summary["atlas"]["method"] == "kept"
    _, texture = load_baked(out)
    lin = srgb_decode(spec[::-1, :, None] * np.ones(3))
    k, i, b, a = np.meshgrid(np.arange(res), np.arange(res), np.arange(n), np.arange(n), indexing="ij")
    u_uv = (i + (a + 0.5) / n) / res
    v_uv = 1.0 - (k + (b + 0.5) / n) / res          # image row k counts from the top
    pts = np.column_stack([(-1 + 2 * u_uv).ravel(), np.zeros(u_uv.size), (-1 + 2 * v_uv).ravel()]) * 32.0
    sub = solid(pts, lin, "blend", centre_u=32.0).reshape(res, res, n * n, 3)
    want = np.round(srgb_encode(sub.mean(axis=2)) * 255)
    wrong = np.round(srgb_encode(sub).mean(axis=2) * 255)     # the sRGB average a wrong bake would store
    split = np.abs(want - wrong).max(axis=2) > 20
    assert split.sum() >= res * res // 3, split.sum()          # most texels straddle an edge
    diff = np.abs(texture.astype(float) - want)
    assert diff.max() <= 1, (diff.max(), np.argwhere(diff > 1)[:5])
