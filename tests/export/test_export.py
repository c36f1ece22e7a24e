"""woodbake's own exports checked by an independent tool: the Khronos glTF-Validator."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import external

from bake.pipeline import bake_file

from bake.options import BakeOptions

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("shape", ["box", "vase"])
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_baked_gltf_validates(tmp_path, shape, suffix):
    """A bake of an example mesh gives 0 errors and 0 warnings in glTF-Validator."""
    out = tmp_path / f"{shape}{suffix}"
    summary = bake_file(ROOT / "examples" / f"{shape}.obj", out, BakeOptions(resolution=128, samples=1, padding=2))
    report = external.assert_valid_gltf(out)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    info = report["info"]                      # a report without its info block is a broken validator run
    # one mesh, one material, one textured primitive: exactly one draw call
    assert info["drawCallCount"] == 1, info
    assert info["materialCount"] == 1 and info["hasTextures"] is True and info["maxUVs"] == 1, info
    assert info["totalTriangleCount"] == summary["atlas"]["faces"], info
    assert info["totalVertexCount"] == summary["atlas"]["vertices"], info
    images = [r["image"] for r in info["resources"] if r["pointer"].startswith("/images/")]
    assert len(images) == 3, info["resources"]        # base colour, metallicRoughness, normal (bake.pbr)
    assert (images[0]["width"], images[0]["height"]) == (128, 128), images
    assert (images[0]["format"], images[0]["transfer"], images[0]["bits"]) == ("rgb", "srgb", 8), images


def test_cli_main_job_writes_valid_glb(tmp_path):
    """`woodbake examples/vase.obj` (the quick start) writes vase_wood.glb in the current folder, valid."""
    proc = subprocess.run([sys.executable, "-m", "bake.app.cli", str(ROOT / "examples" / "vase.obj"), "-r", "128",
                           "--samples", "1", "-q"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""
    out = tmp_path / "vase_wood.glb"
    assert out.is_file()
    external.assert_valid_gltf(out)
