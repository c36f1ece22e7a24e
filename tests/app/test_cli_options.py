"""Every option of the README's options table and every field of its `--json` summary, through the CLI.

Each option has an effect check: the texture or the summary changes the way the README says it does,
judged against the mapping contract (tests/contract.py), the specimen itself, or arithmetic done here.
Each summary field has a type check on strictly parsed JSON (NaN / Infinity rejected). Two meta-tests
parse the README and fail when an option or a summary field it lists has no test here.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from PIL import Image

from contract import solid, srgb_encode, to_texture_space
from helpers import (ROOT, load_baked, mesh_bounds, psnr, quad_obj, specimen_linear, strict_json, surface_samples,
                     texture_lookup, write_png)

from bake.app.cli import cli
from bake.wood.model import PAPER_PERTURB

README = ROOT / "README.md"
SPEC_W, SPEC_H = 256, 512          # conftest.smooth_specimen
FAST = ["-r", "128", "--samples", "4", "--padding", "4"]
TINY = ["-r", "32", "--samples", "1", "--padding", "2"]


# ----------------------------------------------------------------------------- helpers

def woodbake(*args, cwd=None):
    """The CLI in this process (click's runner, stdout and stderr apart). The options here are checked
    against the contract's one placement of the whole asset: `--grain whole` unless a test says otherwise
    (tests/e2e/test_grain.py and test_contract_boards.py check the boards)."""
    if not any(str(a) in ("--grain", "--per-part") for a in args):
        args = (*args, "--grain", "whole")
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        res = CliRunner().invoke(cli, ["bake", *map(str, args)], catch_exceptions=False)
    finally:
        os.chdir(old)
    return res


def bake_json(*args, cwd=None) -> dict:
    res = woodbake(*args, "--json", cwd=cwd)
    assert res.exit_code == 0, (res.exit_code, res.stderr, res.stdout)
    return strict_json(res.stdout)


def subprocess_cli(*args, cwd=None):
    env = {k: v for k, v in os.environ.items() if k != "WOODBAKE_DEBUG"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "bake.app.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)


def contract_psnr(baked, bounds, spec_png, axis, s, mode="perturbed", perturb=PAPER_PERTURB, centre_u=None,
                  n=8000, seed=3, points_filter=None, **placement) -> float:
    """PSNR (sRGB) of texture lookups at random surface points of the baked asset against the contract."""
    mesh, texture = load_baked(baked)
    pts, uv, _ = surface_samples(mesh, n, seed=seed)
    if points_filter is not None:
        keep = points_filter(pts)
        pts, uv = pts[keep], uv[keep]
    spec = specimen_linear(spec_png)
    tp = to_texture_space(pts, np.asarray(bounds, float), axis, s, **placement)
    want = solid(tp, spec, mode, perturb if mode == "perturbed" else (), centre_u=centre_u)
    got = texture_lookup(texture, uv)
    return psnr(srgb_encode(got), srgb_encode(want))


def texture_of(path) -> np.ndarray:
    return load_baked(path)[1].astype(int)


@pytest.fixture(scope="module")
def bar(tmp_path_factory) -> Path:
    """A bar longest along x (1.2 x 0.5 x 0.3): --axis auto picks x."""
    p = tmp_path_factory.mktemp("bar") / "bar.obj"
    trimesh.creation.box(extents=(1.2, 0.5, 0.3)).export(p)
    return p


@pytest.fixture(scope="module")
def box() -> Path:
    return ROOT / "examples" / "box.obj"


def _two_parts_obj(path) -> Path:
    """Two separate boxes as two OBJ objects with their own materials (trimesh, hence woodbake, splits
    an OBJ into parts by material; `o` lines alone merge): partA at x in [-2, -1], partB at x in [1, 2.5]."""
    a = trimesh.creation.box(extents=(1.0, 0.4, 0.3))
    a.apply_translation((-1.5, 0.2, 0.0))
    b = trimesh.creation.box(extents=(1.5, 0.3, 0.4))
    b.apply_translation((1.75, -0.3, 0.1))
    path.with_suffix(".mtl").write_text("newmtl partA\nKd 0.8 0.8 0.8\nnewmtl partB\nKd 0.8 0.8 0.8\n")
    lines, base = [f"mtllib {path.with_suffix('.mtl').name}"], 1
    for name, m in (("partA", a), ("partB", b)):
        lines += [f"o {name}", f"usemtl {name}"]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in m.vertices]
        lines += [f"f {i + base} {j + base} {k + base}" for i, j, k in m.faces]
        base += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


# ----------------------------------------------------------------------------- placement and scale

def test_axis_y_puts_the_trunk_along_y(tmp_path, bar, smooth_specimen):
    """--axis y: the contract with the trunk along y matches, the one along x (auto's choice) does not."""
    out = tmp_path / "y.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--axis", "y", "--mode", "blend",
                  *FAST)
    assert s["placement"]["axis"] == "y"
    b = mesh_bounds(bar)
    good = contract_psnr(out, b, smooth_specimen, "y", SPEC_W / 2.0, mode="blend")
    wrong = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, mode="blend")
    assert good >= 36.0 and wrong <= good - 10, (good, wrong)


@pytest.mark.parametrize("axis", ["x", "z", "auto"])
def test_axis_choices(tmp_path, bar, axis):
    s = bake_json(bar, "-o", tmp_path / "a.glb", "--axis", axis, *TINY)
    assert s["placement"]["axis"] == ("x" if axis == "auto" else axis)   # auto: the longest extent


# metres per unit, written out here (not bake.pipeline.UNITS_M)
METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


@pytest.mark.parametrize("units", sorted(METRES))
def test_units_set_the_physical_scale(tmp_path, box, units):
    """--units with a specimen of known physical width (pine_straight: 1024 px over 0.6 m):
    px_per_unit = 1024 / (0.6 m / metres per unit); cm vs m is exactly 100x."""
    s = bake_json(box, "-o", tmp_path / "u.glb", "-s", "pine_straight", "--units", units, *TINY)
    width_m = s["specimen"]["width_m"]
    assert width_m == pytest.approx(0.6) and s["specimen"]["width_px"] == 1024
    assert s["specimen"]["px_per_unit"] == pytest.approx(1024 / (width_m / METRES[units]), rel=1e-9)
    assert s["specimen"]["scale_source"] != "auto-fit"


# eq. 5 reads tex at r (1 + eta): with the paper's terms the fit keeps r (1 + sum |A|) = 1.07 r inside
REACH = 1.0 + sum(abs(a) for a, _ in PAPER_PERTURB)


def test_units_cm_is_a_hundredth_of_m_and_none_auto_fits(tmp_path, box):
    ppu = {u: bake_json(box, "-o", tmp_path / f"{u}.glb", "-s", "pine_straight", "--units", u, *TINY)["specimen"]
           for u in ("m", "cm", "none", "auto")}
    assert ppu["m"]["px_per_unit"] == pytest.approx(100 * ppu["cm"]["px_per_unit"], rel=1e-9)
    # OBJ carries no units: auto and none auto-fit the object into the specimen cylinder
    assert ppu["none"]["scale_source"] == ppu["auto"]["scale_source"] == "auto-fit"
    assert ppu["none"]["px_per_unit"] == pytest.approx(ppu["auto"]["px_per_unit"])
    r_cyl = math.hypot(0.06, 0.09) * REACH         # box.obj about x (its longest extent), grown by eq. 5's reach
    assert ppu["auto"]["px_per_unit"] == pytest.approx(min(512 / r_cyl, 1024 / 0.15), rel=1e-6)


def test_units_auto_is_metres_for_gltf(tmp_path, box):
    glb = tmp_path / "box_in.glb"
    trimesh.load(str(box), force="mesh").export(glb)
    s = bake_json(glb, "-o", tmp_path / "g.glb", "-s", "pine_straight", *TINY)
    assert s["specimen"]["px_per_unit"] == pytest.approx(1024 / 0.6, rel=1e-9)


@pytest.mark.parametrize("width", [1.5, 3.0])
def test_specimen_width_sets_the_scale(tmp_path, bar, smooth_specimen, width):
    """--specimen-width W: s = w_s / W in the summary, and the texture is the contract at that s."""
    out = tmp_path / "w.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", width, "--mode", "blend", *FAST)
    assert s["specimen"]["px_per_unit"] == pytest.approx(SPEC_W / width)
    assert s["specimen"]["scale_source"] != "auto-fit" and s["specimen"]["enlarge"] == 1.0
    b = mesh_bounds(bar)
    good = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / width, mode="blend")
    wrong = contract_psnr(out, b, smooth_specimen, "x", 1.4 * SPEC_W / width, mode="blend")
    assert good >= 36.0 and wrong <= good - 8, (good, wrong)


def test_centre_u_moves_the_lookup(tmp_path, bar, smooth_specimen):
    """--centre-u U: the summary reports U, and the texture revolves about u = U, not w_s / 2."""
    out = tmp_path / "c.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--centre-u", 96,
                  "--mode", "blend", *FAST)
    assert s["specimen"]["centre_u"] == 96.0 and s["specimen"]["centre_detected"] is False
    b = mesh_bounds(bar)
    good = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, mode="blend", centre_u=96.0)
    wrong = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, mode="blend", centre_u=128.0)
    assert good >= 36.0 and wrong <= good - 8, (good, wrong)


def test_offset_tilt_spin(tmp_path, bar, smooth_specimen):
    """--offset/--tilt/--spin (eq. 6) reach the summary and the texture."""
    out = tmp_path / "p.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 3.0, "--offset", "0.2,-0.1",
                  "--tilt", 15, "--spin", -30, "--mode", "blend", *FAST)
    pl = s["placement"]
    assert pl["offset"] == [0.2, -0.1] and pl["tilt"] == 15.0 and pl["spin"] == -30.0
    b = mesh_bounds(bar)
    place = dict(offset=(0.2, -0.1), tilt=15.0, spin=-30.0)
    good = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 3.0, mode="blend", **place)
    plain = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 3.0, mode="blend")
    assert good >= 36.0 and plain <= good - 8, (good, plain)


@pytest.mark.parametrize("mode", ["revolve", "blend", "perturbed"])
def test_mode(tmp_path, bar, smooth_specimen, mode):
    """--mode: each mode is its own equation; the asymmetric specimen tells revolve from blend."""
    out = tmp_path / f"{mode}.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--mode", mode, *FAST)
    assert s["placement"]["mode"] == mode
    b = mesh_bounds(bar)
    got = {m: contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, mode=m) for m in ("revolve", "blend")}
    if mode == "perturbed":
        got[mode] = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, mode=mode)
    other = "blend" if mode == "revolve" else "revolve"
    assert got[mode] >= 36.0 and got[other] <= got[mode] - 6, got


def test_perturb_terms(tmp_path, bar, smooth_specimen):
    """--perturb A:α,...: the summary holds the terms and the rings follow them, not the paper's."""
    out = tmp_path / "t.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--perturb", "0.3:3,0.1:7", *FAST)
    assert s["placement"]["perturb"] == [[0.3, 3.0], [0.1, 7.0]]
    b = mesh_bounds(bar)
    good = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, perturb=((0.3, 3.0), (0.1, 7.0)))
    paper = contract_psnr(out, b, smooth_specimen, "x", SPEC_W / 2.0, perturb=PAPER_PERTURB)
    assert good >= 36.0 and paper <= good - 6, (good, paper)


def test_perturb_none_is_the_blend(tmp_path, bar, smooth_specimen):
    out = tmp_path / "n.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--perturb", "none", *FAST)
    assert s["placement"]["perturb"] == []
    assert contract_psnr(out, mesh_bounds(bar), smooth_specimen, "x", SPEC_W / 2.0, mode="blend") >= 36.0


# ----------------------------------------------------------------------------- texture, sampling, atlas

@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".obj"])
def test_output_suffix_picks_the_format(tmp_path, box, suffix):
    out = tmp_path / f"o{suffix}"
    s = bake_json(box, "-o", out, *TINY)
    assert str(out) in s["outputs"] and all(Path(p).is_file() for p in s["outputs"])
    if suffix == ".glb":
        assert out.read_bytes()[:4] == b"glTF"
    elif suffix == ".gltf":
        assert strict_json(out.read_text())["asset"]["version"] == "2.0"
    else:
        assert (tmp_path / "o.mtl").is_file() and (tmp_path / "o.png").is_file()
        assert "mtllib o.mtl" in out.read_text()
    assert texture_of(out).shape == (32, 32, 3)


def test_specimen_by_name_and_by_path(tmp_path, box, smooth_specimen):
    a = bake_json(box, "-o", tmp_path / "a.glb", "-s", "oak_twisted", *TINY)
    assert a["specimen"]["name"] == "oak_twisted" and Path(a["specimen"]["path"]).name == "oak_twisted.png"
    b = bake_json(box, "-o", tmp_path / "b.glb", "-s", smooth_specimen, *TINY)
    assert Path(b["specimen"]["path"]) == Path(smooth_specimen)
    assert (b["specimen"]["width_px"], b["specimen"]["height_px"]) == (SPEC_W, SPEC_H)
    c = bake_json(box, "-o", tmp_path / "c.glb", *TINY)
    assert c["specimen"]["name"] == "pine_straight"                     # the default
    assert not np.array_equal(texture_of(tmp_path / "a.glb"), texture_of(tmp_path / "c.glb"))


@pytest.mark.parametrize("res", [16, 48])
def test_resolution(tmp_path, box, res):
    out = tmp_path / "r.glb"
    s = bake_json(box, "-o", out, "-r", res, "--samples", "1", "--padding", "1")
    assert s["texture"]["width"] == s["texture"]["height"] == res
    assert texture_of(out).shape == (res, res, 3)


def test_samples(tmp_path, box):
    """--samples N: N sub-samples per evaluated texel (covered + gutter), and a different texture."""
    got = {}
    for n in (1, 4, 9):
        out = tmp_path / f"s{n}.glb"
        s = bake_json(box, "-o", out, "-r", 64, "--samples", n, "--padding", 2, "--filter", "none")
        assert s["samples_per_texel"] == n
        tex = s["texture"]
        assert s["samples_evaluated"] == n * (tex["covered_texels"] + tex["gutter_texels"]), s
        got[n] = texture_of(out)
    assert not np.array_equal(got[1], got[4]) and not np.array_equal(got[4], got[9])


def test_filter_through_the_cli(tmp_path, box):
    """--filter NAME reaches the summary; on fine rings at few texels `none` aliases where `box` averages."""
    tex = {}
    for f in ("none", "box", "sat", "aniso", "trilinear"):
        out = tmp_path / f"{f}.glb"
        s = bake_json(box, "-o", out, "-r", 32, "--samples", 1, "--padding", 2, "--filter", f, "-s", "ash_dense")
        assert s["filter"] == f
        tex[f] = texture_of(out)
    # averaging shrinks the texel-to-texel contrast of aliased rings
    spread = {f: float(np.std(t)) for f, t in tex.items()}
    assert spread["box"] < spread["none"] and spread["sat"] < spread["none"], spread


@pytest.mark.parametrize("padding", [0, 2, 6])
def test_padding(tmp_path, box, padding):
    """--padding P: the gutter (texels evaluated beyond the charts) is exactly the uncovered texels
    within P texels (Euclidean) of a covered one, none with P = 0; the summary counts it."""
    from scipy import ndimage

    from bake.mesh import load as mesh_mod
    from bake.pipeline import bake_mesh
    from bake.options import BakeOptions

    s = bake_json(box, "-o", tmp_path / "p.glb", "-r", 64, "--samples", 1, "--padding", padding)
    assert s["padding"] == padding
    gut = s["texture"]["gutter_texels"]
    res = bake_mesh(mesh_mod.load(box), BakeOptions(resolution=64, samples=1, padding=padding), ".obj")
    covered, gutter = res.mask == 1, res.mask == 2
    assert res.summary["texture"] == s["texture"]
    near = (ndimage.distance_transform_edt(~covered) <= padding) & ~covered
    assert np.array_equal(gutter, near), (gutter.sum(), near.sum())
    assert gut == int(gutter.sum()) and (gut == 0) == (padding == 0)
    if padding:
        assert s["atlas"]["gap_px"] >= 0.5 * padding


def test_padding_grows_the_gutter(tmp_path, box):
    g = [bake_json(box, "-o", tmp_path / f"p{p}.glb", "-r", 64, "--samples", 1, "--padding", p)["texture"]
         ["gutter_texels"] for p in (1, 3, 6)]
    assert g[0] < g[1] < g[2], g


def test_uv_keep_unwrap_auto(tmp_path, smooth_specimen):
    """--uv: auto and keep bake on the asset's own UVs (the exported UVs are the input's); unwrap
    replaces them; a mesh without UVs is unwrapped by auto."""
    quad = quad_obj(tmp_path / "quad.obj", uv=(0.05, 0.95))
    own = np.array([[0.05, 0.05], [0.95, 0.05], [0.95, 0.95], [0.05, 0.95]])
    for uv in ("auto", "keep", "unwrap"):
        out = tmp_path / f"{uv}.glb"
        res = woodbake(quad, "-o", out, "--uv", uv, "--json", *TINY)
        assert res.exit_code == 0, res.stderr
        s = json.loads(res.stdout)
        mesh, _ = load_baked(out)
        kept = {tuple(np.round(x, 4)) for x in mesh.visual.uv} == {tuple(x) for x in own}
        assert kept == (uv != "unwrap"), (uv, s["atlas"])
        assert s["atlas"]["method"] == ("xatlas" if uv == "unwrap" else "kept"), s["atlas"]
        assert isinstance(s["atlas"]["uv"], str) and s["atlas"]["uv"]
    s = bake_json(ROOT / "examples" / "box.obj", "-o", tmp_path / "b.glb", "--uv", "auto", *TINY)
    assert s["atlas"]["method"] == "xatlas" and "no UVs" in s["atlas"]["uv"]


def test_no_repair(tmp_path, box):
    """--no-repair: the summary says skipped; the default repair counts the duplicated face (dropped on
    load) and merges box.obj's duplicate vertices."""
    src = tmp_path / "dup.obj"
    text = box.read_text()
    last_face = [ln for ln in text.splitlines() if ln.startswith("f ")][-1]
    src.write_text(text + last_face + "\n")
    rep = bake_json(src, "-o", tmp_path / "r.glb", *TINY)
    raw = bake_json(src, "-o", tmp_path / "n.glb", "--no-repair", *TINY)
    assert raw["repair"] == {"skipped": True}
    assert rep["repair"]["duplicate_faces"] == 1 and rep["repair"]["duplicate_vertices"] > 0
    # an exact duplicate face is dropped on load whatever --no-repair says (bake.mesh.dedupe: before
    # anything quadratic), so both atlases have the same faces
    assert raw["atlas"]["faces"] == rep["atlas"]["faces"], (raw["atlas"], rep["atlas"])


def test_unwrap_timeout_reaches_the_options(tmp_path, box):
    s = bake_json(box, "-o", tmp_path / "t.glb", "--unwrap-timeout", 42.5, *TINY)
    assert s["options"]["unwrap_timeout"] == 42.5
    # a timeout too short to unwrap stops the bake: tests/e2e/test_bad_inputs.py::test_unwrap_timeout_is_a_clear_stop


# ----------------------------------------------------------------------------- multi-part assets

def test_per_part_places_each_part_on_its_own(tmp_path, smooth_specimen):
    """A two-object OBJ: by default one world-space placement (the contract with the whole bounds);
    --per-part: each part's texture is the contract with that part's own bounds."""
    src = _two_parts_obj(tmp_path / "two.obj")
    whole = mesh_bounds(src)
    m = trimesh.load(str(src), process=False, force="mesh")
    parts = {"partA": (m.vertices[:, 0] < 0), "partB": (m.vertices[:, 0] > 0)}
    pb = {k: np.array([m.vertices[sel].min(0), m.vertices[sel].max(0)]) for k, sel in parts.items()}
    args = ("-s", smooth_specimen, "--specimen-width", 4.0, "--mode", "blend", "--axis", "x", *FAST)
    world, per = tmp_path / "world.glb", tmp_path / "per.glb"
    sw = bake_json(src, "-o", world, *args)
    sp = bake_json(src, "-o", per, "--per-part", *args)
    assert sorted(sw["parts"]) == ["partA", "partB"]
    assert sorted(p["name"] for p in sp["parts"]) == ["partA", "partB"]
    for p in sp["parts"]:
        assert p["centre"] == pytest.approx(list((pb[p["name"]][0] + pb[p["name"]][1]) / 2)) and p["axis"] == "x"
    s = SPEC_W / 4.0
    side = {"partA": lambda q: q[:, 0] < 0, "partB": lambda q: q[:, 0] > 0}
    for name, keep in side.items():
        w_good = contract_psnr(world, whole, smooth_specimen, "x", s, mode="blend", points_filter=keep)
        p_good = contract_psnr(per, pb[name], smooth_specimen, "x", s, mode="blend", points_filter=keep)
        p_wrong = contract_psnr(per, whole, smooth_specimen, "x", s, mode="blend", points_filter=keep)
        assert w_good >= 36.0 and p_good >= 36.0 and p_wrong <= p_good - 6, (name, w_good, p_good, p_wrong)


@pytest.mark.xfail(strict=True, reason="finding: an OBJ's objects (o lines) sharing one material load as one "
                   "part (trimesh splits OBJ by material only), so --per-part cannot tell them apart")
def test_obj_objects_without_materials_are_parts(tmp_path):
    src = tmp_path / "objs.obj"
    text = _two_parts_obj(tmp_path / "two.obj").read_text()
    src.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith(("usemtl", "mtllib"))) + "\n")
    s = bake_json(src, "-o", tmp_path / "o.glb", "--per-part", *TINY)
    assert sorted(p["name"] if isinstance(p, dict) else p for p in s["parts"]) == ["partA", "partB"]


# ----------------------------------------------------------------------------- specimen preparation

def test_flatten_removes_the_lighting_from_the_bake(tmp_path, box):
    """--flatten: a plain grey specimen lit by a left-to-right ramp bakes flat with --flatten."""
    ramp = np.linspace(0.3, 1.0, 256)[None, :, None] * np.full((256, 256, 3), 0.6)
    spec = write_png(tmp_path / "lit.png", ramp)
    plain = tmp_path / "plain.glb"
    flat = tmp_path / "flat.glb"
    a = bake_json(box, "-o", plain, "-s", spec, "--centre-u", 128, "--mode", "blend", *TINY)
    b = bake_json(box, "-o", flat, "-s", spec, "--centre-u", 128, "--mode", "blend", "--flatten", *TINY)
    assert a["specimen"]["flatten"] is False and b["specimen"]["flatten"] is True
    sa, sb = np.std(texture_of(plain)), np.std(texture_of(flat))
    assert sb < 0.5 * sa, (sa, sb)


def test_specimen_kind_disc_and_pith(tmp_path, box):
    """--specimen-kind disc --pith X,Y: the disc is used as such, with the given pith."""
    import importlib.util
    import sys

    mod = sys.modules.get("test_disc")          # tests/specimen/test_disc.py, collected or not
    if mod is None:
        spec_ = importlib.util.spec_from_file_location("test_disc", Path(__file__).parents[1] / "specimen" / "test_disc.py")
        mod = importlib.util.module_from_spec(spec_)
        spec_.loader.exec_module(mod)
    synthetic_disc = mod.synthetic_disc

    spec = write_png(tmp_path / "disc.png", synthetic_disc(pith=(171.0, 150.0)))
    s = bake_json(box, "-o", tmp_path / "d.glb", "-s", spec, "--specimen-kind", "disc", "--pith", "171,150", *TINY)
    assert s["specimen"]["kind"] == "disc"
    assert s["specimen"]["pith"] == [171.0, 150.0] and s["specimen"]["pith_detected"] is False
    r = bake_json(box, "-o", tmp_path / "r.glb", "-s", spec, "--specimen-kind", "radial", *TINY)
    assert r["specimen"]["kind"] == "radial"


@pytest.mark.parametrize("method", ["bspline", "synthesize"])
def test_enlarge(tmp_path, bar, smooth_specimen, method):
    """eq. 7: at s = 640 px/unit the bar (radius about x: hypot(.25, .15) units, length 1.2)
    outgrows the 256 x 512 specimen: C = max(d / w_u, h_b / h_s), by the chosen method."""
    s = bake_json(bar, "-o", tmp_path / "e.glb", "-s", smooth_specimen, "--specimen-width", 0.4,
                  "--enlarge", method, *TINY)
    d = 2 * math.hypot(0.25, 0.15) * 640 * REACH   # the lookups reach r (1 + eta) <= r (1 + sum |A|)
    h_b = 1.2 * 640
    uc = s["specimen"]["centre_u"]                  # detected (the halves differ): w_u = 2 min(uc, w - uc)
    want = max(d / (2 * min(uc, 256 - uc)), h_b / 512)
    assert want > 1.4
    assert s["specimen"]["enlarge"] == pytest.approx(want, rel=1e-3)
    assert s["specimen"]["enlarge_method"] == method
    # px_per_unit counts the original image's pixels: bspline grows the rings by C, synthesize keeps them
    assert s["specimen"]["px_per_unit"] == pytest.approx(640.0 / want if method == "bspline" else 640.0, rel=1e-3)


# ----------------------------------------------------------------------------- outputs beside the texture

def test_preview(tmp_path, box):
    out, png = tmp_path / "p.glb", tmp_path / "look.png"
    s = bake_json(box, "-o", out, "--preview", png, *TINY)
    assert str(png) in s["outputs"]
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape[0] == img.shape[1] >= 64
    corner = img[0, 0]
    lit = np.abs(img - corner).sum(axis=-1) > 30          # the object differs from the background
    assert 0.02 < lit.mean() < 0.9, lit.mean()


def test_report_file(tmp_path, box):
    rep = tmp_path / "r.json"
    s = bake_json(box, "-o", tmp_path / "x.glb", "--report", rep, *TINY)
    r = strict_json(rep.read_text())
    assert {"options", "options_hash", "jobs", "threads_per_job", "assets", "totals"} <= set(r)
    (a,) = r["assets"]
    assert a["status"] == "baked" and a["error"] is None and a["exit_code"] == 0
    assert a["outputs"] == s["outputs"] and a["summary"]["texture"] == s["texture"]
    assert r["totals"]["assets"] == r["totals"]["baked"] == 1 and r["totals"]["ok"] is True


def _tetras(folder: Path, names=("chair", "table")) -> Path:
    folder.mkdir(exist_ok=True)
    for n in names:
        (folder / f"{n}.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    return folder


def test_jobs(tmp_path):
    """--jobs N: N workers of max(1, cores // N) threads (the report says so); same bytes as --jobs 1."""
    src = _tetras(tmp_path / "src")
    got = {}
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}"
        r = bake_json(src, "-o", out, "--jobs", jobs, *TINY)
        assert r["jobs"] == jobs and r["threads_per_job"] == max(1, (os.cpu_count() or 1) // jobs)
        assert r["totals"]["baked"] == 2
        got[jobs] = {p.name: p.read_bytes() for p in out.glob("*.glb")}
    assert got[1] == got[2] and len(got[1]) == 2


def test_format_for_a_folder(tmp_path):
    src = _tetras(tmp_path / "src", ("one",))
    r = bake_json(src, "-o", tmp_path / "out", "--format", "obj", *TINY)
    assert r["assets"][0]["outputs"][0].endswith("one_wood.obj")
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"one_wood.obj", "one_wood.mtl", "one_wood.png"}


def test_skip_existing_through_the_cli(tmp_path):
    """--skip-existing: the second run skips (and says so), the output untouched; a touched input re-bakes."""
    src = _tetras(tmp_path / "src", ("part",)) / "part.obj"
    out = tmp_path / "part_wood.glb"
    r1 = woodbake(src, "-o", out, "--skip-existing", *TINY)
    assert r1.exit_code == 0 and "wrote" in r1.stderr, r1.stderr
    first = (out.stat().st_mtime_ns, out.read_bytes())
    time.sleep(0.05)
    r2 = woodbake(src, "-o", out, "--skip-existing", *TINY)
    assert r2.exit_code == 0 and "skipped" in r2.stderr and "is up to date" in r2.stderr, r2.stderr
    assert (out.stat().st_mtime_ns, out.read_bytes()) == first
    s2 = bake_json(src, "-o", out, "--skip-existing", *TINY)
    assert s2["outputs"] == [str(out)]                       # a skip reports the stored summary
    future = time.time() + 5
    os.utime(src, (future, future))
    r3 = woodbake(src, "-o", out, "--skip-existing", *TINY)
    assert r3.exit_code == 0 and "wrote" in r3.stderr, r3.stderr
    assert out.stat().st_mtime_ns != first[0]
    r4 = woodbake(src, "-o", out, "--skip-existing", "--tilt", 5, *TINY)   # other options: re-bake
    assert "wrote" in r4.stderr and out.read_bytes() != first[1], r4.stderr


def test_config_and_preset(tmp_path, box):
    """--config FILE and --preset NAME set options; a flag on the command line wins."""
    cfg = tmp_path / "wb.toml"
    cfg.write_text('resolution = 32\nsamples = 1\npadding = 2\nmode = "revolve"\n\n'
                   '[presets.fine]\nsamples = 4\ntilt = 7.5\n')
    s = bake_json(box, "-o", tmp_path / "a.glb", "--config", cfg)
    assert s["texture"]["width"] == 32 and s["samples_per_texel"] == 1 and s["placement"]["mode"] == "revolve"
    s = bake_json(box, "-o", tmp_path / "b.glb", "--config", cfg, "--preset", "fine")
    assert s["samples_per_texel"] == 4 and s["placement"]["tilt"] == 7.5 and s["texture"]["width"] == 32
    s = bake_json(box, "-o", tmp_path / "c.glb", "--config", cfg, "--preset", "fine", "--samples", "9", "-r", "48")
    assert s["samples_per_texel"] == 9 and s["texture"]["width"] == 48


def test_random_placement_and_seed(tmp_path, bar):
    """--random-placement --seed: a drawn placement within the bounds, reproducible per seed, other seeds differ."""
    outs = {}
    for run, seed in (("a", 5), ("b", 5), ("c", 6)):
        out = tmp_path / f"{run}.glb"
        s = bake_json(bar, "-o", out, "--random-placement", "--seed", seed, "--max-tilt", 4, "--max-offset", 0.1,
                      *TINY)
        rnd = s["placement"]["random"]
        assert rnd["seed"] == seed and rnd["key"] == "bar.obj"
        assert abs(rnd["drawn"]["tilt"]) <= 4 and -180 <= rnd["drawn"]["spin"] < 180
        radius = math.hypot(0.25, 0.15)                     # the bar about x
        assert math.hypot(*s["placement"]["offset"]) <= 0.1 * radius + 1e-9
        assert s["placement"]["tilt"] == pytest.approx(rnd["drawn"]["tilt"])
        outs[run] = out.read_bytes()
    assert outs["a"] == outs["b"] != outs["c"]
    plain = bake_json(bar, "-o", tmp_path / "p.glb", "--seed", 5, *TINY)
    assert plain["placement"]["random"] is None and plain["placement"]["tilt"] == 0.0


# ----------------------------------------------------------------------------- messages and machine output

def test_quiet_and_json_in_a_real_process(tmp_path, box):
    """-q: nothing on stdout or stderr; default: one `wrote` line; --json: strict JSON on stdout, no stderr."""
    from bake.app.progress import COMPILE_NOTICE      # the one line a first run (cold kernel cache) may add

    def said(proc):
        return [ln for ln in proc.stderr.splitlines() if ln != COMPILE_NOTICE]

    loud = subprocess_cli(box, "-o", tmp_path / "l.glb", *TINY)
    assert loud.returncode == 0 and loud.stdout == ""
    assert len(said(loud)) == 1 and said(loud)[0].startswith("wrote "), loud.stderr
    quiet = subprocess_cli(box, "-o", tmp_path / "q.glb", "-q", *TINY)
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == "", quiet.stderr
    js = subprocess_cli(box, "-o", tmp_path / "j.glb", "--json", *TINY)
    assert js.returncode == 0 and said(js) == [], js.stderr
    summary = strict_json(js.stdout)
    check_summary_types(summary, 32, 1)
    bad = subprocess_cli(box, "-o", tmp_path / "e.glb", "-q", "-s", tmp_path / "none.png", *TINY)
    assert bad.returncode == 2 and bad.stderr.startswith("woodbake: error: ")   # errors still show with -q (a missing path: usage)


def test_strict_json_rejects_nan():
    with pytest.raises(ValueError, match="NaN"):
        strict_json('{"a": NaN}')
    with pytest.raises(ValueError, match="Infinity"):
        strict_json('{"a": -Infinity}')


# ----------------------------------------------------------------------------- summary field types

def _num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


TIMINGS = ("load_s", "specimen_s", "boards_s", "repair_s", "unwrap_s", "place_s", "enlarge_s", "raster_s", "bake_s",
           "pad_s", "encode_s", "export_s", "total_s")


def _unit(a) -> bool:
    return isinstance(a, list) and len(a) == 3 and all(map(_num, a)) and abs(math.hypot(*a) - 1) < 1e-9


# the fields of one entry of the cut list (`boards`): a board's box and where it was cut from the log
CUT_TYPES = {
    "board": _int, "part": lambda v: isinstance(v, str), "kind": lambda v: v in ("board", "carving"),
    "faces": lambda v: _int(v) and v > 0, "joined": lambda v: isinstance(v, bool),
    "size": lambda v: len(v) == 3 and all(map(_num, v)) and v[0] >= v[1] >= v[2] >= 0,
    "centre": lambda v: len(v) == 3 and all(map(_num, v)), "axes": lambda v: len(v) == 3 and all(map(_unit, v)),
    "axis": lambda v: v is None or _unit(v) or v in ("x", "y", "z"),
    "sawing": lambda v: v in (None, "flat", "quarter", "rift"),
    "offset": lambda v: _num(v) and v > 0, "spin": _num, "rise": _num, "tilt": _num,
}


def _cut(c) -> bool:
    board = c["kind"] == "board"
    return all(ok(c[k]) for k, ok in CUT_TYPES.items() if k in c) and (c["sawing"] is not None) == board and (
        not board or all(k in c for k in CUT_TYPES))


FIELD_TYPES = {
    "atlas.charting": lambda v: v == "" or (isinstance(v, str) and v.split()[0] in ("fast", "xatlas")),
    "atlas.uv_area": lambda v: _num(v) and 0 < v <= 1,
    "atlas.charting_s": lambda v: v is None or (_num(v) and v >= 0),
    "atlas.packing_s": lambda v: v is None or (_num(v) and v >= 0),
    "atlas.stretch_mean": lambda v: _num(v) and v > 0,
    "atlas.stretch_p95": lambda v: _num(v) and v > 0,
    "outputs": lambda v: isinstance(v, list) and v and all(isinstance(p, str) and Path(p).is_file() for p in v),
    "texture.width": lambda v: _int(v) and v > 0,
    "texture.height": lambda v: _int(v) and v > 0,
    "texture.pages": lambda v: _int(v) and v >= 1,
    "specimen.path": lambda v: isinstance(v, str) and Path(v).is_file(),
    "specimen.width_px": lambda v: _int(v) and v > 0,
    "specimen.height_px": lambda v: _int(v) and v > 0,
    "specimen.centre_u": lambda v: _num(v) and v > 0,
    "specimen.px_per_unit": lambda v: _num(v) and v > 0,
    "specimen.enlarge": lambda v: _num(v) and v >= 1.0,
    "specimen.scale_source": lambda v: isinstance(v, str) and v,
    "specimen.enlarge_method": lambda v: v in ("none", "bspline", "synthesize"),
    "specimen.centre_detected": lambda v: isinstance(v, bool),
    "placement.axis": lambda v: v in ("x", "y", "z"),
    "placement.offset": lambda v: isinstance(v, list) and len(v) == 2 and all(map(_num, v)),
    "placement.tilt": _num,
    "placement.spin": _num,
    "placement.mode": lambda v: v in ("revolve", "blend", "perturbed"),
    "placement.perturb": lambda v: isinstance(v, list) and all(
        isinstance(t, list) and len(t) == 2 and all(map(_num, t)) for t in v),
    "atlas.utilization": lambda v: _num(v) and 0 < v <= 1,
    "atlas.xatlas_utilization": lambda v: v is None or (_num(v) and 0 <= v <= 1),
    "texel_density.min": lambda v: v is None or (_num(v) and v > 0),
    "texel_density.p5": lambda v: v is None or (_num(v) and v > 0),
    "texel_density.mean": lambda v: v is None or (_num(v) and v > 0),
    "texel_density.per": lambda v: v in ("m", "unit"),
    "texel_density.target": lambda v: v is None or (_num(v) and v > 0),
    "atlas.charts": lambda v: _int(v) and v >= 1,
    "atlas.method": lambda v: v in ("xatlas", "kept"),
    "atlas.uv": lambda v: isinstance(v, str) and v,
    "atlas.attempts": lambda v: _int(v) and v >= 1,
    "atlas.gap_px": lambda v: v is None or (_num(v) and v >= 0),   # null for kept UVs (not measured)
    "samples_per_texel": lambda v: _int(v) and v >= 1,
    "maps": lambda v: isinstance(v, list) and v and v[0] == "base" and set(v) <= {"base", "roughness", "normal",
                                                                                   "anisotropy"},
    "finish": lambda v: v in ("raw", "oiled", "varnished"),
    "samples_evaluated": lambda v: _int(v) and v > 0,
    "repair": lambda v: v == {"skipped": True} or (isinstance(v, dict) and v and all(map(_int, v.values()))),
    "filter": lambda v: v in ("box", "sat", "aniso", "trilinear", "none"),
    "notes": lambda v: isinstance(v, list) and all(isinstance(n, str) for n in v),
    "grain": lambda v: v in ("boards", "part", "whole"),
    "boards": lambda v: isinstance(v, list) and all(map(_cut, v)),
    **{f"timings.{k}": (lambda v: _num(v) and v >= 0) for k in TIMINGS},
}


def _field(summary, path):
    v = summary
    for k in path.split("."):
        assert isinstance(v, dict) and k in v, (path, k)
        v = v[k]
    return v


def check_summary_types(summary: dict, res: int, samples: int) -> None:
    for path, ok in FIELD_TYPES.items():
        v = _field(summary, path)
        assert ok(v), (path, v)
    assert summary["texture"]["width"] == summary["texture"]["height"] == res
    assert summary["samples_per_texel"] == samples
    t = summary["timings"]
    assert t["total_s"] >= max(t[k] for k in TIMINGS if k != "total_s")


@pytest.mark.parametrize("kind", ["unwrapped", "kept", "no-repair", "boards"])
def test_summary_field_types(tmp_path, box, kind):
    """Every summary field of the README, strictly parsed, has its type (unwrapped, kept UVs, no repair,
    a stool's boards and their cut list)."""
    src = {"kept": quad_obj(tmp_path / "q.obj", uv=(0.05, 0.95)) if kind == "kept" else None,
           "boards": ROOT / "examples" / "stool.obj"}.get(kind) or box
    extra = {"no-repair": ["--no-repair"], "boards": ["--grain", "boards"]}.get(kind, [])
    s = bake_json(src, "-o", tmp_path / "s.glb", "-r", 64, "--samples", 4, "--padding", 2, *extra)
    check_summary_types(s, 64, 4)
    assert (s["atlas"]["method"] == "kept") == (kind == "kept")
    assert (s["atlas"]["gap_px"] is None) == (kind == "kept")
    assert (s["repair"] == {"skipped": True}) == (kind == "no-repair")
    assert (len(s["boards"]) == 11) == (kind == "boards")


def test_2048_bake_is_the_contract(tmp_path, bar, smooth_specimen):
    """One bake at the default resolution, 2048², through the CLI: the contract to better than 40 dB."""
    out = tmp_path / "big.glb"
    s = bake_json(bar, "-o", out, "-s", smooth_specimen, "--specimen-width", 2.0, "--mode", "blend",
                  "--samples", 1)
    check_summary_types(s, 2048, 1)
    assert s["samples_evaluated"] == s["texture"]["covered_texels"] + s["texture"]["gutter_texels"]
    assert s["texture"]["covered_texels"] >= 0.3 * 2048 ** 2
    assert texture_of(out).shape == (2048, 2048, 3)
    assert contract_psnr(out, mesh_bounds(bar), smooth_specimen, "x", SPEC_W / 2.0, mode="blend", n=20000) >= 40.0


# ----------------------------------------------------------------------------- the README keeps this honest

# option of the README's table -> the tests here (or elsewhere, as "file::test") that check its effect
OPTION_TESTS = {
    "-o": ["test_output_suffix_picks_the_format"], "--output": ["test_output_suffix_picks_the_format"],
    "-s": ["test_specimen_by_name_and_by_path"], "--specimen": ["test_specimen_by_name_and_by_path"],
    "--specimen-width": ["test_specimen_width_sets_the_scale"],
    "--centre-u": ["test_centre_u_moves_the_lookup"],
    "--units": ["test_units_set_the_physical_scale", "test_units_cm_is_a_hundredth_of_m_and_none_auto_fits",
                "test_units_auto_is_metres_for_gltf"],
    "-r": ["test_resolution"], "--resolution": ["test_resolution", "test_2048_bake_is_the_contract"],
    "--samples": ["test_samples"],
    "--mode": ["test_mode"],
    "--perturb": ["test_perturb_terms", "test_perturb_none_is_the_blend"],
    "--axis": ["test_axis_y_puts_the_trunk_along_y", "test_axis_choices"],
    "--offset": ["test_offset_tilt_spin"], "--tilt": ["test_offset_tilt_spin"], "--spin": ["test_offset_tilt_spin"],
    "--padding": ["test_padding", "test_padding_grows_the_gutter"],
    "--uv": ["test_uv_keep_unwrap_auto"],
    "--charts": ["test_charts.py::test_seam_psnr_fast_vs_xatlas", "test_charts.py::test_charts_option_is_validated"],
    "--up": ["test_up.py::test_up_z_turns_z_to_y_with_the_same_texture", "test_up.py::test_up_is_checked"],
    "--filter": ["test_filter_through_the_cli", "test_prefilter.py::test_filter_none_is_the_point_sample_bake"],
    "--no-repair": ["test_no_repair"],
    "--allow-outside-refs": ["test_refs.py::test_local_bake_reads_nothing_outside_and_notes_it",
                             "test_refs.py::test_gltf_buffer_outside_is_one_line_and_allowed_bakes"],
    "--per-part": ["test_per_part_places_each_part_on_its_own"],
    "--grain": ["test_grain.py::test_every_long_board_has_long_grain",
                "test_grain.py::test_one_log_through_the_asset_shows_cross_grain",
                "test_per_part_places_each_part_on_its_own"],
    "--sawing": ["test_grain.py::test_sawing_asked_for_is_what_every_board_gets",
                 "test_grain.py::test_flat_quarter_and_rift_are_what_they_say"],
    "--unwrap-timeout": ["test_unwrap_timeout_reaches_the_options",
                         "test_bad_inputs.py::test_unwrap_timeout_is_a_clear_stop"],
    "--flatten": ["test_flatten_removes_the_lighting_from_the_bake"],
    "--texel-density": ["test_density.py::test_one_density_across_a_cup_a_chair_and_a_beam",
                        "test_density.py::test_over_the_cap_without_pages_is_a_note_and_units_are_needed"],
    "--instances": ["test_sanity.py::test_shared_instances_bake_one_plank_that_every_node_places"],
    "--max-resolution": ["test_density.py::test_over_the_cap_without_pages_is_a_note_and_units_are_needed",
                         "test_pages.py::test_a_beam_past_the_cap_gets_pages_at_the_density_with_the_same_wood"],
    "--normal-convention": ["test_normal_convention.py::test_dx_flips_the_green_only_and_decodes_to_the_same_normals",
                            "test_normal_convention.py::test_dx_is_refused_for_gltf_and_unknown_names"],
    "--specimen-kind": ["test_specimen_kind_disc_and_pith"], "--pith": ["test_specimen_kind_disc_and_pith"],
    "--enlarge": ["test_enlarge"],
    "--maps": ["test_pbr.py::test_maps_base_is_the_colour_only_bake", "test_pbr.py::test_maps_and_finish_reach_the_summary",
               "test_pbr.py::test_bad_maps_and_finish_are_one_line"],
    "--finish": ["test_pbr.py::test_pbr_glb_passes_the_validator", "test_pbr.py::test_maps_and_finish_reach_the_summary"],
    "--ktx2-quality": ["test_ktx2.py::test_ktx2_options_reach_the_encoder",
                       "test_ktx2.py::test_quality_and_level_trade_size_for_fidelity",
                       "test_ktx2.py::test_sizes_the_encoder_cannot_take_are_refused_in_one_line"],
    "--ktx2-compression": ["test_ktx2.py::test_ktx2_options_reach_the_encoder",
                           "test_ktx2.py::test_impossible_ktx2_bakes_are_one_line_before_any_work"],
    "--ktx2-level": ["test_ktx2.py::test_ktx2_options_reach_the_encoder",
                     "test_ktx2.py::test_quality_and_level_trade_size_for_fidelity"],
    "--texture-format": ["test_ktx2_gltf.py::test_ktx2_bake_is_clean_but_for_what_the_validator_cannot_read",
                         "test_browser_pbr.py::test_three_js_reads_the_ktx2_textures",
                         "test_texture_format.py::test_validator_passes_jpeg_and_webp",
                         "test_texture_format.py::test_decoded_textures_match_the_png_bake",
                         "test_texture_format.py::test_obj_maps_in_the_format",
                         "test_texture_format.py::test_bad_texture_format_is_one_line"],
    "--preview": ["test_preview"],
    "--jobs": ["test_jobs"], "--report": ["test_report_file"],
    "--skip-existing": ["test_skip_existing_through_the_cli"],
    "--config": ["test_config_and_preset"], "--preset": ["test_config_and_preset"],
    "--random-placement": ["test_random_placement_and_seed"], "--seed": ["test_random_placement_and_seed"],
    "--json": ["test_quiet_and_json_in_a_real_process", "test_summary_field_types"],
    "-q": ["test_quiet_and_json_in_a_real_process"], "--quiet": ["test_quiet_and_json_in_a_real_process"],
    "--engine": ["test_dask.py::test_local_cluster_sends_referenced_files_and_specimen",
                 "test_dask.py::test_unreachable_scheduler_is_one_line"],
    "--scheduler": ["test_dask.py::test_dask_cli_matches_jobs_1_bytes_and_report",
                    "test_dask.py::test_worker_sigkilled_mid_asset_loses_nothing",
                    "test_dask.py::test_poisoned_asset_fails_alone"],
    "--shared-fs": ["test_dask.py::test_dask_cli_matches_jobs_1_bytes_and_report"],
    "--dashboard": ["test_dask.py::test_unreachable_scheduler_is_one_line"],
    # batch options named in Pipelines, beside the table
    "--format": ["test_format_for_a_folder"],
    "--max-tilt": ["test_random_placement_and_seed"], "--max-offset": ["test_random_placement_and_seed"],
}


def _readme_section(start: str, stop: str) -> str:
    text = README.read_text()
    i = text.index(start)
    return text[i:text.index(stop, i + len(start))]


def readme_options() -> set[str]:
    """The options of the README's options table (first column)."""
    table = _readme_section("Options (all of `woodbake bake --help`)", "Other verbs:")
    opts = set()
    for line in table.splitlines():
        if line.startswith("| `"):
            first = line.replace("\\|", "/").split("|")[1]
            opts |= set(re.findall(r"(?<![\w-])(--?[a-z][a-z0-9-]*)", first))
    return opts


def readme_summary_fields() -> set[str]:
    """The fields the README's `--json` summary paragraph names, `a.{b,c}` expanded to a.b, a.c."""
    para = _readme_section("### The `--json` summary", "## Pipelines")
    fields = set()
    for tok in re.findall(r"`([^`]+)`", para):
        if tok.startswith("--"):
            continue
        m = re.fullmatch(r"(\w+)\.\{([^}]*)\}", tok)
        if m:
            fields |= {f"{m.group(1)}.{k.strip()}" for k in m.group(2).split(",") if k.strip() != "..."}
        elif re.fullmatch(r"\w\w+", tok):        # one letter is a symbol of the text (`s`), not a field
            fields.add(tok)
    return fields


def _test_exists(name: str) -> bool:
    file, _, func = name.rpartition("::")
    path = next(Path(__file__).resolve().parents[1].rglob(file)) if file else Path(__file__)   # tests/<stage>/FILE
    return re.search(rf"^def {re.escape(func)}\(", path.read_text(), re.M) is not None


def test_readme_options_all_have_tests():
    opts = readme_options()
    assert len(opts) >= 30 and {"--axis", "--units", "--centre-u", "--per-part", "--skip-existing"} <= opts, opts
    missing = sorted(o for o in opts if not OPTION_TESTS.get(o))
    assert not missing, f"README options without a test in OPTION_TESTS: {missing}"
    dangling = sorted(t for ts in OPTION_TESTS.values() for t in ts if not _test_exists(t))
    assert not dangling, f"OPTION_TESTS names tests that do not exist: {dangling}"
    # and every option of the table is a real option of `woodbake bake`
    res = CliRunner().invoke(cli, ["bake", "--help"])
    assert res.exit_code == 0
    unknown = sorted(o for o in opts if not re.search(rf"(?<![\w-]){re.escape(o)}\b", res.output))
    assert not unknown, f"README lists options `woodbake bake --help` does not have: {unknown}"


def test_readme_summary_fields_all_have_types():
    fields = readme_summary_fields()
    assert {"outputs", "atlas.utilization", "samples_evaluated", "timings.total_s", "filter"} <= fields, fields
    missing = []
    for f in sorted(fields):
        if f in FIELD_TYPES:
            continue
        # a bare name in prose (px_per_unit, specimen_s) is one of a typed group's fields
        if "." not in f and (any(k.split(".")[-1] == f for k in FIELD_TYPES) or f in CUT_TYPES):
            continue
        missing.append(f)
    assert not missing, f"README summary fields without a type check in FIELD_TYPES: {missing}"


@pytest.mark.parametrize("program", [True, False])
def test_light_numba_start_only_in_the_program(tmp_path, program):
    """The woodbake program sets numba up without CFFI support, without the extension scan and without
    scipy.linalg for numba's BLAS check (app.startup.light_numba_start); cffi stays importable where installed, and a program that imports
    bake as a library keeps numba's own start (CFFI support on where cffi is installed)."""
    code = f"""
import sys
import bake.app.cli                # the program's imports first, as the woodbake script has them
import bake.app.startup as startup
from bake.options import BakeOptions
from bake.pipeline import bake_file
if {program}:
    startup.light_numba_start()
bake_file({str(ROOT / 'examples' / 'box.obj')!r}, {str(tmp_path / 'b.glb')!r}, BakeOptions(resolution=32, samples=1))
import numba.core.typing.cffi_utils as cu, numba.core.entrypoints as ep
try:
    import cffi
    have = True
except ImportError:
    have = False
print(cu.SUPPORTED, ep._already_initialized, startup.NoCffiForNumba in sys.meta_path, have,
      "scipy.linalg" in sys.modules)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    supported, skipped, hooked, have, linalg = r.stdout.split()
    if program:
        assert (supported, skipped) == ("False", "True"), r.stdout
        assert linalg == "False", r.stdout      # BLAS claimed without importing scipy.linalg
    else:
        assert supported == have, r.stdout      # numba's own: CFFI support exactly where cffi is installed
        assert linalg == "True", r.stdout       # numba's own BLAS check imports it (scipy is a dependency)
    assert hooked == "False"
