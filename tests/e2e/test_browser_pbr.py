"""PBR bakes in a real viewer: three.js (GLTFLoader, MeshPhysicalMaterial, lit) in headless Chromium.

The vase is baked raw, oiled and varnished with every map; each GLB is rendered lit with and
without its normal map in one browser launch. The page must load every bake without a console
error or warning (but SwiftShader's performance notes), see TANGENT and the maps, and the normal map must change the lit wood.
Set WOODBAKE_KEEP_RENDERS=DIR to keep the screenshots.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import external as ext
from helpers import object_mask, psnr

from bake.options import BakeOptions
from bake.pipeline import bake_file

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
FINISHES = ("raw", "oiled", "varnished")
SIZE = 256


def test_three_js_loads_and_lights_the_maps(tmp_path):
    jobs, index = [], []
    for finish in FINISHES:
        out = tmp_path / f"vase_{finish}.glb"
        bake_file(ROOT / "examples" / "vase.obj", out, BakeOptions(resolution=512, samples=4, finish=finish,
                                                                      specimen_width=1.0))   # rings 512^2 resolves
        import trimesh
        bounds = trimesh.load(str(out), force="mesh").bounds
        cam = ext.Camera.framing(bounds, direction=(1.0, 0.5, 1.2))
        for nm in (True, False):
            jobs.append(ext.RenderJob(out, kind="glb", size=SIZE, camera=cam, background=(0, 0, 0), lit=True,
                                      normal_map=nm, name=f"vase_{finish}_{'normal' if nm else 'flat'}"))
            index.append((finish, nm))
    results = ext.render_many(jobs, return_info=True, keep_dir=os.environ.get("WOODBAKE_KEEP_RENDERS") or None)
    imgs = {}
    for (finish, nm), (img, info) in zip(index, results):
        bad = [c for c in info.get("console", []) if c.startswith(("error", "warning", "pageerror"))
               and "GL Driver Message (OpenGL, Performance" not in c]     # SwiftShader's ReadPixels stall note
        assert not bad, (finish, bad)
        assert info["meshes"] >= 1 and info["tangents"] == info["meshes"] and info["textured"] == info["meshes"]
        assert all(m.startswith("MeshPhysicalMaterial") for m in info["materials"]), info["materials"]
        if finish == "varnished":
            assert all("+clearcoat" in m and "+anisotropy" in m for m in info["materials"]), info["materials"]
        assert (info["normalMaps"] == info["meshes"]) == nm
        imgs[finish, nm] = img
    for finish in FINISHES:
        a, b = imgs[finish, True], imgs[finish, False]
        obj = object_mask(a) & object_mask(b)
        assert obj.mean() > 0.05
        diff = np.abs(a.astype(int) - b.astype(int)).max(axis=-1)[obj]
        # measured: 35 / 25 / 14 % of the vase's pixels change by more than 2 levels (raw / oiled /
        # varnished: the clearcoat's own smooth reflection is the same with and without)
        assert (diff > 2).mean() > 0.08 and diff.mean() > 0.7, (finish, (diff > 2).mean(), diff.mean())


def _with_grey_fallbacks(src: Path, dst: Path, drop_webp: bool = False) -> None:
    """A copy of a WebP or KTX2 GLB whose PNG fallbacks are flat grey: a viewer that shows the wood read
    the WebP / KTX2. `drop_webp`: also without the texture extension (a viewer must then show the grey)."""
    import io

    from PIL import Image

    from bake.export.gltf import glb_bytes
    from bake.mesh.gltf import read_doc

    doc, binary = read_doc(src)
    binary = bytearray(binary)
    for tex in doc["textures"]:
        png = doc["images"][tex["source"]]
        view = doc["bufferViews"][png["bufferView"]]
        img = Image.open(io.BytesIO(bytes(binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])))
        grey = io.BytesIO()
        Image.new("RGB", img.size, (128, 128, 128) if tex is doc["textures"][0] else (128, 128, 255)).save(grey, "PNG")
        binary += b"\0" * (-len(binary) % 4)
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(grey.getvalue())})
        binary += grey.getvalue()
        png["bufferView"] = len(doc["bufferViews"]) - 1
        if drop_webp:
            tex.pop("extensions")
    if drop_webp:
        doc["extensionsUsed"] = [e for e in doc["extensionsUsed"] if e not in ("EXT_texture_webp", "KHR_texture_basisu")]
    doc["buffers"] = [{"byteLength": len(binary)}]
    dst.write_bytes(glb_bytes(doc, bytes(binary)))


def _vase_in_formats(tmp_path, formats: tuple[str, ...], coded: str) -> dict:
    """The vase baked in each of `formats` (png first) and two copies of the `coded` (webp / ktx2) bake with
    grey PNG fallbacks ("grey": with its extension, "fallback": without), rendered lit by three.js:
    {name: (image, info)}, every render free of console errors and warnings and showing its maps."""
    import trimesh

    outs = {}
    for tf in formats:
        outs[tf] = tmp_path / f"vase_{tf}.glb"
        bake_file(ROOT / "examples" / "vase.obj", outs[tf], BakeOptions(resolution=512, samples=4, finish="oiled",
                                                                        texture_format=tf))
    outs["grey"] = tmp_path / "vase_grey.glb"
    _with_grey_fallbacks(outs[coded], outs["grey"])
    outs["fallback"] = tmp_path / "vase_fallback.glb"
    _with_grey_fallbacks(outs[coded], outs["fallback"], drop_webp=True)
    cam = ext.Camera.framing(trimesh.load(str(outs["png"]), force="mesh").bounds, direction=(1.0, 0.5, 1.2))
    names = [*formats, "grey", "fallback"]
    jobs = [ext.RenderJob(outs[n], kind="glb", size=SIZE, camera=cam, background=(0, 0, 0), lit=True, name=f"vase_{n}")
            for n in names]
    results = dict(zip(names, ext.render_many(jobs, return_info=True,
                                              keep_dir=os.environ.get("WOODBAKE_KEEP_RENDERS") or None)))
    for n, (img, info) in results.items():
        bad = [c for c in info.get("console", []) if c.startswith(("error", "warning", "pageerror"))
               and "GL Driver Message (OpenGL, Performance" not in c]
        assert not bad, (n, bad)
        assert info["meshes"] >= 1 and info["textured"] == info["meshes"] and info["normalMaps"] == info["meshes"]
    return results


def _against_png(results: dict) -> dict:
    """PSNR (dB) of every render against the PNG bake's, over the object."""
    ref = results["png"][0]
    obj = object_mask(ref)
    assert obj.mean() > 0.05
    return {n: psnr(ref, img, obj, peak=255) for n, (img, _) in results.items() if n != "png"}


def test_three_js_reads_the_webp_textures(tmp_path):
    """--texture-format webp: three.js loads the GLB without console errors and shows the WebP images
    (EXT_texture_webp): with grey PNG fallbacks it still matches the PNG bake, and JPEG does too."""
    got = _against_png(_vase_in_formats(tmp_path, ("png", "webp", "jpeg"), "webp"))
    # measured: webp 46.5, jpeg 45.8, grey 46.5 (the WebP shown), fallback 9.6 dB (the grey PNGs shown)
    assert min(got["webp"], got["jpeg"], got["grey"]) >= 35.0 and got["fallback"] < 25.0, got


def test_three_js_reads_the_ktx2_textures(tmp_path):
    """--texture-format ktx2: three.js (KTX2Loader with the Basis transcoder of the three package, served
    from this machine) loads the GLB without console errors as compressed GPU textures, and shows the
    KTX2 images: with grey PNG fallbacks it still matches the PNG bake; without the extension, the grey."""
    results = _vase_in_formats(tmp_path, ("png", "ktx2"), "ktx2")
    for n, (_, info) in results.items():
        # colour, roughness and normal of every mesh are GPU-compressed textures when read from the KTX2
        assert info.get("compressed", 0) == (3 * info["meshes"] if n in ("ktx2", "grey") else 0), (n, info)
    got = _against_png(results)
    # measured: ktx2 and grey 37.2 (the KTX2 shown; ETC1S colour), fallback 9.5 dB (the grey PNGs shown)
    assert min(got["ktx2"], got["grey"]) >= 35.0 and got["fallback"] < 25.0, got
