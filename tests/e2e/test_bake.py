"""The main job against the mathematics: identity, equations, export round trips.

Seam and multi-part continuity are in test_continuity.py, per-texel linear-light averaging and the
contract on a specimen with detail everywhere in test_contract_rich.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from contract import solid, srgb_encode, to_texture_space
from helpers import (load_baked, mesh_bounds, psnr, quad_obj, shared_path, specimen_linear, surface_samples,
                     texture_lookup, torus)

from bake.pipeline import bake_file

from bake.options import BakeOptions
from bake.wood.model import PAPER_PERTURB


def test_identity_quad_reproduces_specimen(tmp_path, smooth_specimen):
    """A quad on the specimen plane (y = 0, axis z, blend, no perturbation) shows the specimen."""
    spec = specimen_linear(smooth_specimen)
    hs, ws = spec.shape[:2]
    quad = quad_obj(tmp_path / "quad.obj", 2.0, 2.0 * hs / ws)
    out = tmp_path / "quad.glb"
    summary = bake_file(quad, out, BakeOptions(specimen=str(smooth_specimen), specimen_width=2.0, axis="z",
                                               mode="blend", resolution=512, samples=4, uv="auto"))
    assert summary["atlas"]["method"] == "kept"
    mesh, texture = load_baked(out)
    pts, uv, _ = surface_samples(mesh, 20000, seed=1)
    got = texture_lookup(texture, uv)
    # specimen coordinates of the quad points: u = ws/2 + x s, v = hs/2 + z s
    s = ws / 2.0
    from contract import tex
    want = tex(spec, ws / 2 + pts[:, 0] * s, hs / 2 + pts[:, 2] * s)
    value = psnr(srgb_encode(got), srgb_encode(want))
    print(f"identity quad: {value:.1f} dB")
    assert value >= 55.0, value     # measured 58.6 dB (2026-12-15)


def _sphere(path):
    trimesh.creation.icosphere(3, radius=1.0).export(path)
    return path


def _torus(path):
    torus().export(path)
    return path


def _real(path):
    src = shared_path("meshes", "spot.obj")
    return src


PLACEMENTS = [dict(), dict(offset=(0.3, -0.2), tilt=17.0, spin=-35.0)]


@pytest.mark.parametrize("make", [_sphere, _torus, _real], ids=["sphere", "torus", "spot"])
@pytest.mark.parametrize("mode", ["revolve", "blend", "perturbed"])
@pytest.mark.parametrize("placement", PLACEMENTS, ids=["plain", "placed"])
def test_lookups_match_contract(tmp_path, smooth_specimen, make, mode, placement):
    """Texture lookups at random surface points equal the contract evaluated at those points."""
    mesh_path = make(tmp_path / "m.obj")
    out = tmp_path / "m.glb"
    width = 6.0
    opts = BakeOptions(specimen=str(smooth_specimen), specimen_width=width, mode=mode, resolution=256, samples=4,
                       uv="unwrap", padding=4, **placement)
    summary = bake_file(mesh_path, out, opts)
    mesh, texture = load_baked(out)
    bounds = mesh_bounds(mesh_path)
    spec = specimen_linear(smooth_specimen)
    axis = summary["placement"]["axis"]
    assert axis == "xyz"[int(np.argmax(bounds[1] - bounds[0]))]
    pts, uv, _ = surface_samples(mesh, 20000, seed=2)
    tpts = to_texture_space(pts, bounds, axis, spec.shape[1] / width, **placement)
    want = solid(tpts, spec, mode, PAPER_PERTURB)
    got = texture_lookup(texture, uv)
    value = psnr(srgb_encode(got), srgb_encode(want))
    print(f"contract {make.__name__[1:]} {mode} {'placed' if placement else 'plain'}: {value:.1f} dB")
    # Correct bakes measured 58.6-61.2 dB (2026-12-15, all 18 cases; the 8-bit texture caps it near 60);
    # the former 38 dB bar passed a u1/u2 swap (38.0) and a dropped perturbation (42-51).
    assert value >= 55.0, value


def test_glb_and_obj_agree(tmp_path):
    """GLB and OBJ of one bake reload with the same UVs at the same positions and the same image."""
    m = trimesh.creation.icosphere(2)
    path = tmp_path / "s.obj"
    m.export(path)
    opts = BakeOptions(resolution=128, samples=1, padding=2)
    bake_file(path, tmp_path / "s.glb", opts)
    summary = bake_file(path, tmp_path / "s2.obj", opts)
    assert sorted(Path(p).name for p in summary["outputs"]) == ["s2.mtl", "s2.obj", "s2.png", "s2_normal.png",
                                                                 "s2_roughness.png"]   # the PBR maps (bake.pbr)
    g, gtex = load_baked(tmp_path / "s.glb")
    o, otex = load_baked(tmp_path / "s2.obj")
    assert np.array_equal(gtex, otex)
    assert len(g.faces) == len(o.faces)
    # same surface point -> same UV: every GLB corner (position, uv) has an OBJ twin within 1e-5
    from scipy.spatial import cKDTree
    gk = np.hstack([g.vertices[g.faces.ravel()], g.visual.uv[g.faces.ravel()]])
    ok = np.hstack([o.vertices[o.faces.ravel()], o.visual.uv[o.faces.ravel()]])
    dist, _ = cKDTree(ok).query(gk)
    assert dist.max() < 1e-5
    dist, _ = cKDTree(gk).query(ok)
    assert dist.max() < 1e-5
