"""Gathering a scene for the preview: every drawable `trimesh.Trimesh` of a mesh or scene in world
space (node transforms applied), its materials and their textures, as one `Geometry`.

A material is its base colour (`PBRMaterial.baseColorTexture` times `baseColorFactor`, or
`SimpleMaterial.image`), its normal map and scale, its metallicRoughness map and roughnessFactor and
its KHR_materials_clearcoat factor and roughness; untextured meshes (no image or no UVs) get the
neutral grey `GREY_ALBEDO_SRGB`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import trimesh

from bake.colour import srgb_to_linear
from bake.errors import WoodbakeError
from bake.preview.textures import Mips, build_textures, image_array
from bake.texture.pbr import vertex_tangents

#: Albedo of untextured meshes (sRGB 8-bit; converted to linear for shading).
GREY_ALBEDO_SRGB = (150, 150, 150)

TANGENT_KEY = "_TANGENT"   # a Trimesh's vertex_attributes entry with its glTF TANGENT (V, 4), local frame
PREVIEW_KEY = "woodbake_preview"   # a Trimesh's metadata entry: its glTF material's normal scale and clearcoat


class Materials(NamedTuple):
    """The scene's materials, one row each; texture indices into the scene's `Mips` (-1: none)."""

    base_tex: np.ndarray             # (M,) int64 base colour texture
    base_color: np.ndarray           # (M, 3) float64 linear albedo / texture multiplier
    normal_tex: np.ndarray           # (M,) int64 normal map
    rough_tex: np.ndarray            # (M,) int64 metallicRoughness map
    normal_scale: np.ndarray         # (M,) float64 the normal texture's scale
    roughness: np.ndarray            # (M,) float64 roughnessFactor
    clearcoat: np.ndarray            # (M,) float64 clearcoat factor (0: none)
    clearcoat_roughness: np.ndarray  # (M,) float64


class _MaterialMaps(NamedTuple):
    """What `_maps_of` reads from one mesh's material."""

    normal_map: object               # image or None
    rough_map: object                # image or None
    normal_scale: float = 1.0
    roughness: float = 1.0
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.0


@dataclass(frozen=True)
class Geometry:
    """All triangles of a scene in world space, ready for the rasteriser."""

    vertices: np.ndarray  # (V, 3) float64
    normals: np.ndarray  # (V, 3) float64, unit
    uvs: np.ndarray  # (V, 2) float64 (zeros where untextured)
    faces: np.ndarray  # (F, 3) int64
    face_mat: np.ndarray  # (F,) int64 index into materials
    used: np.ndarray  # (V,) bool: vertex referenced by a drawn triangle
    tangents: np.ndarray  # (V, 4) float64 world-space tangents as glTF's TANGENT (xyz, w = +-1; zeros where none)
    materials: Materials
    mips: Mips           # all mip levels of all textures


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
            xyz, w = t[:, :3], t[:, 3]                         # glTF TANGENT: direction, handedness
            w = np.where(w < 0, -1.0, 1.0) * (-1.0 if np.linalg.det(lin) < 0 else 1.0)
            tangents = np.column_stack([xyz @ lin.T, w])   # directions turn with the node transform
        out.append((g, tangents))
    return out


def _maps_of(mesh: trimesh.Trimesh) -> _MaterialMaps:
    """The normal and metallicRoughness maps and the scalars of a PBR-textured mesh's material."""
    vis = mesh.visual
    mat = getattr(vis, "material", None)
    if not isinstance(vis, trimesh.visual.texture.TextureVisuals) or not isinstance(
            mat, trimesh.visual.material.PBRMaterial) or vis.uv is None or len(vis.uv) != len(mesh.vertices):
        return _MaterialMaps(None, None)
    extra = mesh.metadata.get(PREVIEW_KEY) or {}     # set by load_scene from the glTF material
    return _MaterialMaps(
        mat.normalTexture, mat.metallicRoughnessTexture,
        normal_scale=float(extra.get("normal_scale", 1.0)),
        roughness=1.0 if mat.roughnessFactor is None else float(mat.roughnessFactor),
        clearcoat=float(extra.get("clearcoat", 0.0)),
        clearcoat_roughness=float(extra.get("clearcoat_roughness", 0.0)))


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


class _Textures:
    """The scene's distinct texture images (by identity and use), in the order `build_textures` packs them."""

    def __init__(self):
        self.index: dict[tuple[int, bool], int] = {}
        self.images: list[np.ndarray] = []

    def add(self, image, data=False) -> int:
        if image is None:
            return -1
        key = (id(image), data)
        if key not in self.index:
            self.index[key] = len(self.images)
            self.images.append(image_array(image, data))
        return self.index[key]


def _unit_normals(mesh: trimesh.Trimesh, v: np.ndarray) -> np.ndarray:
    n = np.asarray(mesh.vertex_normals, dtype=np.float64)
    if n.shape != v.shape:
        n = np.zeros_like(v)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-12), 0.0)


def _drawn(vertices: np.ndarray, faces: np.ndarray, face_mat: np.ndarray):
    """(faces, face_mat, finite vertices) without triangles with non-finite or out-of-range vertices."""
    nv = len(vertices)
    good = (faces >= 0).all(axis=1) & (faces < nv).all(axis=1)
    faces, face_mat = faces[good], face_mat[good]
    finite = np.isfinite(vertices).all(axis=1)
    good = finite[faces].all(axis=1)
    return faces[good], face_mat[good], finite


def _stack(rows: list[Materials]) -> Materials:
    """One `Materials` of arrays from rows of scalars (texture indices int64, the rest float64)."""
    return Materials(*(np.asarray([getattr(r, f) for r in rows], dtype=np.int64 if f.endswith("_tex") else np.float64)
                       for f in Materials._fields))


def gather(mesh_or_scene) -> Geometry:
    """The `Geometry` of a trimesh mesh or scene: all triangles, materials and textures."""
    meshes = _meshes(mesh_or_scene)
    if not meshes:
        raise WoodbakeError("nothing to render: the mesh or scene has no triangles")
    grey = srgb_to_linear(np.asarray(GREY_ALBEDO_SRGB) / 255.0, np.float64)
    verts, norms, uvs, faces, face_mat, tans = [], [], [], [], [], []
    rows: list[Materials] = []   # one row (of scalars) per mesh
    textures = _Textures()
    offset = 0
    for mesh, tangents in meshes:
        v = np.asarray(mesh.vertices, dtype=np.float64)
        n = _unit_normals(mesh, v)
        image, factor = _texture_of(mesh)
        maps = _maps_of(mesh)
        if image is None:
            uv = np.zeros((len(v), 2))
            base_tex, base_color = -1, grey
        else:
            uv = np.asarray(mesh.visual.uv, dtype=np.float64)[:, :2]
            base_tex, base_color = textures.add(image), factor
        if maps.normal_map is not None and tangents is None:
            # no TANGENT in the file: the tangents the bake makes from the UVs (glTF would take MikkTSpace)
            tangents = vertex_tangents(v, np.asarray(mesh.faces, np.int64), n, np.nan_to_num(uv)).astype(np.float64)
        rows.append(Materials(base_tex, base_color, textures.add(maps.normal_map, True),
                              textures.add(maps.rough_map, True), maps.normal_scale, maps.roughness,
                              maps.clearcoat, maps.clearcoat_roughness))
        tans.append(tangents if tangents is not None else np.zeros((len(v), 4)))
        verts.append(v)
        norms.append(n)
        uvs.append(np.nan_to_num(uv))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        face_mat.append(np.full(len(mesh.faces), len(rows) - 1, dtype=np.int64))
        offset += len(v)

    vertices = np.concatenate(verts)
    all_faces, all_face_mat, finite = _drawn(vertices, np.concatenate(faces), np.concatenate(face_mat))
    if not len(all_faces):
        raise WoodbakeError("nothing to render: the mesh or scene has no valid triangles")
    used = np.zeros(len(vertices), dtype=bool)
    used[all_faces.ravel()] = True
    return Geometry(
        vertices=np.where(finite[:, None], vertices, 0.0),
        normals=np.nan_to_num(np.concatenate(norms)),
        uvs=np.concatenate(uvs),
        faces=np.ascontiguousarray(all_faces),
        face_mat=np.ascontiguousarray(all_face_mat),
        used=used,
        tangents=np.nan_to_num(np.concatenate(tans)),
        materials=_stack(rows),
        mips=build_textures(textures.images),
    )
