"""A KTX2 bake (`--texture-format ktx2`) against the Khronos glTF-Validator and the KTX2 files themselves.

The validator does not know KHR_texture_basisu (KhronosGroup/glTF-Validator#177, open): on a KTX2 image it
reports the MIME type as not in its list, the bytes as an unrecognised image and the image as unused, and
the extension as one it cannot check. Every one of those must point at a KTX2 image (or name the
extension) and nothing else may be reported; the same file without its KTX2 images must be clean. The
KTX2 images are then checked by the KTX2 specification and decoded by three's transcoder against the
PNG fallback they stand beside.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

import external as ext
from helpers import ROOT, psnr, shared_path

from bake.export.gltf import glb_bytes
from bake.mesh.gltf import read_doc
from bake.options import BakeOptions
from bake.pipeline import bake_file


UNSUPPORTED = {"VALUE_NOT_IN_LIST", "IMAGE_UNRECOGNIZED_FORMAT", "UNUSED_OBJECT"}   # of an image/ktx2 image


def _view(doc, binary, image) -> bytes:
    v = doc["bufferViews"][image["bufferView"]]
    return bytes(binary[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]])


def _without_ktx2(src, dst) -> None:
    """The GLB as a viewer without KTX2 support reads it: the extension and its images gone (the PNGs stay)."""
    doc, binary = read_doc(src)
    keep = [i for i, im in enumerate(doc["images"]) if im["mimeType"] != "image/ktx2"]
    doc["images"] = [doc["images"][i] for i in keep]
    for tex in doc["textures"]:
        tex.pop("extensions", None)
        tex["source"] = keep.index(tex["source"])
    doc["extensionsUsed"] = [e for e in doc["extensionsUsed"] if e != "KHR_texture_basisu"] or None
    if doc["extensionsUsed"] is None:
        del doc["extensionsUsed"]
    dst.write_bytes(glb_bytes(doc, binary))


@pytest.mark.parametrize("mesh", ["vase", "spot"])
def test_ktx2_bake_is_clean_but_for_what_the_validator_cannot_read(tmp_path, mesh):
    src = ROOT / "examples" / "vase.obj" if mesh == "vase" else shared_path("meshes", "spot.obj")
    out = tmp_path / f"{mesh}.glb"
    bake_file(src, out, BakeOptions(resolution=512, samples=4, texture_format="ktx2"))
    doc, binary = read_doc(out)
    assert "KHR_texture_basisu" in doc["extensionsUsed"] and "KHR_texture_basisu" not in doc.get("extensionsRequired", [])
    ktx2 = {i for i, im in enumerate(doc["images"]) if im["mimeType"] == "image/ktx2"}
    assert len(ktx2) == len(doc["textures"]) == 3          # colour, metallicRoughness, normal
    for tex in doc["textures"]:
        assert doc["images"][tex["source"]]["mimeType"] == "image/png"                  # the fallback
        assert tex["extensions"]["KHR_texture_basisu"]["source"] in ktx2

    report = ext.validate_gltf(out)
    assert report["issues"]["numErrors"] == 0, ext.issue_summary(report)
    for m in report["issues"]["messages"]:
        if m["code"] == "UNSUPPORTED_EXTENSION":
            assert "KHR_texture_basisu" in m["message"], m
        else:
            assert m["code"] in UNSUPPORTED and int(m["pointer"].split("/")[2]) in ktx2, m
    plain = tmp_path / f"{mesh}_png_only.glb"
    _without_ktx2(out, plain)
    ext.assert_valid_gltf(plain)                            # 0 errors, 0 warnings

    # each KTX2: by the spec, decoded by three's transcoder, against its own PNG fallback
    mr = doc["materials"][0]["pbrMetallicRoughness"]
    kinds = {mr["baseColorTexture"]["index"]: ("etc1s", "srgb", 30.0), mr["metallicRoughnessTexture"]["index"]:
             ("uastc", "linear", 45.0), doc["materials"][0]["normalTexture"]["index"]: ("uastc", "linear", 52.0)}
    for t, (model, transfer, bar) in kinds.items():
        tex = doc["textures"][t]
        data = _view(doc, binary, doc["images"][tex["extensions"]["KHR_texture_basisu"]["source"]])
        head = ext.ktx2_header(data)
        assert (head["model"], head["transfer"], head["width"], head["levels"]) == (model, transfer, 512, 10), head
        path = tmp_path / f"{mesh}_{t}.ktx2"
        path.write_bytes(data)
        info, levels = ext.decode_ktx2(path, tmp_path)
        png = np.asarray(Image.open(io.BytesIO(_view(doc, binary, doc["images"][tex["source"]]))).convert("RGB"))
        chans = slice(1, 2) if t == mr["metallicRoughnessTexture"]["index"] else slice(0, 3)   # G is roughness
        got = psnr(levels[0][..., chans], png[..., chans], peak=255)
        # measured (vase / spot, 512^2): colour 33.3 / 32.5 (ETC1S, quality 128), roughness 50.5 / 49.4,
        # normal 59.8 / 57.9 dB (UASTC level 0)
        assert got >= bar, (mesh, t, got)
        assert info["gpu_bytes"]["bc7"] <= 0.2501 * info["gpu_bytes"]["rgba8"]
