"""Shared fixtures: generated specimens and meshes, the optional ../shared data, surface sampling."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared" / "data"


def shared_path(*parts) -> Path:
    """A file in ../shared/data, or skip the test when ../shared is absent."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not available (../shared is absent)")
    return p


def write_png(path: Path, srgb01: np.ndarray) -> Path:
    Image.fromarray(np.clip(np.round(srgb01 * 255), 0, 255).astype(np.uint8), "RGB").save(path)
    return path


@pytest.fixture(scope="session")
def smooth_specimen(tmp_path_factory) -> Path:
    """A smooth, asymmetric 256 x 512 specimen (sRGB PNG): low-frequency patterns, halves differ."""
    h, w = 512, 256
    u = (np.arange(w) + 0.5)[None, :]
    v = (np.arange(h) + 0.5)[::-1, None]   # v up: row 0 is the top, v = h - 0.5 there
    r = 0.5 + 0.3 * np.sin(2 * np.pi * u / 170.0) * np.cos(2 * np.pi * v / 410.0)
    g = 0.45 + 0.25 * np.cos(2 * np.pi * (u + 0.4 * v) / 230.0)
    b = 0.3 + 0.2 * (u / w) + 0.1 * np.sin(2 * np.pi * v / 300.0)
    img = np.stack(np.broadcast_arrays(r, g, b), axis=-1)
    return write_png(tmp_path_factory.mktemp("spec") / "smooth.png", img)


def surface_samples(mesh: trimesh.Trimesh, n: int, seed: int = 0):
    """Random surface points of a UV-mapped trimesh: (points (n,3), uv (n,2), face index (n,))."""
    rng = np.random.default_rng(seed)
    areas = mesh.area_faces
    face = rng.choice(len(mesh.faces), size=n, p=areas / areas.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    bary = np.column_stack([1 - a - b, a, b])
    corners = mesh.faces[face]
    pts = np.einsum("ni,nij->nj", bary, mesh.vertices[corners])
    uv = np.einsum("ni,nij->nj", bary, mesh.visual.uv[corners])
    return pts, uv, face


def texture_lookup(texture_srgb8: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an 8-bit sRGB texture at OBJ-style UVs (v up), in linear light."""
    from contract import srgb_decode

    h, w = texture_srgb8.shape[:2]
    lin = srgb_decode(texture_srgb8.astype(float) / 255.0)
    x = uv[:, 0] * w - 0.5
    y = (1 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0 = np.clip(x0, 0, w - 1).astype(int)
    i1 = np.clip(x0 + 1, 0, w - 1).astype(int)
    j0 = np.clip(y0, 0, h - 1).astype(int)
    j1 = np.clip(y0 + 1, 0, h - 1).astype(int)
    return ((lin[j0, i0] * (1 - fx) + lin[j0, i1] * fx) * (1 - fy) + (lin[j1, i0] * (1 - fx) + lin[j1, i1] * fx) * fy)


def load_baked(path) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A baked GLB/OBJ as (one trimesh mesh with V-up UVs, texture uint8 (H, W, 3))."""
    loaded = trimesh.load(str(path), process=False)
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry()
    mat = loaded.visual.material
    img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
    return loaded, np.asarray(img.convert("RGB"))



RICH_CENTRE_U = 0.45 * 320   # off-centre centre line (px from the left) of `rich_specimen`


def rich_specimen_srgb(h: int = 480, w: int = 320, uc: float = RICH_CENTRE_U) -> np.ndarray:
    """A specimen with detail over its whole width and height (sRGB in [0, 1], row 0 the top):
    several ring periods (23-61 px) across the radius, several along the trunk (53-97 px), halves that
    differ (so eq. 3 blend differs from eq. 2 revolve, and u1 from u2) and a centre line off the middle."""
    u = (np.arange(w) + 0.5)[None, :]
    v = (np.arange(h) + 0.5)[::-1, None]      # v up: row 0 is the top
    d = u - uc
    a = np.abs(d)
    side = np.tanh(d / 12.0)                  # -1 left, +1 right, smooth across the centre line
    r = 0.5 + 0.16 * np.sin(2 * np.pi * a / 37.0) + 0.08 * np.sin(2 * np.pi * v / 53.0 + 0.7) \
        + 0.12 * side * np.sin(2 * np.pi * a / 29.0 + 0.3)
    g = 0.45 + 0.18 * np.sin(2 * np.pi * a / 61.0 + 1.1) * np.cos(2 * np.pi * v / 97.0) + 0.1 * side
    b = 0.32 + 0.12 * np.sin(2 * np.pi * (a + 0.6 * v) / 41.0) + 0.09 * side * np.sin(2 * np.pi * v / 71.0) \
        + 0.06 * np.cos(2 * np.pi * a / 23.0)
    return np.clip(np.stack(np.broadcast_arrays(r, g, b), axis=-1), 0, 1)


@pytest.fixture(scope="session")
def rich_specimen(tmp_path_factory) -> tuple[Path, float]:
    """(sRGB PNG path, centre_u) of `rich_specimen_srgb`: 320 x 480, detail everywhere, asymmetric."""
    return write_png(tmp_path_factory.mktemp("rich") / "rich.png", rich_specimen_srgb()), RICH_CENTRE_U


def two_part_scene(path):
    """Two unit boxes touching at x = 0.5 (world), under a parent node with its own transform."""
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    scene = trimesh.Scene()
    parent = np.eye(4)
    parent[:3, 3] = [0.0, 2.0, 0.0]
    scene.graph.update(frame_from=scene.graph.base_frame, frame_to="rig", matrix=parent)
    tb = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    tb[:3, 3] = [1.0, 0.0, 0.0]
    scene.add_geometry(a, geom_name="left_geom", node_name="left", parent_node_name="rig", transform=np.eye(4))
    scene.add_geometry(b, geom_name="right_geom", node_name="right", parent_node_name="rig", transform=tb)
    path.write_bytes(trimesh.exchange.gltf.export_glb(scene))
    return path
