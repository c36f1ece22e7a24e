"""Export the baked asset: GLB / glTF (PBR baseColor texture) or OBJ + MTL + PNG, atomically.

UVs are kept OBJ-style (v up) throughout; trimesh flips v itself when it writes glTF, so the
GLB and the OBJ of one bake show the same texel at the same surface point.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from .errors import UsageError
from .files import atomic_path, write_bytes_atomic

FORMATS = {".glb": "glb", ".gltf": "gltf", ".obj": "obj"}
ROUGHNESS = 0.6


def textured_mesh(vertices, faces, normals, uv, texture: np.ndarray, name: str = "wood") -> trimesh.Trimesh:
    """A trimesh mesh carrying the baked texture as a PBR baseColor map (metallic 0, rough 0.6)."""
    image = Image.fromarray(np.ascontiguousarray(texture), mode="RGB")
    material = trimesh.visual.material.PBRMaterial(
        name=name, baseColorTexture=image, baseColorFactor=[255, 255, 255, 255],
        metallicFactor=0.0, roughnessFactor=ROUGHNESS)
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, np.float64), faces=np.asarray(faces, np.int64),
                           vertex_normals=np.asarray(normals, np.float64), process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.asarray(uv, np.float64), material=material)
    return mesh


def png_bytes(texture: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(texture), mode="RGB").save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def format_of(path: str | os.PathLike) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"output {path} has an unknown type {suffix or '(none)'}: use .glb, .gltf or .obj")
    return FORMATS[suffix]


def export(mesh: trimesh.Trimesh | trimesh.Scene, texture: np.ndarray, path: str | os.PathLike) -> list[str]:
    """Write `mesh` to `path` in the format its suffix names; returns every file written."""
    path = Path(path)
    fmt = format_of(path)
    if fmt == "glb":
        write_bytes_atomic(path, trimesh.exchange.gltf.export_glb(mesh, include_normals=True))
        return [str(path)]
    if fmt == "gltf":
        # One self-contained .gltf (buffers and image as data URIs): no side files to clash.
        files = trimesh.exchange.gltf.export_gltf(mesh, include_normals=True, embed_buffers=True)
        write_bytes_atomic(path, files["model.gltf"])
        return [str(path)]
    # OBJ + MTL + PNG, named after the output's stem.
    stem = path.stem
    mtl_name, png_name = f"{stem}.mtl", f"{stem}.png"
    geom = mesh if isinstance(mesh, trimesh.Trimesh) else mesh.to_geometry()
    text, _ = trimesh.exchange.obj.export_obj(geom, include_normals=True, include_color=False,
                                              include_texture=True, return_texture=True,
                                              mtl_name=mtl_name, write_texture=False)
    mtl = (f"# woodbake: baked wood, sRGB baseColor\nnewmtl wood\nKa 1.000 1.000 1.000\nKd 1.000 1.000 1.000\n"
           f"Ks 0.040 0.040 0.040\nNs 20\nillum 2\nmap_Kd {png_name}\n")
    text = "\n".join(("usemtl wood" if ln.startswith("usemtl ") else ln) for ln in text.splitlines()) + "\n"
    write_bytes_atomic(path.parent / png_name, png_bytes(texture))
    write_bytes_atomic(path.parent / mtl_name, mtl.encode())
    write_bytes_atomic(path, text.encode())
    return [str(path), str(path.parent / mtl_name), str(path.parent / png_name)]
