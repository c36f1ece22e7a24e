"""--texel-density: every asset of a folder gets the same pixels per metre whatever its size, measured
from the output GLB itself (UV area x texture size against the triangles' area in metres), and the
summary's `texel_density` says what was achieved."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from helpers import ROOT, woodbake_subprocess
from normals import Glb

RHO = 128.0   # px per metre: small textures for the test (the README's library example uses 512)


def _assets(folder):
    cup = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)           # a cup, 0.1 m
    chair = trimesh.load(ROOT / "examples" / "chair.obj", force="mesh")
    chair.apply_scale(1.0 / chair.extents.max())                                    # a chair, 1 m
    beam = trimesh.creation.box((20.0, 0.2, 0.3))                                   # a beam, 20 m
    out = {}
    for name, m in (("cup", cup), ("chair", chair), ("beam", beam)):
        out[name] = folder / f"{name}.glb"
        m.export(out[name])
    return out


def _density_of(glb_path) -> tuple[float, int]:
    """(area-weighted mean px per metre, texture size) read back from the GLB (metres by glTF)."""
    g = Glb(glb_path)
    size = g.image(g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"]).shape[0]
    num = den = 0.0
    for pos, _, _, uv, tri in g.primitives():
        a3 = 0.5 * np.linalg.norm(np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]]), axis=1)
        t = uv[tri]
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        ok = a3 > 0
        num += float(np.sum(a3[ok] * size * np.sqrt(a2[ok] / a3[ok])))
        den += float(a3[ok].sum())
    return num / den, size


def test_one_density_across_a_cup_a_chair_and_a_beam(tmp_path):
    assets = _assets(tmp_path)
    sizes = {}
    for name, path in assets.items():
        out = tmp_path / f"{name}_wood.glb"
        r = woodbake_subprocess(path, "-o", out, "--texel-density", RHO, "--samples", "1", "--json", "-q")
        assert r.returncode == 0, r.stderr
        s = json.loads(r.stdout)
        mean, sizes[name] = _density_of(out)
        assert abs(mean / RHO - 1) <= 0.10, (name, mean)
        assert abs(s["texel_density"]["mean"] / RHO - 1) <= 0.10 and s["texel_density"]["per"] == "m", s["texel_density"]
        assert s["texel_density"]["target"] == RHO
        assert sizes[name] & (sizes[name] - 1) == 0                  # a power of two
    assert sizes["cup"] < sizes["chair"] < sizes["beam"]


def test_over_the_cap_without_pages_is_a_note_and_units_are_needed(tmp_path):
    """Past the cap the fast charts get several atlases (tests/atlas/test_pages.py); xatlas's charts
    cannot: one atlas at the cap, a lower density and a note that says so and why."""
    beam = _assets(tmp_path)["beam"]
    r = woodbake_subprocess(beam, "-o", tmp_path / "b.glb", "--texel-density", RHO, "--max-resolution", "256",
                            "--charts", "xatlas", "--samples", "1", "--json", "-q")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["texture"]["width"] == 256 and s["texture"]["pages"] == 1 and s["texel_density"]["mean"] < 0.9 * RHO
    assert any("--max-resolution" in n and "--charts fast" in n for n in s["notes"]), s["notes"]
    obj = tmp_path / "cup.obj"
    trimesh.creation.cylinder(radius=0.04, height=0.1).export(obj)
    r = woodbake_subprocess(obj, "-o", tmp_path / "c.glb", "--texel-density", RHO)
    assert r.returncode == 2 and "--units" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = woodbake_subprocess(obj, "-o", tmp_path / "c.glb", "--texel-density", "-5")
    assert r.returncode == 2 and "positive" in r.stderr, r.stderr
