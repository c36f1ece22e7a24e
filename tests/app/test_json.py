"""Every JSON woodbake writes is strict JSON (no NaN / Infinity tokens), on an asset that keeps its
UVs and on one that is unwrapped: the --json summary, the --report run report, the sidecar of
--skip-existing, `specimens list --json`, `specimens show`, `config show --json` and the user
catalogue of `specimens add`. Also: --perturb none with every mode, and the partial-UV message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import strict_json, woodbake_subprocess

from bake.files import dumps_json, finite_or_none

FAST = ["-r", "64", "--samples", "1", "--padding", "2"]




def _quad(x0: float, y0: float, u0: float, v0: float, size: float, usize: float):
    """A unit quad in the z = x/2 plane at (x0, y0) with UVs (u0, v0) + usize square."""
    v = np.array([[x0, y0, 0], [x0 + size, y0, 0], [x0 + size, y0 + size, 0], [x0, y0 + size, 0]], float)
    v[:, 2] = 0.3 * v[:, 0] + 0.1 * v[:, 1]
    uv = np.array([[u0, v0], [u0 + usize, v0], [u0 + usize, v0 + usize], [u0, v0 + usize]], float)
    return v, np.array([[0, 1, 2], [0, 2, 3]]), uv


def _uv_glb(path: Path) -> Path:
    """A two-chart glTF with good UVs of known area (2 x 0.4^2 = 0.32): kept by --uv auto."""
    va, fa, ua = _quad(0.0, 0.0, 0.05, 0.05, 1.0, 0.4)
    vb, fb, ub = _quad(1.5, 0.2, 0.55, 0.55, 1.0, 0.4)
    mesh = trimesh.Trimesh(np.vstack([va, vb]), np.vstack([fa, fb + 4]), process=False)
    img = Image.new("RGB", (4, 4), (128, 128, 128))
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.vstack([ua, ub]), image=img)
    mesh.export(path)
    return path


def _no_uv_obj(path: Path) -> Path:
    trimesh.creation.icosphere(subdivisions=1).export(path)
    return path


def test_finite_or_none_and_strict_writer():
    data = {"a": float("nan"), "b": [1.0, float("inf"), (2, -float("inf"))], "c": np.float32(0.5),
            "d": np.array([1.0, np.nan]), "e": True, "f": None, "g": "x", "h": np.int64(3)}
    clean = finite_or_none(data)
    assert clean == {"a": None, "b": [1.0, None, [2, None]], "c": 0.5, "d": [1.0, None], "e": True, "f": None,
                     "g": "x", "h": 3}
    assert strict_json(dumps_json(clean)) == clean
    with pytest.raises(ValueError):
        dumps_json({"x": float("nan")})


@pytest.mark.parametrize("kind", ["kept", "unwrapped"])
def test_bake_json_outputs_are_strict(tmp_path, kind):
    mesh = _uv_glb(tmp_path / "asset.glb") if kind == "kept" else _no_uv_obj(tmp_path / "asset.obj")
    out = tmp_path / "out.glb"
    report = tmp_path / "report.json"
    proc = woodbake_subprocess(mesh, "-o", out, *FAST, "--json", "--report", report, "--skip-existing")
    assert proc.returncode == 0, proc.stderr
    summary = strict_json(proc.stdout)
    atlas = summary["atlas"]
    if kind == "kept":
        assert atlas["method"] == "kept" and atlas["uv"] == "kept the mesh's own UVs"
        assert atlas["utilization"] == pytest.approx(0.32, abs=1e-6)   # the UV area, not NaN
        assert atlas["charts"] == 2
        assert atlas["gap_px"] is None   # no two charts within a texel (measured only that far): null
    else:
        assert atlas["method"] == "xatlas" and atlas["uv"] == "unwrapped: the mesh has no UVs"
        assert 0 < atlas["utilization"] <= 1
    rep = strict_json(report.read_text())
    assert rep["totals"]["baked"] == 1 and rep["assets"][0]["summary"]["atlas"] == atlas
    side = out.parent / f".{out.name}.woodbake.json"
    assert strict_json(side.read_text())["summary"]["atlas"] == atlas
    # a re-run is skipped and reports the stored summary: still strict
    again = woodbake_subprocess(mesh, "-o", out, *FAST, "--json", "--skip-existing")
    assert again.returncode == 0, again.stderr
    assert strict_json(again.stdout)["atlas"] == atlas


def test_single_chart_gap_is_null(tmp_path):
    """One kept chart has no gap to another: null, not Infinity."""
    from bake import BakeOptions
    from bake.mesh.load import load
    from bake.atlas.uvcheck import uv_decision
    from bake.atlas.unwrap import keep_uvs

    v, f, uv = _quad(0, 0, 0.1, 0.1, 1.0, 0.8)
    mesh_t = trimesh.Trimesh(v, f, process=False)
    mesh_t.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (2, 2)))
    mesh_t.export(tmp_path / "q.glb")
    mesh = load(tmp_path / "q.glb")
    keep, note, kept = uv_decision(mesh, "auto", 64)
    assert keep and kept["charts"] == 1 and kept["gap_px"] == math.inf
    atlas = keep_uvs(mesh, **kept)
    assert atlas.utilization == pytest.approx(0.64)
    assert finite_or_none({"gap_px": atlas.gap_px}) == {"gap_px": None}


def test_batch_report_on_stdout_is_strict(tmp_path):
    a = _uv_glb(tmp_path / "a.glb")
    b = _no_uv_obj(tmp_path / "b.obj")
    proc = woodbake_subprocess(a, b, "-o", tmp_path / "out", *FAST, "--json", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    rep = strict_json(proc.stdout)
    assert [r["summary"]["atlas"]["method"] for r in rep["assets"]] == ["kept", "xatlas"]


def test_listing_and_config_json_are_strict(tmp_path):
    env = {"WOODBAKE_SPECIMENS": str(tmp_path / "lib")}
    listing = woodbake_subprocess("specimens", "list", "--json", cwd=tmp_path, env=env)
    assert listing.returncode == 0, listing.stderr
    rows = strict_json(listing.stdout)
    assert [r["name"] for r in rows] == ["pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"]
    show = woodbake_subprocess("specimens", "show", "oak_twisted", cwd=tmp_path, env=env)
    assert strict_json(show.stdout)["name"] == "oak_twisted"
    cfg = woodbake_subprocess("config", "show", "--json", cwd=tmp_path, env=env)
    assert cfg.returncode == 0, cfg.stderr
    assert strict_json(cfg.stdout)["settings"]["resolution"] == 2048
    # a user catalogue holding NaN (hand-edited) is listed and rewritten strictly
    photo = tmp_path / "photo.png"
    Image.new("RGB", (64, 128), (150, 100, 60)).save(photo)
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "catalog.json").write_text('[{"name": "old", "file": "old.png", "kind": "radial", "centre_u": NaN,'
                                      ' "width_m": null}]')
    listing = woodbake_subprocess("specimens", "list", "--json", cwd=tmp_path, env=env)
    assert strict_json(listing.stdout)[-1] == {**strict_json(listing.stdout)[-1], "name": "old", "centre_u": None}
    add = woodbake_subprocess("specimens", "add", photo, "--name", "mine", "--centre-u", "32", cwd=tmp_path, env=env)
    assert add.returncode == 0, add.stderr
    entries = strict_json((lib / "catalog.json").read_text())
    assert [e["name"] for e in entries] == ["old", "mine"] and entries[0]["centre_u"] is None


@pytest.mark.parametrize("mode", ["revolve", "blend", "perturbed"])
def test_perturb_none_with_every_mode(tmp_path, mode):
    mesh = _no_uv_obj(tmp_path / "m.obj")
    proc = woodbake_subprocess(mesh, "-o", tmp_path / "m.glb", *FAST, "--mode", mode, "--perturb", "none", "--json")
    assert proc.returncode == 0, proc.stderr
    placement = strict_json(proc.stdout)["placement"]
    assert placement["mode"] == mode and placement["perturb"] == []


@pytest.mark.parametrize("args", [["--mode", "revolve", "--perturb", "0.1:3"], ["--mode", "blend", "--perturb", "paper"]])
def test_ignored_perturbation_is_a_usage_error(tmp_path, args):
    mesh = _no_uv_obj(tmp_path / "m.obj")
    proc = woodbake_subprocess(mesh, "-o", tmp_path / "m.glb", *FAST, *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("woodbake: error: --perturb ") and "would be ignored" in lines[0]
    assert not (tmp_path / "m.glb").exists()


def test_ignored_perturbation_from_a_config_is_a_usage_error(tmp_path):
    mesh = _no_uv_obj(tmp_path / "m.obj")
    (tmp_path / "pyproject.toml").write_text('[tool.woodbake]\nperturb = "0.05:4"\n')
    proc = woodbake_subprocess(mesh, "-o", tmp_path / "m.glb", *FAST, "--mode", "revolve", cwd=tmp_path)
    assert proc.returncode == 2 and "would be ignored" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def _partial_uv_glb(path: Path) -> Path:
    """Four parts; parts 'b' and 'd' have no UVs."""
    scene = trimesh.Scene()
    for i, name in enumerate("abcd"):
        part = trimesh.creation.box(extents=(1, 1, 1))
        part.apply_translation((2.0 * i, 0, 0))
        if name in "ac":
            uv = np.random.default_rng(i).random((len(part.vertices), 2))
            part.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (2, 2)))
        scene.add_geometry(part, node_name=name, geom_name=f"g{name}")
    scene.export(path)
    return path


def test_partial_uvs_say_which_parts_lack_them(tmp_path):
    from bake.mesh.load import load

    glb = _partial_uv_glb(tmp_path / "parts.glb")
    mesh = load(glb)
    assert mesh.uv is None and sorted(mesh.parts_without_uv) == ["b", "d"]
    from bake import BakeOptions
    from bake.atlas.uvcheck import uv_decision
    keep, note, _ = uv_decision(mesh, "auto", 2048, mesh.parts_without_uv, len(mesh.parts))
    assert not keep and note == "unwrapped: 2 of its 4 parts have no UVs (b, d)"
    proc = woodbake_subprocess(glb, "-o", tmp_path / "o.glb", *FAST, "--uv", "keep")
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("woodbake: error: mesh parts cannot keep its UVs: 2 of its 4 parts have no "
                                   "UVs (b, d); use --uv auto or --uv unwrap")
