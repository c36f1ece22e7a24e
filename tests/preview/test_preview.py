"""Tests of the headless Phong preview renderer (bake.preview.render).

Every asset is generated here with trimesh; nothing outside the test's temporary folder is read.
Renders are small (<= 200 px) to keep the suite fast; numba kernels are cached after the
first run.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import hue_chroma, linear8, preview_mask

from bake.errors import UsageError, WoodbakeError
from bake.preview.camera import VIEWS
from bake.preview.render import BACKGROUND_SRGB, preview_file, render, turntable
from bake.preview.textures import build_textures

BG = np.asarray(BACKGROUND_SRGB, dtype=np.int16)


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def uv_sphere(nlat: int = 48, nlon: int = 96, radius: float = 1.0):
    """Vertices, V-up UVs and faces of a UV sphere: u = longitude / 360 (0 at +Z, growing
    towards +X), v = 1 at the north pole (+Y), 0 at the south pole."""
    th = np.linspace(0.0, np.pi, nlat + 1)
    ph = np.linspace(0.0, 2.0 * np.pi, nlon + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    v = radius * np.stack([np.sin(T) * np.sin(P), np.cos(T), np.sin(T) * np.cos(P)], -1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), 1.0 - T / np.pi], -1).reshape(-1, 2)
    idx = np.arange((nlat + 1) * (nlon + 1)).reshape(nlat + 1, nlon + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    # drop the degenerate triangles at the poles
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    return v, uv, f


def textured(vertices, uv, faces, image: np.ndarray, simple: bool = False) -> trimesh.Trimesh:
    pil = Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8))
    if simple:
        mat = trimesh.visual.material.SimpleMaterial(image=pil)
    else:
        mat = trimesh.visual.material.PBRMaterial(baseColorTexture=pil)
    return trimesh.Trimesh(vertices, faces, visual=trimesh.visual.TextureVisuals(uv=uv, material=mat), process=False)


def halves_lr(h=64, w=128, left=(255, 0, 0), right=(0, 0, 255)) -> np.ndarray:
    """u < 0.5 one colour, u >= 0.5 the other."""
    img = np.zeros((h, w, 3), np.uint8)
    img[:, : w // 2] = left
    img[:, w // 2 :] = right
    return img


def halves_tb(h=64, w=128, top=(255, 0, 0), bottom=(0, 0, 255)) -> np.ndarray:
    """Image top rows (v > 0.5) one colour, bottom rows (v < 0.5) the other."""
    img = np.zeros((h, w, 3), np.uint8)
    img[: h // 2] = top
    img[h // 2 :] = bottom
    return img


def hue_distance(h, ref):
    d = np.abs(h - ref) % 360.0
    return np.minimum(d, 360.0 - d)


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere()


# ---------------------------------------------------------------------------------------------
# render: framing, colours, orientation
# ---------------------------------------------------------------------------------------------


def test_render_shape_dtype_and_framing(sphere):
    img = render(textured(*sphere, halves_lr()), size=(160, 120))
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    share = preview_mask(img).mean()
    assert 0.15 <= share <= 0.70, share
    # the background is the neutral light grey and the corners are background
    assert (img[0, 0] == BG).all() and (img[-1, -1] == BG).all()
    # the object is centred: its pixel centroid is near the image centre
    ys, xs = np.nonzero(preview_mask(img))
    assert abs(xs.mean() - 80) < 8 and abs(ys.mean() - 60) < 8


def test_framing_is_sensible_for_a_box_too():
    img = render(trimesh.creation.box(extents=(2.0, 0.5, 1.0)), size=128)
    share = preview_mask(img).mean()
    assert 0.10 <= share <= 0.70, share


def test_red_blue_texture_gives_red_or_blue_never_green(sphere):
    img = render(textured(*sphere, halves_lr()), size=160)
    lin = linear8(img)[preview_mask(img)]
    hue, chroma = hue_chroma(lin)
    coloured = chroma > 0.02
    assert coloured.mean() > 0.9
    h = hue[coloured]
    red = hue_distance(h, 0.0) < 10
    blue = hue_distance(h, 240.0) < 10
    purple = (h > 240) & (h < 360)  # red/blue filtered at the seam between the halves
    assert red.mean() > 0.2 and blue.mean() > 0.05  # both halves are visible at the 3/4 view
    assert (red | blue | purple).all()
    assert not ((h > 60) & (h < 180)).any()  # nothing green-ish or yellow-green or cyan
    rgb = img[preview_mask(img)].astype(int)
    assert not ((rgb[:, 1] > rgb[:, 0] + 2) & (rgb[:, 1] > rgb[:, 2] + 2)).any()


def test_uniform_texture_chroma_matches_up_to_shading(sphere):
    colour = (200, 120, 40)
    img = render(textured(*sphere, np.full((16, 16, 3), colour, np.uint8)), size=160)
    mask = preview_mask(img)
    lin = linear8(img)[mask]
    hue, chroma = hue_chroma(lin)
    ref_hue, _ = hue_chroma(linear8(np.asarray([colour], np.uint8))[0])
    ok = chroma > 0.03
    assert ok.mean() > 0.9
    assert np.median(hue_distance(hue[ok], ref_hue)) < 1.5
    assert np.percentile(hue_distance(hue[ok], ref_hue), 95) < 4.0
    # diffuse shading scales the albedo: away from highlights the linear channel ratios match
    ref = linear8(np.asarray([colour], np.uint8))[0]
    diffuse_only = lin[(lin.min(axis=1) < 0.01) & ok]  # no specular white added
    assert len(diffuse_only) > 50
    ratio = diffuse_only[:, 1] / diffuse_only[:, 0]
    assert abs(np.median(ratio) - ref[1] / ref[0]) < 0.03
    # it is lit: brightness varies across the sphere (diffuse falloff + highlight)
    lum = lin.mean(axis=1)
    assert np.percentile(lum, 95) > 2.0 * np.percentile(lum, 5)


def _red_blue(img: np.ndarray):
    """The object's clearly red and clearly blue pixels (linear light, one channel 3 x the other)."""
    lin = linear8(img)
    mask = preview_mask(img)
    return mask & (lin[..., 0] > 3 * lin[..., 2]), mask & (lin[..., 2] > 3 * lin[..., 0])


def test_texture_orientation_v_up_and_not_mirrored(sphere):
    # image top rows (v near 1) red -> north pole (+Y, image top) red
    red, blue = _red_blue(render(textured(*sphere, halves_tb()), size=160, view="front"))
    assert red.sum() > 500 and blue.sum() > 500
    assert np.nonzero(red)[0].mean() < np.nonzero(blue)[0].mean() - 20
    # u in [0, 0.5) red: from the front, u grows to the right (towards +X), so red is right of
    # centre and blue (u near 1, i.e. just below 0 after wrapping) is left of it
    red, blue = _red_blue(render(textured(*sphere, halves_lr()), size=160, view="front"))
    assert np.nonzero(red)[1].mean() > 80 + 10
    assert np.nonzero(blue)[1].mean() < 80 - 10


def test_untextured_mesh_renders_grey():
    img = render(trimesh.creation.icosphere(subdivisions=3), size=128)
    mask = preview_mask(img)
    assert 0.15 <= mask.mean() <= 0.70
    rgb = img[mask].astype(int)
    assert (rgb.max(axis=1) - rgb.min(axis=1) <= 1).all()
    # shaded, not flat: lit and unlit sides differ
    assert rgb[:, 0].max() - rgb[:, 0].min() > 60


def test_pbr_base_color_factor_multiplies_the_texture(sphere):
    v, uv, f = sphere
    mesh = textured(v, uv, f, np.full((8, 8, 3), 255, np.uint8))
    mesh.visual.material.baseColorFactor = (1.0, 0.5, 0.0, 1.0)  # linear, as in glTF
    img = render(mesh, size=96)
    hue, chroma = hue_chroma(linear8(img)[preview_mask(img)])
    ok = chroma > 0.03
    assert ok.mean() > 0.9
    assert np.median(hue_distance(hue[ok], 30.0)) < 1.5  # linear (1, 0.5, 0) has hue 30


def test_two_sided_lighting_and_inverted_normals():
    ball = trimesh.creation.icosphere(subdivisions=3)
    inside_out = ball.copy()
    inside_out.invert()  # reversed winding and normals
    a = render(ball, size=96)
    b = render(inside_out, size=96)
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 2
    # an open sheet seen from below shows its back lit like a front (not ambient-only black)
    v, uv, f = quad_grid(4)
    sheet = trimesh.Trimesh(v, f, process=False)
    flipped = sheet.copy()
    flipped.invert()
    under = render(sheet, size=64, azimuth_deg=0.0, elevation_deg=-35.0)
    under_flipped = render(flipped, size=64, azimuth_deg=0.0, elevation_deg=-35.0)
    assert preview_mask(under).mean() > 0.05
    assert np.abs(under.astype(int) - under_flipped.astype(int)).max() <= 2


def test_simple_material_texture_is_used(sphere):
    img = render(textured(*sphere, halves_lr(), simple=True), size=96)
    rgb = img[preview_mask(img)].astype(int)
    assert ((rgb[:, 0] > rgb[:, 1] + 40) | (rgb[:, 2] > rgb[:, 1] + 40)).mean() > 0.9


def test_no_holes_in_a_closed_mesh(sphere):
    # a closed sphere's silhouette is a filled disc: no background pixel inside it
    img = render(textured(*sphere, np.full((4, 4, 3), 90, np.uint8)), size=200, ssaa=1)
    mask = preview_mask(img, tol=0)
    for row in np.nonzero(mask.any(axis=1))[0]:
        xs = np.nonzero(mask[row])[0]
        assert mask[row, xs.min() : xs.max() + 1].all(), f"hole in row {row}"


def test_invalid_and_unreferenced_vertices_are_ignored():
    ball = trimesh.creation.icosphere(subdivisions=2)
    v = np.vstack([ball.vertices, [[np.nan, 0.0, 0.0], [1e6, 1e6, 1e6]]])
    f = np.vstack([ball.faces, [[0, 1, len(v) - 2]]])
    messy = trimesh.Trimesh(v, f, process=False)
    assert (render(messy, size=64) == render(ball, size=64)).all()


# ---------------------------------------------------------------------------------------------
# texture filtering, perspective correctness
# ---------------------------------------------------------------------------------------------


def quad_grid(n: int, uv_scale: float = 1.0):
    """A 2x2 square in the XZ plane (facing +Y) as an n x n grid of quads, UVs over [0, s]^2."""
    t = np.linspace(-1.0, 1.0, n + 1)
    X, Z = np.meshgrid(t, t, indexing="xy")
    v = np.stack([X, np.zeros_like(X), Z], -1).reshape(-1, 3)
    uv = np.stack([(X + 1) / 2, (1 - Z) / 2], -1).reshape(-1, 2) * uv_scale
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    f = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return v, uv, f


def test_minified_fine_checker_averages_in_linear_light():
    # 1-texel black/white checker seen from afar: mip-mapping gives a smooth mean of linear
    # 0.5 (sRGB 188), not aliasing and not the sRGB-space mean (128)
    chk = ((np.add.outer(np.arange(1024), np.arange(1024)) % 2) * 255).astype(np.uint8)
    chk = np.repeat(chk[:, :, None], 3, axis=2)
    v, uv, f = quad_grid(1)
    kw = dict(size=96, azimuth_deg=0.0, elevation_deg=60.0)
    got = render(textured(v, uv, f, chk), **kw)
    flat_linear_half = render(textured(v, uv, f, np.full((4, 4, 3), 188, np.uint8)), **kw)
    flat_srgb_half = render(textured(v, uv, f, np.full((4, 4, 3), 128, np.uint8)), **kw)
    inner = preview_mask(flat_linear_half)
    inner[:, :] = inner & np.roll(inner, 2, 0) & np.roll(inner, -2, 0) & np.roll(inner, 2, 1) & np.roll(inner, -2, 1)
    assert inner.sum() > 1000
    g = got[inner].astype(float)
    assert g.std() < 3.0  # no aliasing pattern
    assert np.abs(g - flat_linear_half[inner]).mean() < 3.0
    assert np.abs(g - flat_srgb_half[inner]).mean() > 30.0


def test_mip_pyramid_is_box_filtered_in_linear_light():
    img = np.zeros((4, 6, 3), np.uint8)
    img[:, ::2] = 255
    mips = build_textures([img])
    assert mips.count[0] == 3  # 4x6 -> 2x3 -> 1x1
    assert (mips.width[0, 1], mips.height[0, 1]) == (3, 2)
    off = mips.offset[0, 1]
    lvl1 = mips.texels[off : off + 6]
    assert np.allclose(lvl1, 0.5, atol=1e-6)  # mean of linear 1 and 0
    off = mips.offset[0, 2]
    assert np.allclose(mips.texels[off], 0.5, atol=1e-6)


def test_perspective_correct_uv_interpolation():
    # a steep plane made of 2 triangles must look like the same plane made of 32x32 quads
    # (affine UV interpolation would bend the stripes along the diagonal)
    w = 256
    img = np.zeros((w, w, 3), np.uint8)
    img[:, :] = (30, 30, 200)
    for k in range(0, w, 32):
        img[:, k : k + 10] = (230, 40, 30)
        img[k : k + 10, :] = (40, 200, 40)
    kw = dict(size=128, azimuth_deg=30.0, elevation_deg=25.0)
    coarse = render(textured(*quad_grid(1), img), **kw)
    fine = render(textured(*quad_grid(32), img), **kw)
    diff = np.abs(coarse.astype(int) - fine.astype(int)).max(axis=2)
    assert preview_mask(fine).mean() > 0.1
    assert (diff > 24).mean() < 0.002, (diff > 24).mean()


# ---------------------------------------------------------------------------------------------
# scenes, views, turntable
# ---------------------------------------------------------------------------------------------


def test_scene_node_transforms_are_applied(sphere):
    mesh = textured(*sphere, halves_lr())
    other = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    tf = trimesh.transformations.translation_matrix((3.0, 0.5, 0.0)) @ trimesh.transformations.rotation_matrix(0.6, (0, 1, 0))
    scene = trimesh.Scene()
    scene.add_geometry(mesh, node_name="ball")
    scene.add_geometry(other, node_name="box", transform=tf)
    moved = other.copy()
    moved.apply_transform(tf)
    img_scene = render(scene, size=128)
    img_meshes = render(trimesh.Scene([mesh, moved]), size=128)
    assert np.abs(img_scene.astype(int) - img_meshes.astype(int)).max() <= 1
    # both objects are there: grey box pixels and red/blue ball pixels
    rgb = img_scene[preview_mask(img_scene)].astype(int)
    assert ((rgb.max(axis=1) - rgb.min(axis=1)) <= 1).sum() > 200
    assert (rgb[:, 0] > rgb[:, 1] + 40).sum() > 200


def test_views_and_angles(sphere):
    mesh = textured(*sphere, halves_lr())
    a = render(mesh, size=64)
    b = render(mesh, size=64, azimuth_deg=220.0)
    assert np.abs(a.astype(int) - b.astype(int)).max() > 50
    assert (render(mesh, size=64, view="3/4", azimuth_deg=40.0, elevation_deg=28.0) == a).all()
    for view in VIEWS:
        assert preview_mask(render(mesh, size=48, view=view)).mean() > 0.15
    with pytest.raises(UsageError):
        render(mesh, size=48, view="isometric-ish")
    with pytest.raises(WoodbakeError):
        render(trimesh.Scene(), size=48)


def test_turntable_grid_shape_and_distinct_views(sphere):
    mesh = textured(*sphere, halves_lr())
    sheet = turntable(mesh, 5, (40, 30))
    assert sheet.shape == (2 * 30, 3 * 40, 3) and sheet.dtype == np.uint8
    cells = [sheet[r * 30 : (r + 1) * 30, c * 40 : (c + 1) * 40] for r in range(2) for c in range(3)]
    assert (cells[5] == BG).all()  # spare cell is background
    assert all(preview_mask(c).mean() > 0.15 for c in cells[:5])
    assert np.abs(cells[0].astype(int) - cells[2].astype(int)).max() > 50
    assert (cells[0] == render(mesh, size=(40, 30))).all()  # first view is the 3/4 view
    assert turntable(mesh, 4, 16).shape == (32, 32, 3)
    assert turntable(mesh, 1, 16).shape == (16, 16, 3)


# ---------------------------------------------------------------------------------------------
# preview_file round trips
# ---------------------------------------------------------------------------------------------


def _assert_red_blue_preview(png, size):
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape == (size, size, 3)
    mask = preview_mask(img)
    assert 0.15 <= mask.mean() <= 0.70
    rgb = img[mask].astype(int)
    red = (rgb[:, 0] > rgb[:, 1] + 40).mean()
    blue = (rgb[:, 2] > rgb[:, 1] + 40).mean()
    assert red > 0.2 and blue > 0.05 and red + blue > 0.9
    return img


def test_preview_file_glb_round_trip(tmp_path, sphere):
    mesh = textured(*sphere, halves_lr())
    glb = tmp_path / "ball.glb"
    mesh.export(glb)
    out = tmp_path / "ball.png"
    preview_file(glb, out, size=96)
    img = _assert_red_blue_preview(out, 96)
    # the file render matches the in-memory render
    assert np.abs(img.astype(int) - render(mesh, size=96).astype(int)).mean() < 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.glb", "ball.png"]  # no temp left


def test_preview_file_obj_round_trip(tmp_path, sphere):
    mesh = textured(*sphere, halves_lr())
    obj = tmp_path / "ball.obj"
    mesh.export(obj)
    assert any(p.suffix == ".mtl" for p in tmp_path.iterdir())
    assert any(p.suffix == ".png" for p in tmp_path.iterdir())
    out = tmp_path / "preview.png"
    preview_file(obj, out, size=96)
    _assert_red_blue_preview(out, 96)


def test_preview_file_turntable_and_errors(tmp_path, sphere):
    glb = tmp_path / "ball.glb"
    textured(*sphere, halves_lr()).export(glb)
    out = tmp_path / "sheet.png"
    preview_file(glb, out, size=32, turntable=6)
    assert np.asarray(Image.open(out)).shape == (64, 96, 3)
    with pytest.raises(WoodbakeError):
        preview_file(tmp_path / "missing.glb", tmp_path / "x.png", size=32)
    with pytest.raises(WoodbakeError):
        preview_file(glb, tmp_path / "no_such_dir" / "x.png", size=32)
    assert not (tmp_path / "x.png").exists()


# ---------------------------------------------------------------------------------------------
# speed
# ---------------------------------------------------------------------------------------------


def test_800px_render_of_20k_triangles_is_fast():
    v, uv, f = uv_sphere(nlat=100, nlon=101)
    assert 19_000 <= len(f) <= 21_000
    rng = np.random.default_rng(1)
    mesh = textured(v, uv, f, rng.integers(0, 256, (1024, 1024, 3), dtype=np.uint8))
    render(mesh, size=64)  # warm-up (numba JIT / cache load)
    walls, cpus = [], []
    for _ in range(2):
        t0, c0 = time.perf_counter(), time.process_time()
        img = render(mesh, size=(800, 800))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    assert img.shape == (800, 800, 3)
    # wall time is the target; CPU time (all threads) is the load-independent fallback when
    # other jobs share the machine's cores
    assert min(walls) < 2.0 or min(cpus) < 2.0, (
        f"800x800 render of {len(f)} triangles took {min(walls):.2f} s wall, {min(cpus):.2f} s CPU"
    )
