"""Writing the PBR maps of bake.texture.pbr: glTF material, textures and TANGENT; OBJ MTL PBR lines.

glTF: baseColorTexture (sRGB), metallicRoughnessTexture (linear: G roughness, B metallic 0, R 1),
normalTexture (tangent space, OpenGL convention: green along the bitangent cross(N, T) w, which
runs along +v of the image), KHR_materials_clearcoat (varnished) and KHR_materials_anisotropy
(anisotropyTexture: RG the fibre direction in tangent/bitangent space, B its strength), and the
TANGENT attribute the normal and anisotropy maps were encoded against (so viewers need not
generate MikkTSpace and glTF-Validator has nothing to warn about).

OBJ: `<stem>_roughness.png` (grey) and `<stem>_normal.png` beside the colour, with the MTL PBR
extension lines `Pm 0`, `map_Pr` and `norm` (OBJ has no tangents: a viewer makes its own).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bake.export.encode import SUFFIX, encode
from bake.texture.pbr import material, needs_tangents


def local_tangents(tangents: np.ndarray, to_local: np.ndarray, rot: np.ndarray | None, normals: np.ndarray) -> np.ndarray:
    """Tangents (V, 4) in a primitive's frame: xyz turned like directions by `to_local` and `rot`,
    made perpendicular to the written (unit) `normals` and unit; w flips where the frame mirrors."""
    t = np.asarray(tangents[:, :3], np.float64)
    w = np.asarray(tangents[:, 3], np.float64)
    lin = np.asarray(to_local, np.float64)[:3, :3]
    if not np.allclose(lin, np.eye(3)):
        t = t @ lin.T
        if np.linalg.det(lin) < 0:
            w = -w
    if rot is not None:
        t = t @ rot.T
    n = np.asarray(normals, np.float64)
    t = t - np.sum(t * n, axis=1, keepdims=True) * n
    ln = np.linalg.norm(t, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    alt = helper - np.sum(helper * n, axis=1, keepdims=True) * n
    t = np.where(ln > 1e-9, t / np.maximum(ln, 1e-300), alt / np.maximum(np.linalg.norm(alt, axis=1, keepdims=True), 1e-300))
    out = np.column_stack([t, np.where(w < 0, -1.0, 1.0)]).astype(np.float32)
    out[:, :3] /= np.linalg.norm(out[:, :3], axis=1, keepdims=True)
    return out


KEY = {"roughness": "mr", "normal": "normal", "anisotropy": "anisotropy"}   # map name -> pbr["images"] key


def map_images(pbr: dict) -> list[np.ndarray]:
    """The map images of a PBR bake in texture order after the base colour (bake.texture.pbr.material)."""
    return [img for _, img in map_entries(pbr)]


def map_entries(pbr: dict) -> list[tuple[str, np.ndarray]]:
    """(map name, image) of a PBR bake's maps in texture order after the base colour."""
    _, order, _ = material(pbr["maps"], pbr["finish"])
    return [(m, pbr["images"][KEY[m]]) for m in order]


def gltf_extra(pbr: dict, fmt: str = "png") -> dict:
    """What bake.export.gltf.scene_doc needs of a PBR bake: tangents (when a map needs them), material, images
    (encoded as `fmt`: png or jpeg; webp's and ktx2's fallback is the PNG, their own images come by `add_alternates`)."""
    mat, _, used = material(pbr["maps"], pbr["finish"])
    if fmt == "jpeg" and "metallicRoughnessTexture" in mat["pbrMetallicRoughness"]:
        # JPEG leaves the texture's B (metallic, 0) up to 8/255: metallicFactor 0 keeps the wood dielectric
        mat["pbrMetallicRoughness"]["metallicFactor"] = 0.0
    images = [encode(img, fmt, "data") for img in map_images(pbr)]
    return {"tangents": pbr["tangents"] if needs_tangents(pbr["maps"]) else None, "material": mat,
            "images": images, "extensions": used}


def _offset(obj, by: int):
    """A copy of a material with every texture reference (`{"index": i, ...}`) moved on by `by`."""
    if isinstance(obj, dict):
        return {k: (v + by if k == "index" and isinstance(v, int) else _offset(v, by)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_offset(v, by) for v in obj]
    return obj


def add_material(doc: dict, buf, colour: bytes, extra: dict | None, mime: str = "image/png", name: str = "wood") -> None:
    """Append one material with its textures and images to a scene_doc document: the colour (`colour`,
    of type `mime`) and, with `extra` (gltf_extra), the PBR maps; texture references are the document's."""
    first = len(doc["textures"])
    images = [colour] + (list(extra["images"]) if extra else [])
    for data in images:
        doc["images"].append({"bufferView": buf.view(data), "mimeType": mime})
        doc["textures"].append({"sampler": 0, "source": len(doc["images"]) - 1})
    if extra:
        mat = _offset(extra["material"], first)
        if extra["extensions"]:
            doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | set(extra["extensions"]))
    else:
        mat = {"pbrMetallicRoughness": {"baseColorTexture": {"index": first}, "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                        "metallicFactor": 0.0, "roughnessFactor": 0.6}}
    doc["materials"].append({"name": name, **{k: v for k, v in mat.items() if k != "name"}})


ALTERNATES = {"image/webp": "EXT_texture_webp", "image/ktx2": "KHR_texture_basisu"}   # MIME -> texture extension


def add_alternates(doc: dict, buf, images: list[bytes], mime: str) -> None:
    """The last `len(images)` textures of a scene_doc document in a second format over their PNG (or JPEG)
    fallbacks: each keeps its `source` and gets `extensions.<EXT_texture_webp | KHR_texture_basisu>.source`
    = its image of `images` (of type `mime`), appended after; the extension is used, not required, so a
    viewer without it (Blender's importer for KTX2) loads the fallbacks."""
    ext = ALTERNATES[mime]
    if len(images) > len(doc["textures"]):
        raise ValueError(f"{len(images)} {mime} images for {len(doc['textures'])} textures")
    for tex, data in zip(doc["textures"][len(doc["textures"]) - len(images):], images):
        doc["images"].append({"bufferView": buf.view(data), "mimeType": mime})
        tex["extensions"] = {ext: {"source": len(doc["images"]) - 1}}
    doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | {ext})


def obj_map_files(path, pbr: dict, fmt: str = "png", convention: str = "gl", tag: str = "") -> tuple[dict, list[str]]:
    """The OBJ's roughness and normal maps ({path: `fmt` bytes}) and their MTL lines (for the caller to
    append to the MTL and write with the rest of the set, bake.files.write_set_atomic). `convention` dx:
    the normal map's green inverted (255 - g: the bitangent's sign flipped, DirectX / Unreal). `tag`:
    after the stem in the file names (a page of several atlases)."""
    path = Path(path)
    stem = path.stem + tag
    lines = ["Pm 0.000"]
    files = {}
    if "roughness" in pbr["maps"]:
        name = f"{stem}_roughness{SUFFIX[fmt]}"
        grey = np.repeat(pbr["images"]["mr"][..., 1:2], 3, axis=2)
        files[path.parent / name] = encode(np.ascontiguousarray(grey), fmt, "data")
        lines.append(f"map_Pr {name}")
    if "normal" in pbr["maps"]:
        name = f"{stem}_normal{SUFFIX[fmt]}"
        nrm = pbr["images"]["normal"]
        if convention == "dx":
            nrm = nrm.copy()
            nrm[..., 1] = 255 - nrm[..., 1]
        files[path.parent / name] = encode(nrm, fmt, "data")
        lines.append(f"norm {name}")
    return files, lines
