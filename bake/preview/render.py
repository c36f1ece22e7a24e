"""Headless Phong preview renderer: a CPU rasteriser written with numpy + numba.

No GPU, display or EGL is needed. The pipeline is what a real-time engine does, in software:

* geometry: every `trimesh.Trimesh` of a mesh or scene (scene node transforms applied);
* camera: perspective (vertical field of view `FOV_Y_DEG`), placed at an azimuth/elevation
  around the centre of the object's bounding sphere at the distance that makes the sphere
  fill `FRAME_FILL` of the half-frame; +Y is up, azimuth 0 looks at the +Z (glTF "front")
  side, positive azimuth moves the camera towards +X;
* visibility: a z-buffer over 1/w, no back-face culling (open meshes show their inside);
* interpolation: perspective-correct barycentrics for UVs, normals and positions;
* texturing: the base colour texture (`PBRMaterial.baseColorTexture` times `baseColorFactor`,
  or `SimpleMaterial.image`) is decoded sRGB -> linear, a mip pyramid is built in linear light
  with a box (area) filter, and each pixel samples it trilinearly with the level of detail
  log2(max |dUV/dx|, |dUV/dy|) in texels, the screen-space UV derivatives being computed
  analytically from the triangle's perspective-correct interpolation; wrap mode REPEAT;
* lighting (linear light): Phong reflection model with Blinn's half vector: ambient + diffuse
  + modest white specular (shininess 32) from a key light and a weaker fill light, both fixed
  relative to the camera; two-sided (normals are turned towards the viewer);
* PBR maps (a glTF material's, issue 15): the `normalTexture` (tangent space, decoded against the
  file's TANGENT attribute, else tangents from the UVs as the bake makes them: n = x T + y B + z N,
  B = cross(N, T) w, x and y times the texture's scale) perturbs the shading normal; the
  `metallicRoughnessTexture`'s G times `roughnessFactor` sets the specular lobe: Blinn-Phong with
  the exponent of GGX's width, n = 2 / alpha^2 - 2 (alpha = roughness^2, at least `MIN_ALPHA`: the
  lights are not points), normalised as (n + 8) / (32 + 8), so n = 32 is the old lobe;
  `KHR_materials_clearcoat` adds a second lobe of its own roughness on the geometric normal (the
  glTF rule without a clearcoat normal map). Metallic, anisotropy and occlusion are not shaded. A
  material without a metallicRoughnessTexture keeps the old lobe and one without a normal map the
  interpolated normal, so a colour-only bake renders as before, bit for bit;
* output: supersampled `ssaa` x `ssaa` per pixel, averaged in linear light, encoded to sRGB.

Untextured meshes (no texture image or no UVs) use a neutral grey material; texture alpha is
ignored (everything is opaque). Background: neutral light grey `BACKGROUND_SRGB`.

Pure functions: `render`, `turntable`. I/O: `preview_file` (load with trimesh, write PNG
atomically).
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from numba import njit, prange
from PIL import Image

from bake.colour import srgb8_decode_table, srgb_to_linear
from bake.errors import UsageError, WoodbakeError
from bake.files import atomic_path
from bake.mesh.gltf import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, read_doc
from bake.texture.pbr import vertex_tangents

__all__ = [
    "BACKGROUND_SRGB",
    "GREY_ALBEDO_SRGB",
    "VIEWS",
    "load_scene",
    "preview_file",
    "render",
    "turntable",
]

# ---------------------------------------------------------------------------------------------
# Look: camera, lights, material constants
# ---------------------------------------------------------------------------------------------

#: Named views: (azimuth_deg, elevation_deg). "3/4" is the default preview view.
VIEWS: dict[str, tuple[float, float]] = {
    "3/4": (40.0, 28.0),
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "right": (90.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
}
FOV_Y_DEG = 30.0
#: Radius of the bounding sphere's silhouette as a fraction of the smaller half-frame.
FRAME_FILL = 0.9
#: Neutral light-grey background (sRGB 8-bit).
BACKGROUND_SRGB = (205, 205, 205)
#: Albedo of untextured meshes (sRGB 8-bit; converted to linear for shading).
GREY_ALBEDO_SRGB = (150, 150, 150)

AMBIENT = 0.14
SHININESS = 32.0
#: Narrowest specular lobe shaded (GGX alpha): the key and fill lights stand for small area lights,
#: so a mirror-like clearcoat shows a glint a few pixels wide rather than a sub-pixel spark.
MIN_ALPHA = 0.1
#: Specular weight of a clearcoat lobe relative to the light's specular (a dielectric coat, as the base).
CLEARCOAT_SPECULAR = 1.0
# Directions *towards* the light in camera space (x right, y up, z towards the viewer).
KEY_DIR = (-0.45, 0.65, 0.62)  # upper left, in front
KEY_DIFFUSE = 0.85
KEY_SPECULAR = 0.22
FILL_DIR = (0.75, -0.05, 0.45)  # right, slightly low
FILL_DIFFUSE = 0.30
FILL_SPECULAR = 0.05

_MAX_LEVELS = 24


_LUT8 = srgb8_decode_table(np.float64)


def _srgb_to_linear64(c) -> np.ndarray:
    return srgb_to_linear(c, np.float64)


# ---------------------------------------------------------------------------------------------
# Scene gathering
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Geometry:
    """All triangles of a scene in world space, ready for the rasteriser."""

    vertices: np.ndarray  # (V, 3) float64
    normals: np.ndarray  # (V, 3) float64, unit
    uvs: np.ndarray  # (V, 2) float64 (zeros where untextured)
    faces: np.ndarray  # (F, 3) int64
    face_mat: np.ndarray  # (F,) int64 index into materials
    mat_tex: np.ndarray  # (M,) int64 texture index or -1
    mat_color: np.ndarray  # (M, 3) float64 linear albedo / texture multiplier
    texels: np.ndarray  # (T, 3) float32 linear, all mip levels of all textures
    levels: np.ndarray  # (ntex, _MAX_LEVELS, 3) int64 [offset, width, height]
    nlevels: np.ndarray  # (ntex,) int64
    used: np.ndarray  # (V,) bool: vertex referenced by a drawn triangle
    tangents: np.ndarray  # (V, 4) float64 world-space tangents, w = +-1 (zeros where no normal map)
    mat_maps: np.ndarray  # (M, 2) int64 texture index of the normal map, the metallicRoughness map (-1: none)
    mat_params: np.ndarray  # (M, 4) float64 normal scale, roughnessFactor, clearcoat factor, clearcoat roughness


TANGENT_KEY = "_TANGENT"   # a Trimesh's vertex_attributes entry with its glTF TANGENT (V, 4), local frame
PREVIEW_KEY = "woodbake_preview"   # a Trimesh's metadata entry: its glTF material's normal scale and clearcoat


def _meshes(mesh_or_scene) -> list[tuple[trimesh.Trimesh, np.ndarray | None]]:
    """(mesh in world space, its world-space tangents (V, 4) or None) of every drawable geometry."""
    if isinstance(mesh_or_scene, trimesh.Scene):
        geoms = mesh_or_scene.dump(concatenate=False)
        mats = [mesh_or_scene.graph[node][0] for node in mesh_or_scene.graph.nodes_geometry]
        if len(mats) != len(geoms):   # dump skipped something: no tangents rather than wrong ones
            mats = [None] * len(geoms)
    elif isinstance(mesh_or_scene, trimesh.Trimesh):
        geoms, mats = [mesh_or_scene], [np.eye(4)]
    else:
        raise TypeError(f"render needs a trimesh.Trimesh or trimesh.Scene, not {type(mesh_or_scene).__name__}")
    out = []
    for g, m in zip(geoms, mats):
        if not (isinstance(g, trimesh.Trimesh) and len(g.faces) and len(g.vertices)):
            continue
        t = getattr(g, "vertex_attributes", {}).get(TANGENT_KEY)
        tangents = None
        if m is not None and t is not None and np.shape(t) == (len(g.vertices), 4):
            t = np.asarray(t, np.float64)
            lin = np.asarray(m, np.float64)[:3, :3]
            w = np.where(t[:, 3] < 0, -1.0, 1.0) * (-1.0 if np.linalg.det(lin) < 0 else 1.0)
            tangents = np.column_stack([t[:, :3] @ lin.T, w])   # directions turn with the node transform
        out.append((g, tangents))
    return out


def _maps_of(mesh: trimesh.Trimesh):
    """(normal map image or None, metallicRoughness image or None, [normal scale, roughnessFactor,
    clearcoat factor, clearcoat roughness]) of a PBR-textured mesh."""
    vis = mesh.visual
    mat = getattr(vis, "material", None)
    params = [1.0, 1.0, 0.0, 0.0]
    if not isinstance(vis, trimesh.visual.texture.TextureVisuals) or not isinstance(
            mat, trimesh.visual.material.PBRMaterial) or vis.uv is None or len(vis.uv) != len(mesh.vertices):
        return None, None, params
    if mat.roughnessFactor is not None:
        params[1] = float(mat.roughnessFactor)
    extra = mesh.metadata.get(PREVIEW_KEY) or {}     # set by load_scene from the glTF material
    params[0] = float(extra.get("normal_scale", 1.0))
    params[2] = float(extra.get("clearcoat", 0.0))
    params[3] = float(extra.get("clearcoat_roughness", 0.0))
    return mat.normalTexture, mat.metallicRoughnessTexture, params


def _texture_of(mesh: trimesh.Trimesh):
    """(image, linear rgb factor) of a textured mesh, or (None, None)."""
    vis = mesh.visual
    if not isinstance(vis, trimesh.visual.texture.TextureVisuals):
        return None, None
    uv = vis.uv
    if uv is None or len(uv) != len(mesh.vertices):
        return None, None
    mat = vis.material
    image, factor = None, np.ones(3)
    if isinstance(mat, trimesh.visual.material.PBRMaterial):
        image = mat.baseColorTexture
        if mat.baseColorFactor is not None:
            # trimesh stores the (linear) glTF factor as uint8 RGBA
            factor = np.asarray(mat.baseColorFactor, dtype=np.float64)[:3] / 255.0
    else:
        # SimpleMaterial (OBJ map_Kd): the image alone, as OBJ viewers show it
        image = getattr(mat, "image", None)
    if image is None:
        return None, None
    return image, factor


def _image_array(image, data: bool = False) -> np.ndarray:
    """A texture image (PIL or array; 8/16-bit or float) as (h, w, 3): uint8 sRGB codes or
    float32 linear light; `data` (normal, metallicRoughness maps): float32 values as stored."""
    if isinstance(image, Image.Image):
        if image.mode in ("I;16", "I;16B", "I;16L", "I"):
            arr = np.asarray(image).astype(np.float64) / 65535.0
        elif image.mode == "F":
            arr = np.asarray(image).astype(np.float64)
        else:
            arr = np.asarray(image.convert("RGB"))
    else:
        arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.shape[2] == 2:  # grey + alpha
        arr = arr[:, :, :1]
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    arr = arr[:, :, :3]
    if data:
        scale = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(arr.dtype, 1.0)
        return np.ascontiguousarray(arr.astype(np.float64) / scale, dtype=np.float32)
    if arr.dtype == np.uint8:
        return np.ascontiguousarray(arr)
    if arr.dtype == np.uint16:
        arr = arr.astype(np.float64) / 65535.0
    return np.ascontiguousarray(_srgb_to_linear64(np.clip(arr, 0.0, 1.0)), dtype=np.float32)


def _mip_dims(h: int, w: int) -> list[tuple[int, int]]:
    """(h, w) of each mip level, finest first, down to 1x1 (floor halving, as GL does)."""
    dims = [(h, w)]
    while dims[-1] != (1, 1) and len(dims) < _MAX_LEVELS:
        ph, pw = dims[-1]
        dims.append((max(1, ph // 2), max(1, pw // 2)))
    return dims


@njit(cache=True, parallel=True)
def _decode_srgb8(src, lut, dst, off):
    """Level 0 from 8-bit sRGB codes: dst[off + y*w + x] = lut[src[y, x]] (linear light)."""
    h, w = src.shape[0], src.shape[1]
    for y in prange(h):
        for x in range(w):
            i = off + y * w + x
            dst[i, 0] = lut[src[y, x, 0]]
            dst[i, 1] = lut[src[y, x, 1]]
            dst[i, 2] = lut[src[y, x, 2]]


@njit(cache=True, parallel=True)
def _shrink_level(texels, src_off, h, w, dst_off, h2, w2):
    """Box (area) filter one linear-light level (h, w) to (h2, w2): the 2x2 mean for even
    sizes, exact area weights (2-3 taps per axis) for odd ones."""
    sy = h / h2
    sx = w / w2
    for j in prange(h2):
        a_y = j * sy
        b_y = (j + 1) * sy
        i0 = int(math.floor(a_y))
        i1 = min(int(math.ceil(b_y)), h)
        for i in range(w2):
            a_x = i * sx
            b_x = (i + 1) * sx
            k0 = int(math.floor(a_x))
            k1 = min(int(math.ceil(b_x)), w)
            r = 0.0
            g = 0.0
            b = 0.0
            for yy in range(i0, i1):
                wy = min(b_y, yy + 1.0) - max(a_y, float(yy))
                if wy <= 0.0:
                    continue
                for xx in range(k0, k1):
                    wx = min(b_x, xx + 1.0) - max(a_x, float(xx))
                    if wx <= 0.0:
                        continue
                    wgt = wy * wx
                    s = src_off + yy * w + xx
                    r += wgt * texels[s, 0]
                    g += wgt * texels[s, 1]
                    b += wgt * texels[s, 2]
            norm = 1.0 / (sy * sx)
            d = dst_off + j * w2 + i
            texels[d, 0] = r * norm
            texels[d, 1] = g * norm
            texels[d, 2] = b * norm


def _build_textures(images: list[np.ndarray]):
    """Mip pyramids of all textures, built in linear light, packed into one texel array.

    Returns texels (T, 3) float32, levels (ntex, _MAX_LEVELS, 3) int64 [offset, width, height]
    and nlevels (ntex,).
    """
    ntex = len(images)
    levels = np.zeros((max(ntex, 1), _MAX_LEVELS, 3), dtype=np.int64)
    nlevels = np.zeros(max(ntex, 1), dtype=np.int64)
    off = 0
    for t, arr in enumerate(images):
        dims = _mip_dims(arr.shape[0], arr.shape[1])
        nlevels[t] = len(dims)
        for li, (h, w) in enumerate(dims):
            levels[t, li] = (off, w, h)
            off += h * w
    texels = np.empty((max(off, 1), 3), dtype=np.float32)
    for t, arr in enumerate(images):
        off0 = int(levels[t, 0, 0])
        if arr.dtype == np.uint8:
            _decode_srgb8(arr, _LUT8, texels, off0)
        else:
            texels[off0:off0 + arr.shape[0] * arr.shape[1]] = arr.reshape(-1, 3)
        for li in range(1, int(nlevels[t])):
            s_off, s_w, s_h = (int(x) for x in levels[t, li - 1])
            d_off, d_w, d_h = (int(x) for x in levels[t, li])
            _shrink_level(texels, s_off, s_h, s_w, d_off, d_h, d_w)
    return texels, levels, nlevels


def _gather(mesh_or_scene) -> _Geometry:
    meshes = _meshes(mesh_or_scene)
    if not meshes:
        raise WoodbakeError("nothing to render: the mesh or scene has no triangles")
    grey = _srgb_to_linear64(np.asarray(GREY_ALBEDO_SRGB) / 255.0)
    verts, norms, uvs, faces, face_mat = [], [], [], [], []
    mat_tex, mat_color, mat_maps, mat_params, tans = [], [], [], [], []
    tex_index: dict[tuple[int, bool], int] = {}
    tex_images: list[np.ndarray] = []

    def texture(image, data=False) -> int:
        if image is None:
            return -1
        key = (id(image), data)
        if key not in tex_index:
            tex_index[key] = len(tex_images)
            tex_images.append(_image_array(image, data))
        return tex_index[key]

    offset = 0
    for mesh, tangents in meshes:
        v = np.asarray(mesh.vertices, dtype=np.float64)
        n = np.asarray(mesh.vertex_normals, dtype=np.float64)
        if n.shape != v.shape:
            n = np.zeros_like(v)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 1e-12, n / np.maximum(length, 1e-12), 0.0)
        image, factor = _texture_of(mesh)
        normal_map, mr_map, params = _maps_of(mesh)
        if image is None:
            uv = np.zeros((len(v), 2))
            mat_tex.append(-1)
            mat_color.append(grey)
        else:
            uv = np.asarray(mesh.visual.uv, dtype=np.float64)[:, :2]
            mat_tex.append(texture(image))
            mat_color.append(factor)
        if normal_map is not None and tangents is None:
            # no TANGENT in the file: the tangents the bake makes from the UVs (glTF would take MikkTSpace)
            tangents = vertex_tangents(v, np.asarray(mesh.faces, np.int64), n, np.nan_to_num(uv)).astype(np.float64)
        mat_maps.append([texture(normal_map, True), texture(mr_map, True)])
        mat_params.append(params)
        tans.append(tangents if tangents is not None else np.zeros((len(v), 4)))
        verts.append(v)
        norms.append(n)
        uvs.append(np.nan_to_num(uv))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        face_mat.append(np.full(len(mesh.faces), len(mat_tex) - 1, dtype=np.int64))
        offset += len(v)

    vertices = np.concatenate(verts)
    all_faces = np.concatenate(faces)
    all_face_mat = np.concatenate(face_mat)
    # drop triangles with non-finite or out-of-range vertices
    nv = len(vertices)
    good = (all_faces >= 0).all(axis=1) & (all_faces < nv).all(axis=1)
    all_faces, all_face_mat = all_faces[good], all_face_mat[good]
    finite = np.isfinite(vertices).all(axis=1)
    good = finite[all_faces].all(axis=1)
    all_faces, all_face_mat = all_faces[good], all_face_mat[good]
    if not len(all_faces):
        raise WoodbakeError("nothing to render: the mesh or scene has no valid triangles")
    used = np.zeros(nv, dtype=bool)
    used[all_faces.ravel()] = True
    texels, levels, nlevels = _build_textures(tex_images)
    return _Geometry(
        vertices=np.where(finite[:, None], vertices, 0.0),
        normals=np.nan_to_num(np.concatenate(norms)),
        uvs=np.concatenate(uvs),
        faces=np.ascontiguousarray(all_faces),
        face_mat=np.ascontiguousarray(all_face_mat),
        used=used,
        mat_tex=np.asarray(mat_tex, dtype=np.int64),
        mat_color=np.asarray(mat_color, dtype=np.float64).reshape(-1, 3),
        tangents=np.nan_to_num(np.concatenate(tans)),
        mat_maps=np.asarray(mat_maps, dtype=np.int64).reshape(-1, 2),
        mat_params=np.asarray(mat_params, dtype=np.float64).reshape(-1, 4),
        texels=texels,
        levels=levels,
        nlevels=nlevels,
    )


# ---------------------------------------------------------------------------------------------
# Camera
# ---------------------------------------------------------------------------------------------


def _bounding_sphere(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the bounding box and the radius of the sphere about it holding every vertex."""
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0
    radius = float(np.sqrt(((vertices - centre) ** 2).sum(axis=1).max()))
    return centre, max(radius, 1e-9)


def _camera(centre, radius, azimuth_deg, elevation_deg, width, height):
    """(rotation rows [right, up, back], eye, focal_x, focal_y) for a view of the sphere."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    back = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    # d(back)/d(elevation): perpendicular to `back`, never degenerate (also for top/bottom)
    up = np.array([-math.sin(el) * math.sin(az), math.cos(el), -math.sin(el) * math.cos(az)])
    right = np.cross(up, back)
    rot = np.stack([right, up, back])
    tan_y = math.tan(math.radians(FOV_Y_DEG) / 2.0)
    aspect = width / height
    tan_min = tan_y * min(1.0, aspect)
    alpha = math.atan(FRAME_FILL * tan_min)  # angular radius of the sphere's silhouette
    dist = radius / math.sin(alpha)
    eye = np.asarray(centre, dtype=np.float64) + dist * back
    fy = 1.0 / tan_y
    fx = fy / aspect
    return rot, eye, fx, fy


def _resolve_view(view, azimuth_deg, elevation_deg) -> tuple[float, float]:
    if view not in VIEWS:
        raise UsageError(f"unknown view {view!r}: use one of {', '.join(VIEWS)}")
    az, el = VIEWS[view]
    if azimuth_deg is not None:
        az = float(azimuth_deg)
    if elevation_deg is not None:
        el = float(elevation_deg)
    el = max(-90.0, min(90.0, el))
    return az, el


# ---------------------------------------------------------------------------------------------
# Rasteriser kernels
# ---------------------------------------------------------------------------------------------

_BAND = 8  # rows per parallel raster band


@njit(cache=True, parallel=True)
def _rasterize(sx, sy, iw, faces, height, width, depth, tri_id):
    """Z-buffer (on 1/w, larger is nearer) all triangles; write the nearest triangle per pixel.

    The frame is split into horizontal bands processed in parallel; each band clips every
    triangle's bounding box to its rows, so no two threads write the same pixel. Pixel
    centres on an edge belong to both triangles (no cracks; the depth test picks one).
    """
    nbands = (height + _BAND - 1) // _BAND
    nf = faces.shape[0]
    eps = -1e-9
    for bi in prange(nbands):
        y_lo = bi * _BAND
        y_hi = min(height, y_lo + _BAND) - 1
        for t in range(nf):
            a = faces[t, 0]
            b = faces[t, 1]
            c = faces[t, 2]
            ya, yb, yc = sy[a], sy[b], sy[c]
            ymin = min(ya, min(yb, yc))
            ymax = max(ya, max(yb, yc))
            ry0 = max(y_lo, int(math.ceil(ymin - 0.5)))
            ry1 = min(y_hi, int(math.floor(ymax - 0.5)))
            if ry0 > ry1:
                continue
            if iw[a] <= 0.0 or iw[b] <= 0.0 or iw[c] <= 0.0:
                continue  # behind the camera (cannot happen with the framing camera)
            xa, xb, xc = sx[a], sx[b], sx[c]
            xmin = min(xa, min(xb, xc))
            xmax = max(xa, max(xb, xc))
            rx0 = max(0, int(math.ceil(xmin - 0.5)))
            rx1 = min(width - 1, int(math.floor(xmax - 0.5)))
            if rx0 > rx1:
                continue
            area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
            if abs(area) < 1e-14:
                continue
            inv = 1.0 / area
            # barycentrics are affine in (px, py): l = l_x * px + l_y * py + l_c
            l0x = (yb - yc) * inv
            l0y = (xc - xb) * inv
            l0c = (xb * yc - xc * yb) * inv
            l1x = (yc - ya) * inv
            l1y = (xa - xc) * inv
            l1c = (xc * ya - xa * yc) * inv
            wa, wb, wc = iw[a], iw[b], iw[c]
            for y in range(ry0, ry1 + 1):
                py = y + 0.5
                r0 = l0y * py + l0c
                r1 = l1y * py + l1c
                for x in range(rx0, rx1 + 1):
                    px = x + 0.5
                    w0 = l0x * px + r0
                    w1 = l1x * px + r1
                    w2 = 1.0 - w0 - w1
                    if w0 < eps or w1 < eps or w2 < eps:
                        continue
                    z = w0 * wa + w1 * wb + w2 * wc
                    if z > depth[y, x]:
                        depth[y, x] = z
                        tri_id[y, x] = t


@njit(cache=True, inline="always")
def _bilinear(texels, off, w, h, s, t):
    """Bilinear sample of one mip level at texel coordinates (s, t) (texel centres at +0.5), REPEAT."""
    s = s - 0.5
    t = t - 0.5
    fs = math.floor(s)
    ft = math.floor(t)
    ax = s - fs
    ay = t - ft
    x0 = int(fs) % w
    y0 = int(ft) % h
    x1 = (x0 + 1) % w
    y1 = (y0 + 1) % h
    i00 = off + y0 * w + x0
    i01 = off + y0 * w + x1
    i10 = off + y1 * w + x0
    i11 = off + y1 * w + x1
    w00 = (1.0 - ax) * (1.0 - ay)
    w01 = ax * (1.0 - ay)
    w10 = (1.0 - ax) * ay
    w11 = ax * ay
    r = w00 * texels[i00, 0] + w01 * texels[i01, 0] + w10 * texels[i10, 0] + w11 * texels[i11, 0]
    g = w00 * texels[i00, 1] + w01 * texels[i01, 1] + w10 * texels[i10, 1] + w11 * texels[i11, 1]
    b = w00 * texels[i00, 2] + w01 * texels[i01, 2] + w10 * texels[i10, 2] + w11 * texels[i11, 2]
    return r, g, b


@njit(cache=True, inline="always")
def _sample_trilinear(texels, levels, nlev, tex, u, v, dudx, dvdx, dudy, dvdy):
    """Trilinear (mip-mapped) sample; UVs are V-up, image row = (1 - v) * H."""
    w0 = levels[tex, 0, 1]
    h0 = levels[tex, 0, 2]
    ddx = math.sqrt((dudx * w0) ** 2 + (dvdx * h0) ** 2)
    ddy = math.sqrt((dudy * w0) ** 2 + (dvdy * h0) ** 2)
    rho = max(ddx, ddy)
    lod = math.log2(rho) if rho > 1e-12 else 0.0
    top = nlev[tex] - 1
    if lod < 0.0 or not (lod == lod):
        lod = 0.0
    if lod > top:
        lod = float(top)
    l0 = int(math.floor(lod))
    frac = lod - l0
    l1 = min(l0 + 1, top)
    t_up = 1.0 - v
    off = levels[tex, l0, 0]
    w = levels[tex, l0, 1]
    h = levels[tex, l0, 2]
    r, g, b = _bilinear(texels, off, w, h, u * w, t_up * h)
    if frac > 0.0 and l1 != l0:
        off = levels[tex, l1, 0]
        w = levels[tex, l1, 1]
        h = levels[tex, l1, 2]
        r1, g1, b1 = _bilinear(texels, off, w, h, u * w, t_up * h)
        r = r + frac * (r1 - r)
        g = g + frac * (g1 - g)
        b = b + frac * (b1 - b)
    return r, g, b


@njit(cache=True)
def _lobe(rough, min_alpha, shininess):
    """(Blinn-Phong exponent, peak normalisation) of a lobe of roughness `rough`: GGX's alpha =
    rough^2 (at least min_alpha), n = 2 / alpha^2 - 2, scaled by (n + 8) / (shininess + 8)."""
    alpha = max(rough * rough, min_alpha)
    n = max(2.0 / (alpha * alpha) - 2.0, 1.0)
    return n, (n + 8.0) / (shininess + 8.0)


@njit(cache=True, parallel=True)
def _shade(tri_id, sx, sy, iw, faces, pos, nrm, uv, face_mat, mat_tex, mat_color,
           texels, levels, nlev, lights, bg, out, tan, mat_maps, mat_params):
    """Deferred shading: per pixel, re-derive perspective-correct attributes and their
    screen-space derivatives from the triangle, sample the texture, light with Blinn-Phong.

    lights: one row [dir_x, dir_y, dir_z, diffuse, specular] per light (unit direction towards
    the light, camera space), then a last row [ambient, shininess, min_alpha, clearcoat_specular, 0].
    tan (V, 4): view-space tangents; mat_maps (M, 2): normal / metallicRoughness texture (-1 none);
    mat_params (M, 4): normal scale, roughnessFactor, clearcoat factor, clearcoat roughness.
    """
    height, width = tri_id.shape
    nlights = lights.shape[0] - 1
    ambient = lights[nlights, 0]
    shininess = lights[nlights, 1]
    min_alpha = lights[nlights, 2]
    cc_spec = lights[nlights, 3]
    for y in prange(height):
        py = y + 0.5
        for x in range(width):
            t = tri_id[y, x]
            if t < 0:
                out[y, x, 0] = bg[0]
                out[y, x, 1] = bg[1]
                out[y, x, 2] = bg[2]
                continue
            px = x + 0.5
            a = faces[t, 0]
            b = faces[t, 1]
            c = faces[t, 2]
            xa, xb, xc = sx[a], sx[b], sx[c]
            ya, yb, yc = sy[a], sy[b], sy[c]
            inv = 1.0 / ((xb - xa) * (yc - ya) - (xc - xa) * (yb - ya))
            # screen-space barycentrics and their (constant) derivatives
            l0x = (yb - yc) * inv
            l0y = (xc - xb) * inv
            l1x = (yc - ya) * inv
            l1y = (xa - xc) * inv
            l2x = -l0x - l1x
            l2y = -l0y - l1y
            l0 = ((xb - px) * (yc - py) - (xc - px) * (yb - py)) * inv
            l1 = ((xc - px) * (ya - py) - (xa - px) * (yc - py)) * inv
            l2 = 1.0 - l0 - l1
            wa, wb, wc = iw[a], iw[b], iw[c]
            q = l0 * wa + l1 * wb + l2 * wc  # interpolated 1/w
            b0 = l0 * wa / q
            b1 = l1 * wb / q
            b2 = l2 * wc / q
            # position & normal (view space)
            P0 = b0 * pos[a, 0] + b1 * pos[b, 0] + b2 * pos[c, 0]
            P1 = b0 * pos[a, 1] + b1 * pos[b, 1] + b2 * pos[c, 1]
            P2 = b0 * pos[a, 2] + b1 * pos[b, 2] + b2 * pos[c, 2]
            pl = math.sqrt(P0 * P0 + P1 * P1 + P2 * P2)
            V0 = -P0 / pl
            V1 = -P1 / pl
            V2 = -P2 / pl
            e10 = pos[b, 0] - pos[a, 0]
            e11 = pos[b, 1] - pos[a, 1]
            e12 = pos[b, 2] - pos[a, 2]
            e20 = pos[c, 0] - pos[a, 0]
            e21 = pos[c, 1] - pos[a, 1]
            e22 = pos[c, 2] - pos[a, 2]
            g0 = e11 * e22 - e12 * e21
            g1 = e12 * e20 - e10 * e22
            g2 = e10 * e21 - e11 * e20
            if g0 * V0 + g1 * V1 + g2 * V2 < 0.0:  # turn the face towards the viewer
                g0 = -g0
                g1 = -g1
                g2 = -g2
            N0 = b0 * nrm[a, 0] + b1 * nrm[b, 0] + b2 * nrm[c, 0]
            N1 = b0 * nrm[a, 1] + b1 * nrm[b, 1] + b2 * nrm[c, 1]
            N2 = b0 * nrm[a, 2] + b1 * nrm[b, 2] + b2 * nrm[c, 2]
            nl = math.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
            if nl < 1e-12:
                N0, N1, N2 = g0, g1, g2
                nl = math.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
            N0 /= nl
            N1 /= nl
            N2 /= nl
            flip = N0 * g0 + N1 * g1 + N2 * g2 < 0.0
            if flip:  # two-sided: shading normal on the visible side
                N0 = -N0
                N1 = -N1
                N2 = -N2
            # albedo
            m = face_mat[t]
            tex = mat_tex[m]
            ntex = mat_maps[m, 0]
            rtex = mat_maps[m, 1]
            cr = mat_color[m, 0]
            cg = mat_color[m, 1]
            cb = mat_color[m, 2]
            G0 = N0  # the interpolated normal (the clearcoat's)
            G1 = N1
            G2 = N2
            rough = -1.0
            if tex >= 0 or ntex >= 0 or rtex >= 0:
                ua, ub, uc = uv[a, 0], uv[b, 0], uv[c, 0]
                va, vb, vc = uv[a, 1], uv[b, 1], uv[c, 1]
                u = b0 * ua + b1 * ub + b2 * uc
                v = b0 * va + b1 * vb + b2 * vc
                # d(attr)/dx = (d(attr*q)/dx - attr * dq/dx) / q, attr*q and q affine in screen
                qx = l0x * wa + l1x * wb + l2x * wc
                qy = l0y * wa + l1y * wb + l2y * wc
                dudx = (l0x * wa * ua + l1x * wb * ub + l2x * wc * uc - u * qx) / q
                dudy = (l0y * wa * ua + l1y * wb * ub + l2y * wc * uc - u * qy) / q
                dvdx = (l0x * wa * va + l1x * wb * vb + l2x * wc * vc - v * qx) / q
                dvdy = (l0y * wa * va + l1y * wb * vb + l2y * wc * vc - v * qy) / q
                if tex >= 0:
                    tr, tg, tb = _sample_trilinear(texels, levels, nlev, tex, u, v, dudx, dvdx, dudy, dvdy)
                    cr *= tr
                    cg *= tg
                    cb *= tb
                if rtex >= 0:
                    _, rg, _ = _sample_trilinear(texels, levels, nlev, rtex, u, v, dudx, dvdx, dudy, dvdy)
                    rough = min(max(rg * mat_params[m, 1], 0.0), 1.0)
                if ntex >= 0:
                    # tangent frame on the unflipped normal: T Gram-Schmidt'ed, B = cross(N, T) w
                    s0 = -1.0 if flip else 1.0
                    M0 = s0 * N0
                    M1 = s0 * N1
                    M2 = s0 * N2
                    T0 = b0 * tan[a, 0] + b1 * tan[b, 0] + b2 * tan[c, 0]
                    T1 = b0 * tan[a, 1] + b1 * tan[b, 1] + b2 * tan[c, 1]
                    T2 = b0 * tan[a, 2] + b1 * tan[b, 2] + b2 * tan[c, 2]
                    tw = 1.0 if tan[a, 3] >= 0.0 else -1.0
                    d = T0 * M0 + T1 * M1 + T2 * M2
                    T0 -= d * M0
                    T1 -= d * M1
                    T2 -= d * M2
                    tl = math.sqrt(T0 * T0 + T1 * T1 + T2 * T2)
                    if tl > 1e-12:
                        T0 /= tl
                        T1 /= tl
                        T2 /= tl
                        B0 = tw * (M1 * T2 - M2 * T1)
                        B1 = tw * (M2 * T0 - M0 * T2)
                        B2 = tw * (M0 * T1 - M1 * T0)
                        x_, y_, z_ = _sample_trilinear(texels, levels, nlev, ntex, u, v, dudx, dvdx, dudy, dvdy)
                        x_ = (2.0 * x_ - 1.0) * mat_params[m, 0]
                        y_ = (2.0 * y_ - 1.0) * mat_params[m, 0]
                        z_ = 2.0 * z_ - 1.0
                        P0 = x_ * T0 + y_ * B0 + z_ * M0
                        P1 = x_ * T1 + y_ * B1 + z_ * M1
                        P2 = x_ * T2 + y_ * B2 + z_ * M2
                        pl2 = math.sqrt(P0 * P0 + P1 * P1 + P2 * P2)
                        if pl2 > 1e-12:
                            N0 = s0 * P0 / pl2
                            N1 = s0 * P1 / pl2
                            N2 = s0 * P2 / pl2
            # Blinn-Phong
            dif = ambient
            spec = 0.0
            n_exp = shininess
            n_norm = 1.0
            if rough >= 0.0:
                n_exp, n_norm = _lobe(rough, min_alpha, shininess)
            cc = mat_params[m, 2]
            c_exp, c_norm = _lobe(mat_params[m, 3], min_alpha, shininess)
            for k in range(nlights):
                L0 = lights[k, 0]
                L1 = lights[k, 1]
                L2 = lights[k, 2]
                ndl = N0 * L0 + N1 * L1 + N2 * L2
                if ndl <= 0.0:
                    continue
                dif += lights[k, 3] * ndl
                H0 = L0 + V0
                H1 = L1 + V1
                H2 = L2 + V2
                hl = math.sqrt(H0 * H0 + H1 * H1 + H2 * H2)
                if hl > 1e-12:
                    ndh = (N0 * H0 + N1 * H1 + N2 * H2) / hl
                    if ndh > 0.0:
                        if rough >= 0.0:
                            spec += lights[k, 4] * n_norm * ndh ** n_exp
                        else:
                            spec += lights[k, 4] * ndh ** shininess
                    if cc > 0.0 and G0 * L0 + G1 * L1 + G2 * L2 > 0.0:
                        gdh = (G0 * H0 + G1 * H1 + G2 * H2) / hl
                        if gdh > 0.0:
                            spec += cc * cc_spec * lights[k, 4] * c_norm * gdh ** c_exp
            out[y, x, 0] = cr * dif + spec
            out[y, x, 1] = cg * dif + spec
            out[y, x, 2] = cb * dif + spec


@njit(cache=True, parallel=True)
def _resolve_srgb(lin, ss, out):
    """Average ss x ss linear samples per pixel, clamp, encode sRGB 8-bit."""
    height, width = out.shape[0], out.shape[1]
    norm = 1.0 / (ss * ss)
    for y in prange(height):
        for x in range(width):
            for ch in range(3):
                acc = 0.0
                for j in range(ss):
                    for i in range(ss):
                        acc += lin[y * ss + j, x * ss + i, ch]
                c = acc * norm
                if c <= 0.0:
                    c = 0.0
                elif c >= 1.0:
                    c = 1.0
                if c <= 0.0031308:
                    e = 12.92 * c
                else:
                    e = 1.055 * c ** (1.0 / 2.4) - 0.055
                out[y, x, ch] = np.uint8(min(255.0, e * 255.0 + 0.5))


def _lights() -> np.ndarray:
    rows = []
    for d, kd, ks in ((KEY_DIR, KEY_DIFFUSE, KEY_SPECULAR), (FILL_DIR, FILL_DIFFUSE, FILL_SPECULAR)):
        d = np.asarray(d, dtype=np.float64)
        d = d / np.linalg.norm(d)
        rows.append([d[0], d[1], d[2], kd, ks])
    rows.append([AMBIENT, SHININESS, MIN_ALPHA, CLEARCOAT_SPECULAR, 0.0])
    return np.asarray(rows, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


def _size(size) -> tuple[int, int]:
    if isinstance(size, (int, np.integer)):
        w = h = int(size)
    else:
        w, h = (int(s) for s in size)
    if w < 1 or h < 1:
        raise UsageError(f"preview size must be positive, got {size!r}")
    return w, h


def _render_geometry(geo: _Geometry, width: int, height: int, az: float, el: float, ssaa: int) -> np.ndarray:
    centre, radius = _bounding_sphere(geo.vertices[geo.used])
    rot, eye, fx, fy = _camera(centre, radius, az, el, width, height)
    W, H = width * ssaa, height * ssaa
    pos = (geo.vertices - eye) @ rot.T  # view space: camera looks down -z
    nrm = np.ascontiguousarray(geo.normals @ rot.T)
    tan = np.ascontiguousarray(np.column_stack([geo.tangents[:, :3] @ rot.T, geo.tangents[:, 3]]))
    w = -pos[:, 2]
    with np.errstate(divide="ignore"):
        iw = np.where(w > 1e-12, 1.0 / w, 0.0)
    sx = np.ascontiguousarray((pos[:, 0] * fx * iw + 1.0) * 0.5 * W)
    sy = np.ascontiguousarray((1.0 - pos[:, 1] * fy * iw) * 0.5 * H)
    depth = np.zeros((H, W), dtype=np.float64)
    tri_id = np.full((H, W), -1, dtype=np.int64)
    _rasterize(sx, sy, iw, geo.faces, H, W, depth, tri_id)
    bg = _srgb_to_linear64(np.asarray(BACKGROUND_SRGB) / 255.0)
    lin = np.empty((H, W, 3), dtype=np.float32)
    _shade(tri_id, sx, sy, iw, geo.faces, np.ascontiguousarray(pos), nrm, np.ascontiguousarray(geo.uvs),
           geo.face_mat, geo.mat_tex, geo.mat_color, geo.texels, geo.levels, geo.nlevels,
           _lights(), bg, lin, tan, geo.mat_maps, geo.mat_params)
    out = np.empty((height, width, 3), dtype=np.uint8)
    _resolve_srgb(lin, ssaa, out)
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
    az, el = _resolve_view(view, azimuth_deg, elevation_deg)
    ssaa = max(1, int(ssaa))
    return _render_geometry(_gather(mesh_or_scene), width, height, az, el, ssaa)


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
    az0, el = _resolve_view("3/4", None, elevation_deg)
    geo = _gather(mesh_or_scene)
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
