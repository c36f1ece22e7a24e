"""Headless Phong previews: a CPU rasteriser written with numpy + numba (no GPU, display or EGL).

The pipeline is what a real-time engine does, in software: the scene's triangles in world space
(`scene.gather`), a perspective camera framing the object (`camera`), a z-buffer over 1/w
(`raster.rasterize`), deferred shading with trilinear mip-mapped textures (`shade`, `textures`),
supersampled `ssaa` x `ssaa` per pixel and averaged in linear light (`raster.resolve_srgb`).
Texture alpha is ignored (everything is opaque). Background: neutral light grey `BACKGROUND_SRGB`.

Pure functions: `render`, `turntable`. I/O: `load_scene` (what the shading needs that trimesh drops),
`preview_file` (load with trimesh, write PNG atomically).
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from bake.colour import srgb_to_linear
from bake.errors import UsageError, WoodbakeError
from bake.files import atomic_path
from bake.mesh.gltf import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, read_doc
from bake.preview.camera import VIEWS, bounding_sphere, framing_camera, project, resolve_view
from bake.preview.raster import rasterize, resolve_srgb
from bake.preview.scene import GREY_ALBEDO_SRGB, PREVIEW_KEY, TANGENT_KEY, Geometry, gather
from bake.preview.shade import ScreenArgs, SurfaceArgs, lights, shade

__all__ = [
    "BACKGROUND_SRGB",
    "GREY_ALBEDO_SRGB",
    "VIEWS",
    "load_scene",
    "preview_file",
    "render",
    "turntable",
]

#: Neutral light-grey background (sRGB 8-bit).
BACKGROUND_SRGB = (205, 205, 205)


def _size(size) -> tuple[int, int]:
    if isinstance(size, (int, np.integer)):
        w = h = int(size)
    else:
        w, h = (int(s) for s in size)
    if w < 1 or h < 1:
        raise UsageError(f"preview size must be positive, got {size!r}")
    return w, h


def _render_geometry(geo: Geometry, width: int, height: int, az: float, el: float, ssaa: int) -> np.ndarray:
    centre, radius = bounding_sphere(geo.vertices[geo.used])
    cam = framing_camera(centre, radius, az, el, width, height)
    W, H = width * ssaa, height * ssaa
    pos, sx, sy, iw = project(cam, geo.vertices, W, H)
    depth = np.zeros((H, W), dtype=np.float64)
    tri_id = np.full((H, W), -1, dtype=np.int64)
    rasterize(sx, sy, iw, geo.faces, depth, tri_id)
    tan = geo.tangents[:, :3] @ cam.rot.T      # glTF TANGENT: direction (turned), handedness w
    surface = SurfaceArgs(geo.faces, np.ascontiguousarray(pos), np.ascontiguousarray(geo.normals @ cam.rot.T),
                          np.ascontiguousarray(geo.uvs), np.ascontiguousarray(tan),
                          np.ascontiguousarray(geo.tangents[:, 3]), geo.face_mat)
    bg = srgb_to_linear(np.asarray(BACKGROUND_SRGB) / 255.0, np.float64)
    lin = np.empty((H, W, 3), dtype=np.float32)
    shade(ScreenArgs(tri_id, sx, sy, iw), surface, geo.materials, geo.mips, lights(), bg, lin)
    out = np.empty((height, width, 3), dtype=np.uint8)
    resolve_srgb(lin, ssaa, out)
    return out


def render(
    mesh_or_scene: trimesh.Trimesh | trimesh.Scene,
    size=(800, 800),
    view: str = "3/4",
    azimuth_deg: float | None = None,
    elevation_deg: float | None = None,
    *,
    ssaa: int = 2,
) -> np.ndarray:
    """Render a Phong-lit preview of a mesh or scene; (H, W, 3) uint8 sRGB.

    size: (width, height) or an int for a square. view: a name in `VIEWS` ("3/4" default);
    azimuth_deg / elevation_deg override the view's angles. ssaa: supersampling factor per axis
    (1 = none).
    """
    width, height = _size(size)
    az, el = resolve_view(view, azimuth_deg, elevation_deg)
    ssaa = max(1, int(ssaa))
    return _render_geometry(gather(mesh_or_scene), width, height, az, el, ssaa)


def _grid(n: int) -> tuple[int, int]:
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    return rows, cols


def turntable(mesh_or_scene, n: int, size=(400, 400), *, elevation_deg: float | None = None,
              ssaa: int = 2) -> np.ndarray:
    """Contact sheet of `n` views at evenly spaced azimuths (starting at the 3/4 view).

    Each cell is `size` (width, height); the grid has ceil(sqrt(n)) columns and as many rows as
    needed, row-major, spare cells filled with the background. Returns (rows*H, cols*W, 3) uint8.
    """
    n = int(n)
    if n < 1:
        raise UsageError(f"turntable needs at least one view, got {n}")
    width, height = _size(size)
    az0, el = resolve_view("3/4", None, elevation_deg)
    geo = gather(mesh_or_scene)
    rows, cols = _grid(n)
    sheet = np.empty((rows * height, cols * width, 3), dtype=np.uint8)
    sheet[:] = np.asarray(BACKGROUND_SRGB, dtype=np.uint8)
    for i in range(n):
        r, c = divmod(i, cols)
        img = _render_geometry(geo, width, height, az0 + 360.0 * i / n, el, max(1, int(ssaa)))
        sheet[r * height:(r + 1) * height, c * width:(c + 1) * width] = img
    return sheet


_MAT_PREFIX = "woodbake-preview-material-"


def load_scene(asset_path) -> trimesh.Scene:
    """A GLB / glTF / OBJ as a trimesh scene, with what trimesh drops that the shading uses: a glTF's
    TANGENT (kept as the vertex attribute `TANGENT_KEY`), its normal texture scale and its
    KHR_materials_clearcoat (a dict in each geometry's `metadata[PREVIEW_KEY]`)."""
    asset_path = os.fspath(asset_path)
    suffix = os.path.splitext(asset_path)[1].lower()
    if suffix not in (".glb", ".gltf"):
        return trimesh.load_scene(asset_path)
    doc, binary = read_doc(Path(asset_path))
    extras = []
    for i, mat in enumerate(doc.get("materials", [])):
        coat = (mat.get("extensions") or {}).get("KHR_materials_clearcoat") or {}
        extras.append({"name": mat.get("name"), "normal_scale": float((mat.get("normalTexture") or {}).get("scale", 1.0)),
                       "clearcoat": float(coat.get("clearcoatFactor", 0.0)) if coat else 0.0,
                       "clearcoat_roughness": float(coat.get("clearcoatRoughnessFactor", 0.0)) if coat else 0.0})
        mat["name"] = f"{_MAT_PREFIX}{i}"   # how the trimesh material is told apart (restored below)
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            if "TANGENT" in attrs:
                attrs[TANGENT_KEY] = attrs["TANGENT"]   # trimesh keeps "_" attributes as vertex_attributes
    resolver = trimesh.resolvers.FilePathResolver(asset_path)
    text = json.dumps(doc).encode("utf-8")
    if binary is None:
        scene = trimesh.load_scene(io.BytesIO(text), file_type="gltf", resolver=resolver)
    else:
        text += b" " * (-len(text) % 4)
        binary = binary + b"\0" * (-len(binary) % 4)
        body = (struct.pack("<II", len(text), CHUNK_JSON) + text + struct.pack("<II", len(binary), CHUNK_BIN) + binary)
        scene = trimesh.load_scene(io.BytesIO(struct.pack("<III", GLB_MAGIC, 2, 12 + len(body)) + body),
                                   file_type="glb", resolver=resolver)
    for geom in scene.geometry.values():
        mat = getattr(getattr(geom, "visual", None), "material", None)
        name = getattr(mat, "name", None)
        if isinstance(name, str) and name.startswith(_MAT_PREFIX):
            extra = extras[int(name[len(_MAT_PREFIX):])]
            mat.name = extra["name"]
            geom.metadata[PREVIEW_KEY] = extra   # metadata survives Scene.dump's copies; material attributes do not
    return scene


def preview_file(asset_path, out_png, size=800, turntable: int = 0) -> None:
    """Load a GLB / glTF / OBJ (with its .mtl and textures) and write a PNG preview atomically.

    turntable=0 renders the 3/4 view at `size`; turntable=n > 0 writes a contact sheet of n
    views, each cell `size`.
    """
    asset_path = os.fspath(asset_path)
    if not os.path.isfile(asset_path):
        raise WoodbakeError(f"cannot preview {asset_path}: no such file")
    try:
        scene = load_scene(asset_path)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise WoodbakeError(f"cannot preview {asset_path}: trimesh could not load it ({exc})") from exc
    if turntable and int(turntable) > 0:
        image = _turntable(scene, int(turntable), size)
    else:
        image = render(scene, size=size)
    with atomic_path(out_png) as tmp:
        Image.fromarray(image, mode="RGB").save(tmp, format="PNG")


_turntable = turntable
