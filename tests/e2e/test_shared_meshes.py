"""Every mesh of the shared data folder (`helpers.SHARED / "meshes"`) bakes to a GLB the Khronos
glTF-Validator accepts (0 errors)."""

from __future__ import annotations

import pytest

from helpers import SHARED, shared_path
from external import validate_gltf, issue_summary

from bake.pipeline import bake_file

from bake.options import BakeOptions

MESHES = ["Duck.glb", "bunny_zipper_res2_broken.ply", "chair_model_broken.obj", "fandisk.obj", "soup_broken.stl",
          "spot.obj", "stanford-bunny.obj", "suzanne.obj", "teapot.obj", "torus.stl"]


def test_the_list_is_complete():
    folder = SHARED / "meshes"
    if not folder.is_dir():
        pytest.skip("no shared data folder beside the checkout")
    present = sorted(p.name for p in folder.iterdir() if p.suffix.lower() in (".obj", ".ply", ".stl", ".glb", ".gltf", ".off"))
    assert present == sorted(MESHES)


@pytest.mark.parametrize("name", MESHES)
def test_shared_mesh_bakes_to_valid_glb(tmp_path, name):
    src = shared_path("meshes", name)
    out = tmp_path / "out.glb"
    summary = bake_file(src, out, BakeOptions(resolution=64, samples=1, padding=2))
    assert out.is_file()
    report = validate_gltf(out)
    issues = report["issues"]
    assert issues["numErrors"] == 0, issue_summary(report, 0)
    assert "repair" in summary and "faces_flipped" in summary["repair"]
    if name == "Duck.glb":
        # Duck's UVs mirror its two halves onto the same texels: not one 3D point per texel.
        assert summary["atlas"]["method"] == "xatlas" and "overlap" in summary["atlas"]["uv"]
