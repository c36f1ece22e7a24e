"""woodbake's own bakes in a real browser: three.js in Debian's headless Chromium.

The example box and sphere are baked (small: 256 texels, 4 samples) to a GLB and to an
OBJ + MTL + PNG with the same options; the two are one bake (identical textures, geometry and
UVs, checked first). GLTFLoader and OBJLoader + MTLLoader render them unlit with nearest
sampling from two opposite corners, all in one browser launch (`external.render_many`), and:

(a) every object pixel is a colour of the baked texture;
(b) away from edges and seams, each pixel is the texel that a ray cast of the mesh in Python
    hits (`external.expected_colors`): the viewer shows the wood woodbake baked, where it baked it;
(c) the GLB and the OBJ renders agree pixel by pixel.

Set WOODBAKE_KEEP_RENDERS=DIR to keep the screenshots.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

import external as ext
from helpers import object_mask, psnr

from bake.pipeline import bake_file

from bake.options import BakeOptions

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
MESHES = ("box", "sphere")
OPTIONS = dict(resolution=256, samples=4)
SIZE = 256
DIRECTIONS = {"corner": (1.0, 0.8, 1.3), "opposite": (-1.1, -0.7, -1.2)}


def _load(path: Path) -> trimesh.Trimesh:
    loaded = trimesh.load(str(path), process=False)
    return loaded.to_geometry() if isinstance(loaded, trimesh.Scene) else loaded


def _bake_and_render(folder: Path) -> dict:
    """Bake every mesh to GLB and OBJ, render all of them in one browser launch; a JSON-able index."""
    index = {"assets": {}, "renders": []}
    jobs = []
    for name in MESHES:
        for kind in ("glb", "obj"):
            (folder / kind).mkdir(parents=True, exist_ok=True)
            out = folder / kind / f"{name}.{kind}"
            bake_file(ROOT / "examples" / f"{name}.obj", out, BakeOptions(**OPTIONS))
            index["assets"][f"{name}/{kind}"] = str(out)
        bounds = _load(folder / "glb" / f"{name}.glb").bounds
        for view, direction in DIRECTIONS.items():
            cam = ext.Camera.framing(bounds, direction=direction)
            for kind in ("glb", "obj"):
                key = f"{name}/{kind}/{view}"
                jobs.append(ext.RenderJob(index["assets"][f"{name}/{kind}"], kind=kind, size=SIZE, camera=cam,
                                          name=key.replace("/", "_")))
                index["renders"].append({"key": key, "camera": cam.to_json(), "direction": list(direction)})
    results = ext.render_many(jobs, return_info=True, keep_dir=os.environ.get("WOODBAKE_KEEP_RENDERS") or None)
    np.savez(folder / "renders.npz", *[img for img, _ in results])
    for entry, (_, info) in zip(index["renders"], results):
        entry["info"] = {k: info.get(k) for k in ("glRenderer", "meshes", "textured")}
    (folder / "index.json").write_text(json.dumps(index))
    return index


@pytest.fixture(scope="module")
def baked(tmp_path_factory, worker_id):
    """{"assets": {name/kind: path}, "renders": {name/kind/view: (image, camera, info)}}.

    Under pytest-xdist the workers share one bake and one browser launch through the session's
    common temp folder (the first does the work under a lock, the others load it).
    """
    ext.require_node_packages("playwright-core", "three")
    ext.chromium_executable()
    if worker_id == "master":
        folder = tmp_path_factory.mktemp("browser_bake")
        index = _bake_and_render(folder)
    else:
        folder = tmp_path_factory.getbasetemp().parent / "browser_bake_shared"
        with open(tmp_path_factory.getbasetemp().parent / "browser_bake.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (folder / "index.json").exists():
                _bake_and_render(folder)
        index = json.loads((folder / "index.json").read_text())
    with np.load(folder / "renders.npz") as data:
        imgs = [data[f"arr_{i}"] for i in range(len(index["renders"]))]
    renders = {}
    for entry, img in zip(index["renders"], imgs):
        cam = entry["camera"]
        camera = ext.Camera(position=tuple(cam["position"]), target=tuple(cam["target"]), up=tuple(cam["up"]),
                            fov=cam["fov"], near=cam["near"], far=cam["far"])
        renders[entry["key"]] = (img, camera, entry["info"])
    assets = {k: Path(v) for k, v in index["assets"].items()}
    meshes = {k: _load(p) for k, p in assets.items()}
    return {"assets": assets, "meshes": meshes, "renders": renders}


@pytest.mark.parametrize("name", MESHES)
def test_glb_and_obj_are_one_bake(baked, name):
    glb, obj = baked["meshes"][f"{name}/glb"], baked["meshes"][f"{name}/obj"]
    tex_g, tex_o = ext.texture_of(glb), ext.texture_of(obj)
    assert tex_g.shape == (OPTIONS["resolution"],) * 2 + (3,)
    assert np.array_equal(tex_g, tex_o)
    # the same triangles with the same UVs (as sets of corner (position, uv) rows: loaders may reorder)
    def corners(m):
        rows = np.concatenate([m.vertices[m.faces].reshape(-1, 3), m.visual.uv[m.faces].reshape(-1, 2)], axis=1)
        return np.unique(np.round(rows, 5), axis=0)
    assert len(glb.faces) == len(obj.faces)
    a, b = corners(glb), corners(obj)
    assert a.shape == b.shape and np.abs(a - b).max() < 1e-4


def test_webgl_renders_the_textured_bakes(baked):
    for key, (img, _, info) in baked["renders"].items():
        assert info["glRenderer"], (key, info)
        assert info["meshes"] >= 1 and info["textured"] >= 1, (key, info)
        share = object_mask(img).mean()
        assert 0.15 < share < 0.85, (key, share)


def test_object_pixels_are_baked_texture_colours(baked):
    """(a) Unlit + nearest: every object pixel is (within rounding) a texel of the baked texture."""
    for key, (img, _, _) in baked["renders"].items():
        name, kind, _ = key.split("/")
        tex = ext.texture_of(baked["meshes"][f"{name}/{kind}"])
        d = ext.min_texel_distance(img[object_mask(img)], tex)
        assert np.percentile(d, 99.5) <= 3.0, (key, np.percentile(d, [50, 99, 99.5, 100]))



@pytest.mark.parametrize("kind", ["glb", "obj"])
@pytest.mark.parametrize("name", MESHES)
def test_matches_raycast_ground_truth(baked, name, kind):
    """(b) The screenshot's object pixels are the baked texture's colours at the ray-cast hit's UV."""
    mesh = baked["meshes"][f"{name}/{kind}"]
    tex = ext.texture_of(mesh)
    grid = ext.grid_pixels(SIZE, step=4)
    for view in DIRECTIONS:
        img, cam, _ = baked["renders"][f"{name}/{kind}/{view}"]
        _, hit, _, _ = ext.expected_colors(mesh, cam, grid, SIZE, texture=tex)
        mask = object_mask(img)[grid[:, 1], grid[:, 0]]
        assert hit.sum() > 400
        assert (mask != hit).sum() <= max(3, 0.01 * hit.sum()), (view, int((mask != hit).sum()))
        px = ext.interior_pixels(mesh, cam, grid, SIZE)
        assert len(px) > 300, (view, len(px))
        expected, hit, uv, face = ext.expected_colors(mesh, cam, px, SIZE, texture=tex)
        assert hit.all()
        got = img[px[:, 1], px[:, 0]].astype(int)
        exact = np.abs(got - expected.astype(int)).max(axis=1) <= 2
        near = ext.neighbourhood_match(tex, uv, got, tol=2)
        assert near.mean() >= 0.995, (view, near.mean(), px[~near][:5], got[~near][:5], expected[~near][:5])
        assert exact.mean() >= 0.95, (view, exact.mean())
        # sensitive: the texture read upside down (a V flip) does not match
        flipped = uv.copy()
        flipped[:, 1] = 1.0 - flipped[:, 1]
        assert ext.neighbourhood_match(tex, flipped, got, tol=2).mean() < 0.6, view


@pytest.mark.parametrize("name", MESHES)
def test_glb_and_obj_renders_agree(baked, name):
    """(c) GLTFLoader and OBJLoader + MTLLoader show the same bake the same way."""
    for view in DIRECTIONS:
        g = baked["renders"][f"{name}/glb/{view}"][0]
        o = baked["renders"][f"{name}/obj/{view}"][0]
        mg, mo = object_mask(g), object_mask(o)
        union = mg | mo
        assert (mg != mo).sum() <= 0.002 * union.sum(), (view, int((mg != mo).sum()))
        assert psnr(g, o, union, peak=255) >= 40.0, (view, psnr(g, o, union, peak=255))
