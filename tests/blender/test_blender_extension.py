"""The Blender extension inside Blender (the bpy module, in a venv of its own): its zip validates
and installs headless, Bake Wood puts the wood on the default cube, a stool of boards and a parented
pair without moving, renaming, reparenting, adding or dropping an object; the material's images are
the maps of woodbake's own bake of the very GLB the extension exported; a failing bake is one line
and changes nothing; the bake shows progress and can be cancelled.

Skips without WOODBAKE_BPY_PYTHON (a venv's python with `pip install bpy==5.0.1`); .ci/run makes one.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import ROOT, psnr

RES = "256"


def glb_base_colour(path: Path) -> np.ndarray:
    """The base colour texture of a GLB's first material, decoded by PIL (rows top-down)."""
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    binary = data[20 + n + 8:]
    tex = doc["textures"][doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    view = doc["bufferViews"][doc["images"][tex["source"]]["bufferView"]]
    raw = binary[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
    return np.asarray(Image.open(BytesIO(raw)).convert("RGB"))


def cli_bake(src: Path, dst: Path, *args: str) -> None:
    r = subprocess.run([sys.executable, "-m", "bake", str(src), "-o", str(dst), "-q", *args], capture_output=True,
                       text=True, timeout=900, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr


def assert_objects_kept(rec: dict) -> None:
    """Names, types, parents, world matrices, collections and the object count as before the bake."""
    before, after = rec["before"], rec["after"]
    assert sorted(after["objects"]) == sorted(before["objects"])
    assert after["counts"]["objects"] == before["counts"]["objects"]
    assert after["active"] == before["active"]
    for name, b in before["objects"].items():
        a = after["objects"][name]
        assert (a["type"], a["parent"], a["collections"], a["selected"]) == \
               (b["type"], b["parent"], b["collections"], b["selected"]), name
        np.testing.assert_allclose(a["matrix_world"], b["matrix_world"], rtol=0, atol=1e-6, err_msg=name)


def assert_unchanged(rec: dict) -> None:
    assert rec["after"] == rec["before"]


def test_zip_validates(driver, extension_zip):
    """What `blender --command extension validate FILE.zip` runs (Blender's own handler) accepts the zip."""
    assert driver("validate", str(extension_zip))["validate_zip"] == 0


@pytest.mark.parametrize("scene", ["cube", "stool", "parented"])
def test_bake_wood_in_place(driver, extension_zip, woodbake_script, tmp_path, scene):
    work = tmp_path / "work"
    rec = driver("bake", str(extension_zip), str(woodbake_script), scene, "--set", f"resolution={RES}",
                 "--work", str(work))
    assert rec["result"] == ["FINISHED"], rec["reports"]
    assert_objects_kept(rec)
    before, after = rec["before"]["objects"], rec["after"]["objects"]
    for name in before:
        if name not in rec["selected"]:
            assert after[name] == before[name], f"{name} was not selected but changed"
    wood = set()
    for name in rec["selected"]:
        b, a = before[name], after[name]
        # the same surface in the same place: the bake swapped the mesh data, not the object
        np.testing.assert_allclose(a["bbox"], b["bbox"], rtol=0, atol=1e-4, err_msg=name)
        assert a["modifiers"] == 0 and a["uv_layers"] and a["data"] == b["data"], (name, a)
        assert len(set(a["materials"])) == 1 and a["materials"][0].startswith("Wood pine_straight"), a["materials"]
        wood |= set(a["materials"])
    assert len(wood) == 1
    mat = rec["materials"][wood.pop()]
    assert {"Base Color", "Roughness", "Normal"} <= set(mat["bsdf_inputs"]), mat
    labels = sorted(i["label"] for i in mat["images"])
    assert labels == ["base colour", "normal", "roughness"], mat["images"]
    assert all(i["packed"] and i["size"] == [int(RES)] * 2 for i in mat["images"]), mat["images"]
    # woodbake's own bake of the GLB the extension exported: the same texture inside Blender
    cli = tmp_path / "cli.glb"
    cli_bake(work / "selection.glb", cli, "-r", RES)
    expected = glb_base_colour(cli)
    got = np.load(mat["base_npy"])
    assert got.shape == expected.shape
    assert psnr(expected, got, peak=255.0) >= 50.0
    # lit from the outside: no face's shading normals point into the object
    flipped = {n: after[n]["normals_against_faces"] for n in rec["selected"] if after[n]["normals_against_faces"]}
    assert not flipped, f"faces whose normals point inwards: {flipped}"


def test_varnished_wires_anisotropy_and_clearcoat(driver, extension_zip, woodbake_script):
    rec = driver("bake", str(extension_zip), str(woodbake_script), "cube", "--set", "resolution=64",
                 "--set", "finish=varnished")
    assert rec["result"] == ["FINISHED"], rec["reports"]
    (name, mat), = rec["materials"].items()
    assert name == "Wood pine_straight varnished"
    assert {"Base Color", "Roughness", "Normal", "Anisotropic"} <= set(mat["bsdf_inputs"]), mat["bsdf_inputs"]
    assert sorted(i["label"] for i in mat["images"]) == ["anisotropy", "base colour", "normal", "roughness"]
    assert mat["coat_weight"] > 0


def test_texel_density_sets_the_size(driver, extension_zip, woodbake_script):
    """The default cube, 2 m a side: 24 m² at 32 texels per m with the charts filling 60 % of the square
    wants a side of sqrt(24 / 0.6) * 32 = 202.4 texels: 256, the next multiple of 64."""
    rec = driver("bake", str(extension_zip), str(woodbake_script), "cube", "--set", "size_by=DENSITY",
                 "--set", "texel_density=32.0")
    assert rec["result"] == ["FINISHED"], rec["reports"]
    (mat,) = rec["materials"].values()
    assert {tuple(i["size"]) for i in mat["images"]} == {(256, 256)}


def test_bad_specimen_path_changes_nothing(driver, extension_zip, woodbake_script):
    rec = driver("bake", str(extension_zip), str(woodbake_script), "cube", "--set", "specimen_source=FILE",
                 "--set", "specimen_file=/nonexistent/log.png")
    assert rec["result"] == ["ERROR"]
    assert len(rec["reports"]) == 1 and "/nonexistent/log.png" in rec["reports"][0], rec["reports"]
    assert_unchanged(rec)


def test_woodbake_error_is_one_report_and_changes_nothing(driver, extension_zip, woodbake_script, tmp_path):
    """A specimen that is no image: woodbake itself refuses it, and its one line is the report."""
    fake = tmp_path / "not_an_image.png"
    fake.write_text("this is no image\n")
    rec = driver("bake", str(extension_zip), str(woodbake_script), "cube", "--set", "specimen_source=FILE",
                 "--set", f"specimen_file={fake}", "--set", "resolution=64")
    assert rec["result"] == ["ERROR"]
    assert len(rec["reports"]) == 1, rec["reports"]
    assert "not_an_image.png" in rec["reports"][0] and "woodbake: error" not in rec["reports"][0], rec["reports"]
    assert_unchanged(rec)


def test_missing_woodbake_is_one_report(driver, extension_zip, tmp_path):
    rec = driver("bake", str(extension_zip), str(tmp_path / "no-woodbake-here"), "cube")
    assert rec["result"] == ["ERROR"] and len(rec["reports"]) == 1, rec["reports"]
    assert "preferences" in rec["reports"][0]
    assert_unchanged(rec)


def test_modal_operator_shows_progress_and_bakes(driver, extension_zip, woodbake_script):
    """Invoked as from the menu: a timer polls woodbake, the status bar says the stage, the progress
    follows woodbake's texel bar to 100 %, and the bake lands in place."""
    rec = driver("bake", str(extension_zip), str(woodbake_script), "cube", "--mode", "modal", "--set", "resolution=128")
    assert rec["result"] == ["FINISHED"] and rec["returncode"] == 0, rec["reports"]
    assert len(rec["reports"]) == 1 and rec["reports"][0].startswith("Baked wood onto 1 object (128x128"), rec["reports"]
    f = rec["fractions"]
    assert f == sorted(f) and rec["final_fraction"] == 1.0, "woodbake's texel bar (on its terminal) was not followed"
    status = [s for s in rec["status"] if s]
    assert status and all(s.startswith("Bake Wood: ") and s.endswith("Esc to cancel") for s in status), status
    assert rec["status"][-1] is None and rec["progress"][0] == "begin" and rec["progress"][-1] == "end"
    assert rec["timers_left"] == 0 and not rec["running_after"]
    assert not rec["work_dir_exists"], "the temporary work folder is left behind"
    assert_objects_kept(rec)
    assert rec["after"]["objects"]["Cube"]["materials"] == ["Wood pine_straight raw"]


def test_esc_ends_woodbake_and_changes_nothing(driver, extension_zip, woodbake_script):
    rec = driver("bake", str(extension_zip), str(woodbake_script), "stool", "--mode", "modal-cancel",
                 "--cancel-after", "0.5", "--set", "resolution=512")
    assert rec["result"] == ["CANCELLED"]
    assert rec["returncode"] is not None and rec["returncode"] != 0, "woodbake ended by itself before the cancel"
    assert rec["reports"] == ["Bake Wood cancelled: nothing changed"]
    with pytest.raises(ProcessLookupError):
        os.kill(rec["pid"], 0)
    assert not rec["work_dir_exists"] and rec["timers_left"] == 0 and rec["status"][-1] is None
    assert_unchanged(rec)


def test_blender_imports_a_ktx2_bake_through_its_fallbacks(driver, tmp_path):
    """Blender's glTF importer has no KTX2: a --texture-format ktx2 GLB (KHR_texture_basisu used, not
    required) imports with the PNG fallbacks wired to the Principled BSDF, the colour pixel for pixel."""
    out = tmp_path / "stool_ktx2.glb"
    cli_bake(ROOT / "examples" / "stool.obj", out, "-r", RES, "--samples", "1", "--texture-format", "ktx2")
    rec = driver("import", str(out))
    assert rec["result"] == ["FINISHED"] and rec["meshes"] >= 1, rec
    (mat,) = rec["materials"].values()
    assert {"Base Color", "Roughness", "Normal"} <= set(mat["bsdf_inputs"]), mat
    assert all(im["size"] == [int(RES)] * 2 for im in mat["images"]), mat["images"]
    assert np.array_equal(np.load(mat["base_npy"]), glb_base_colour(out))
