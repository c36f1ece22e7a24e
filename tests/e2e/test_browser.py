"""Exports rendered by three.js in a real browser (Debian's headless Chromium).

GLTFLoader loads the GLB, OBJLoader + MTLLoader the OBJ/MTL/PNG; both are
rendered unlit with nearest texture sampling from the same fixed cameras, so
every object pixel should be one texel of the texture.  Checks:

(a) object pixels are texture colours;
(b) the GLB and the OBJ render agree pixel by pixel;
(c) at many screen pixels, the colour matches a ground truth computed in
    Python by ray-casting the mesh and sampling the texture at the hit's UV.

For now the assets are a trimesh-made textured box; the helpers take any
asset path (e.g. woodbake's own bakes).  Set WOODBAKE_KEEP_RENDERS=DIR to
keep the screenshots.
"""

import fcntl
import json
import os

import numpy as np
import pytest

import external as ext
from helpers import object_mask, psnr

pytestmark = pytest.mark.browser

SIZE = 256
CAMERAS = {
    # sees +x (red), +y (horizontal gradient), +z (checker)
    "front": ext.Camera(position=(1.6, 1.25, 2.1)),
    # sees -x (green), -y (blue), -z (vertical gradient)
    "back": ext.Camera(position=(-1.6, -1.25, -2.1)),
    # orthographic, from a different side, to cover the orthographic path
    "ortho": ext.Camera(position=(-2.0, 1.5, 2.5), half_height=0.95),
}


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    """The textured box and its GLB and OBJ(+MTL+PNG) exports, in separate folders."""
    mesh = ext.textured_box()
    root = tmp_path_factory.mktemp("browser_assets")
    (root / "glb").mkdir()
    (root / "obj").mkdir()
    glb = root / "glb" / "box.glb"
    obj = root / "obj" / "box.obj"
    mesh.export(glb)
    mesh.export(obj)
    assert any((root / "obj").glob("*.mtl")) and any((root / "obj").glob("*.png"))
    # The box without its +z side: from the "front" camera its inside shows,
    # seen from behind, so back-face culling decides what is visible.
    open_box = ext.textured_box()
    open_box.update_faces(open_box.face_normals[:, 2] < 0.5)
    (root / "open").mkdir()
    open_glb = root / "open" / "open_box.glb"
    open_box.export(open_glb)
    return {"mesh": mesh, "texture": ext.make_test_texture(), "glb": glb, "obj": obj,
            "open_mesh": open_box, "open_glb": open_glb}


def _render_all(box):
    keys, jobs = [], []
    for name, cam in CAMERAS.items():
        for kind in ("glb", "obj"):
            keys.append((kind, name))
            jobs.append(ext.RenderJob(box[kind], kind=kind, size=SIZE, camera=cam,
                                      name=f"box_{kind}_{name}"))
    for side in ("front", "double"):
        keys.append(("open", side))
        jobs.append(ext.RenderJob(box["open_glb"], size=SIZE, camera=CAMERAS["front"], side=side,
                                  name=f"open_box_{side}"))
    results = ext.render_many(jobs, return_info=True,
                              keep_dir=os.environ.get("WOODBAKE_KEEP_RENDERS") or None)
    return keys, results


@pytest.fixture(scope="module")
def renders(box, tmp_path_factory, worker_id):
    """{(kind, camera name): (image, page info)}, all rendered in one browser launch.

    Under pytest-xdist the workers share one launch: the first renders and
    leaves the results in the session's common temp folder, the others wait
    on a lock and load them (the assets are deterministic).
    """
    ext.require_node_packages("playwright-core", "three")
    ext.chromium_executable()
    if worker_id == "master":
        keys, results = _render_all(box)
        return dict(zip(keys, results))
    shared = tmp_path_factory.getbasetemp().parent
    cache, meta = shared / "browser_renders.npz", shared / "browser_renders.json"
    with open(shared / "browser_renders.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not meta.exists():
            keys, results = _render_all(box)
            np.savez(cache, *[img for img, _ in results])
            meta.write_text(json.dumps({"keys": keys, "infos": [info for _, info in results]}))
    m = json.loads(meta.read_text())
    with np.load(cache) as data:
        imgs = [data[f"arr_{i}"] for i in range(len(m["keys"]))]
    return {tuple(k): (img, info) for k, img, info in zip(m["keys"], imgs, m["infos"])}


def test_webgl_runs_and_loads_textured_meshes(renders):
    for key, (img, info) in renders.items():
        assert info["glRenderer"], info
        assert img.shape == (SIZE, SIZE, 3), key
        assert info["meshes"] >= 1 and info["textured"] >= 1, (key, info)
        frac = object_mask(img).mean()
        assert 0.1 < frac < 0.9, (key, frac)  # the box is on screen, not the whole screen


def test_object_pixels_are_texture_colours(renders, box):
    """(a) Unlit + nearest sampling: every object pixel is (within rounding) a texel colour."""
    for key, (img, _) in renders.items():
        mask = object_mask(img)
        d = ext.min_texel_distance(img[mask], box["texture"])
        assert np.percentile(d, 99.5) <= 3.0, (key, np.percentile(d, [50, 99, 99.5, 100]))
        assert d.max() <= 12.0, (key, d.max())


def test_glb_and_obj_renders_agree(renders):
    """(b) The same textured mesh through GLTFLoader and through OBJLoader+MTLLoader."""
    for name in CAMERAS:
        g, _ = renders[("glb", name)]
        o, _ = renders[("obj", name)]
        mg, mo = object_mask(g), object_mask(o)
        union = mg | mo
        assert (mg != mo).sum() <= 0.002 * union.sum(), (name, int((mg != mo).sum()))
        p = psnr(g, o, union, peak=255)
        assert p >= 40.0, (name, p)



@pytest.mark.parametrize("kind", ["glb", "obj"])
@pytest.mark.parametrize("cam_name", list(CAMERAS))
def test_matches_raycast_ground_truth(renders, box, kind, cam_name):
    """(c) Colours at screen pixels == texture sampled at the ray-cast hit's UV (V up)."""
    img, _ = renders[(kind, cam_name)]
    cam, mesh, tex = CAMERAS[cam_name], box["mesh"], box["texture"]
    grid = ext.grid_pixels(SIZE, step=4)

    # Silhouette: the ray cast and the rasteriser agree on which pixels are object.
    _, hit, _, _ = ext.expected_colors(mesh, cam, grid, SIZE)
    mask = object_mask(img)[grid[:, 1], grid[:, 0]]
    assert hit.sum() > 200
    assert (mask != hit).sum() <= max(3, 0.01 * hit.sum()), int((mask != hit).sum())

    # Colours, away from face edges and silhouettes.
    px = ext.interior_pixels(mesh, cam, grid, SIZE)
    assert len(px) > 150
    expected, hit, uv, face = ext.expected_colors(mesh, cam, px, SIZE, texture=tex)
    assert hit.all()
    assert len(np.unique(face)) >= 5  # three box sides, two triangles each (some may hide)
    got = img[px[:, 1], px[:, 0]].astype(int)
    exact = np.abs(got - expected.astype(int)).max(axis=1) <= 2
    near = ext.neighbourhood_match(tex, uv, got, tol=2)
    assert near.all(), (px[~near][:5], uv[~near][:5], got[~near][:5], expected[~near][:5])
    assert exact.mean() >= 0.97, exact.mean()

    # The check is sensitive: a V flip (row = v * H) would not pass.
    flipped = uv.copy()
    flipped[:, 1] = 1.0 - flipped[:, 1]
    assert ext.neighbourhood_match(tex, flipped, got, tol=2).mean() < 0.5


def test_render_in_browser_white_background_non_square(box):
    """The one-asset helper, with a white background and a non-square canvas."""
    img = ext.render_in_browser(box["glb"], size=(200, 120), camera=CAMERAS["front"],
                                background=(255, 255, 255))
    assert img.shape == (120, 200, 3)
    assert (img[0, 0] == 255).all() and (img[-1, -1] == 255).all()
    mask = object_mask(img, background=(255, 255, 255))
    assert 0.1 < mask.mean() < 0.9
    d = ext.min_texel_distance(img[mask], box["texture"])
    assert np.percentile(d, 99.5) <= 3.0
    grid = ext.grid_pixels((200, 120), step=4)
    px = ext.interior_pixels(box["mesh"], CAMERAS["front"], grid, (200, 120))
    expected, hit, uv, _ = ext.expected_colors(box["mesh"], CAMERAS["front"], px, (200, 120))
    got = img[px[:, 1], px[:, 0]].astype(int)
    assert ext.neighbourhood_match(box["texture"], uv, got, tol=2).all()


@pytest.mark.parametrize("side", ["front", "double"])
def test_back_face_culling_matches_raycast(renders, box, side):
    """An open box: the ray cast's face culling ('front'/'double') is the renderer's."""
    img, _ = renders[("open", side)]
    cam, mesh, tex = CAMERAS["front"], box["open_mesh"], box["texture"]
    grid = ext.grid_pixels(SIZE, step=4)
    _, hit, _, face = ext.expected_colors(mesh, cam, grid, SIZE, side=side)
    mask = object_mask(img)[grid[:, 1], grid[:, 0]]
    assert (mask != hit).sum() <= max(3, 0.01 * hit.sum()), int((mask != hit).sum())
    px = ext.interior_pixels(mesh, cam, grid, SIZE, side=side)
    expected, hit, uv, face = ext.expected_colors(mesh, cam, px, SIZE, side=side)
    got = img[px[:, 1], px[:, 0]].astype(int)
    assert ext.neighbourhood_match(tex, uv, got, tol=2).all()
    # Culled: the inner (back) sides of -x/-y/-z are hidden, so fewer object pixels.
    other = "double" if side == "front" else "front"
    n_self = object_mask(img).sum()
    n_other = object_mask(renders[("open", other)][0]).sum()
    assert (n_self < n_other) == (side == "front")
