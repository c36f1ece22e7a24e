"""Export the baked asset: GLB / glTF (PBR baseColor texture) or OBJ + MTL + PNG, atomically.

Textures in the bake's `texture_format` (bake.export.encode): png (default), jpeg (glTF core
`image/jpeg`), webp (glTF: EXT_texture_webp over PNG fallbacks; OBJ: .webp files), ktx2 (glTF only:
KHR_texture_basisu over PNG fallbacks, bake.export.ktx2).

UVs are kept OBJ-style (v up) throughout; the glTF writer (`bake.export.gltf`) flips v, so the GLB and
the OBJ of one bake show the same texel at the same surface point.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from bake.texture import grid as grid_mod
from bake.errors import UsageError
from bake.export import gltf as gltf_mod
from bake.export.encode import MIME, SUFFIX, encode
from bake.export.png import encode_png
from bake.files import signals_deferred, write_bytes_atomic, write_set_atomic
from bake.export.ktx2 import encode_ktx2
from bake.export.pbr import gltf_extra, map_entries, obj_map_files
from bake.texture.pbr import needs_tangents

FORMATS = {".glb": "glb", ".gltf": "gltf", ".obj": "obj"}   # output suffix -> format: the one table
OUTPUT_FORMATS = tuple(FORMATS.values())
ROUGHNESS = 0.6


def textured_mesh(vertices, faces, normals, uv, texture: np.ndarray, name: str = "wood"):
    """A trimesh mesh carrying the baked texture as a PBR baseColor map (metallic 0, rough 0.6)."""
    import trimesh  # lazy: only the OBJ writer uses trimesh (its imports cost ~0.6 s; GLB/glTF need none)
    from PIL import Image  # lazy: as trimesh above
    image = Image.fromarray(np.ascontiguousarray(texture), mode="RGB")
    material = trimesh.visual.material.PBRMaterial(
        name=name, baseColorTexture=image, baseColorFactor=[255, 255, 255, 255],
        metallicFactor=0.0, roughnessFactor=ROUGHNESS)
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, np.float64), faces=np.asarray(faces, np.int64),
                           vertex_normals=np.asarray(normals, np.float64), process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.asarray(uv, np.float64), material=material)
    return mesh


def wood_material(texture: np.ndarray, name: str = "wood"):
    """The one PBR material every part shares (trimesh writes it, and its image, once)."""
    import trimesh  # lazy: as in textured_mesh
    from PIL import Image  # lazy: as in textured_mesh
    image = Image.fromarray(np.ascontiguousarray(texture), mode="RGB")
    return trimesh.visual.material.PBRMaterial(
        name=name, baseColorTexture=image, baseColorFactor=[255, 255, 255, 255],
        metallicFactor=0.0, roughnessFactor=ROUGHNESS)


def png_bytes(texture: np.ndarray) -> bytes:
    """The texture as PNG (bake.export.png: parallel deflate)."""
    return encode_png(texture)


def format_of(path: str | os.PathLike) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"output {path} has an unknown type {suffix or '(none)'}: use .glb, .gltf or .obj")
    return FORMATS[suffix]


def side_files(path: str | os.PathLike, texture_format: str = "png", maps=("base", "roughness", "normal")) -> list[Path]:
    """The files an OBJ output `path` writes beside itself: its MTL, its colour texture and the roughness /
    normal maps of `maps`, in `texture_format`. GLB and glTF outputs are one file: none."""
    path = Path(path)
    if format_of(path) != "obj":
        return []
    sfx = SUFFIX[texture_format]
    tails = [""] + [f"_{m}" for m in ("roughness", "normal") if m in maps]
    return [path.with_suffix(".mtl")] + [path.parent / f"{path.stem}{t}{sfx}" for t in tails]


def foreign_side_files(path: str | os.PathLike, texture_format: str = "png", maps=("base", "roughness", "normal"),
                       files=None) -> list[Path]:
    """The side files of the OBJ output `path` (`files`, else `side_files`) that exist and are not
    woodbake's: the set is woodbake's when its MTL is (written by `export`, first line `# woodbake`), so a
    re-bake replaces it; any other file of those names (a user's photo.png beside `-o photo.obj`) would be
    overwritten."""
    files = [p for p in (files if files is not None else side_files(path, texture_format, maps)) if os.path.lexists(p)]
    if not files:
        return []
    mtl = Path(path).with_suffix(".mtl")
    try:
        ours = mtl.is_file() and mtl.open("rb").read(len(MTL_HEADER)) == MTL_HEADER
    except OSError:
        ours = False
    return [p for p in files if not ours or not p.is_file()]


MTL_HEADER = b"# woodbake: baked wood"


def check_side_files(output: Path, texture_format: str = "png", maps=("base", "roughness", "normal")) -> None:
    """Refuse an OBJ output whose MTL or textures would overwrite files that are not woodbake's (usage, exit 2)."""
    foreign = foreign_side_files(output, texture_format, maps)
    if foreign:
        raise UsageError(f"output {output} would overwrite {foreign[0]}, which woodbake did not write: choose "
                         "another -o, or move that file")


def _obj_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(name)) or "part"


KTX2_KIND = {"normal": "normal"}   # map name -> bake.export.ktx2 kind; the other maps are "data"


def check_texture_format(texture_format: str, fmt: str) -> None:
    """UsageError for a texture format the output format cannot carry (KTX2 needs glTF's KHR_texture_basisu)."""
    if fmt == "obj" and texture_format == "ktx2":
        raise UsageError("--texture-format ktx2 is for glTF / GLB output (KHR_texture_basisu): write a .glb, "
                         "or use png, jpeg or webp for OBJ")


def _png_fallback(texture_format: str, fmt: str) -> bool:
    """Whether the colour is (also) a PNG: png, and a glTF's fallback under WebP or KTX2."""
    return texture_format == "png" or (texture_format in ("webp", "ktx2") and fmt != "obj")


def colour_bytes(texture: np.ndarray, texture_format: str, fmt: str) -> tuple[bytes | None, bytes | None]:
    """(PNG bytes, other-format bytes) of the colour a bake of output format `fmt` needs: PNG for png
    and for a glTF's WebP or KTX2 fallback; the JPEG / WebP file for jpeg and webp (KTX2 is encoded with
    the maps, in `export_asset`)."""
    png = png_bytes(texture) if _png_fallback(texture_format, fmt) else None
    coded = encode(texture, texture_format, "colour") if texture_format in ("jpeg", "webp") else None
    return png, coded


def export_asset(geom, texture: np.ndarray, path: str | os.PathLike, *, parts=None, gltf=None, name: str = "wood",
                 up: str = "y", png: bytes | None = None, pbr: dict | None = None, texture_format: str = "png",
                 coded: bytes | None = None, normal_convention: str = "gl", ktx2: dict | None = None) -> list[str]:
    """Write the baked asset to `path`; returns every file written. `geom` holds world-space
    `vertices`, `faces`, `normals` and OBJ-style `uv` (an atlas).

    GLB / glTF: written here (`bake.export.gltf`): the input's scene when `gltf` (its `GltfInfo`) is known
    (nodes, names, transforms, one mesh per input mesh with one primitive per input primitive),
    else one node and mesh per part; `up="z"` turns a Z-up asset to glTF's Y-up. OBJ keeps the
    input's frame, an `o NAME` line per part. `png`: the texture already encoded (`png_bytes`).
    `pbr`: the PBR maps of `bake.texture.pbr` (None: the colour-only asset); see bake.export.pbr.
    `texture_format`: png, jpeg, webp or ktx2 (glTF only) for every texture; `coded`: the colour already in
    that format (`colour_bytes`). `normal_convention`: the OBJ normal map's, gl or dx (glTF's is always gl).
    `ktx2`: the encoder's settings (`bake.export.ktx2.encode_ktx2`'s quality, compression, level).
    """
    path = Path(path)
    fmt = format_of(path)
    tf = texture_format
    check_texture_format(tf, fmt)
    grid = int(getattr(geom, "grid", 1))
    face_page = grid_mod.face_pages(geom.uv, geom.faces, grid) if grid > 1 else None
    if grid == 1 and tf in ("jpeg", "webp") and coded is None:
        coded = encode(texture, tf, "colour")
    if grid == 1 and _png_fallback(tf, fmt):
        png = png if png is not None else png_bytes(texture)
    if fmt == "obj":   # the OBJ, MTL, colour and maps in memory, then written as one set (bake.files)
        return _export_obj(geom, texture, path, parts, pbr, tf, png if tf == "png" else coded, normal_convention,
                           face_page, grid)
    used = [int(k) for k in np.unique(face_page)] if face_page is not None else [0]
    sets, ktx2_jobs = [], []
    for k in used:   # one texture set per page (several atlases, bake.atlas.pages); usually one
        tex_k, pbr_k, png_k, coded_k = _page(texture, pbr, grid, k, tf, fmt, png, coded)
        entries = map_entries(pbr_k) if pbr_k is not None else []
        alternates = None
        if tf == "webp":
            alternates = (MIME["webp"], [coded_k] + [encode(img, "webp", "data") for _, img in entries])
        if tf == "ktx2":   # encoded below, every page's at once
            ktx2_jobs.append([(tex_k, "colour")] + [(img, KTX2_KIND.get(m, "data")) for m, img in entries])
        sets.append({"image": coded_k if tf == "jpeg" else png_k, "mime": MIME["jpeg" if tf == "jpeg" else "png"],
                     "extra": gltf_extra(pbr_k, "jpeg" if tf == "jpeg" else "png") if pbr_k is not None else None,
                     "alternates": alternates})
    if ktx2_jobs:   # every texture's KTX2 at once, one encoder per core
        coded_all = encode_ktx2([job for page in ktx2_jobs for job in page], **(ktx2 or {}))
        for page, jobs in zip(sets, ktx2_jobs):
            page["alternates"], coded_all = (MIME["ktx2"], coded_all[:len(jobs)]), coded_all[len(jobs):]
    if face_page is not None:   # each page's UVs in its own square, materials numbered from 0
        geom, face_page = _paged_geom(geom, face_page, grid, used)
    tangents = pbr["tangents"] if pbr is not None and needs_tangents(pbr["maps"]) else None
    doc, binary = gltf_mod.scene_doc(geom, parts or [], gltf, sets, name=name, up=up, face_page=face_page,
                                     tangents=tangents)
    data = gltf_mod.glb_bytes(doc, binary) if fmt == "glb" else gltf_mod.gltf_bytes(doc, binary)
    write_bytes_atomic(path, data)
    return [str(path)]


def _export_obj(geom, texture, path: Path, parts, pbr, tf: str, image, convention: str, face_page, grid: int):
    """The OBJ, its MTL and every page's colour and maps, written as one set; returns the files."""
    used = [int(k) for k in np.unique(face_page)] if face_page is not None else [0]
    materials, maps, first = [], {}, texture
    for i, k in enumerate(used):
        tex_k, pbr_k, png_k, coded_k = _page(texture, pbr, grid, k, tf, "obj", image if tf == "png" else None,
                                             None if tf == "png" else image)
        tag = f"_{i + 1}" if i else ""          # page 1 keeps the names of a one-atlas bake
        lines = []
        if pbr_k is not None:
            files_k, lines = obj_map_files(path, pbr_k, tf, convention, tag=tag)
            maps.update(files_k)
        materials.append((tag, png_k if tf == "png" else coded_k, lines))
        first = tex_k if i == 0 else first
    if face_page is not None:
        geom, face_page = _paged_geom(geom, face_page, grid, used)
    mesh = textured_mesh(geom.vertices, geom.faces, geom.normals, geom.uv, first)
    files = obj_files(mesh, path, parts=parts, materials=materials, suffix=SUFFIX[tf], face_page=face_page)
    names = [str(p) for p in files] + [str(p) for p in maps]
    files.update(maps)
    foreign = foreign_side_files(path, files=[p for p in files if p != path]) if grid > 1 else []
    if foreign:   # a page's file names are known only now: checked before anything is written
        raise UsageError(f"output {path} would overwrite {foreign[0]}, which woodbake did not write: choose "
                         "another -o, or move that file")
    stale = [p for p in _previous_textures(path) if p not in files]
    write_set_atomic(files, last=path)
    for p in stale:   # the pages of an earlier bake of this set that this one has not
        with contextlib.suppress(OSError):
            p.unlink()
    return names


def _previous_textures(path: Path) -> list[Path]:
    """The textures the OBJ set at `path` now names, when its MTL is woodbake's: plain file names beside it."""
    mtl = path.with_suffix(".mtl")
    try:
        with mtl.open("rb") as fh:
            text = fh.read(1 << 20)
    except OSError:
        return []
    if not text.startswith(MTL_HEADER):
        return []
    out = []
    for line in text.decode("utf-8", "replace").splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] in ("map_Kd", "map_Pr", "norm") and Path(parts[1]).name == parts[1] \
                and parts[1].startswith(path.stem) and parts[1] not in ("..", "."):
            out.append(path.parent / parts[1])
    return out


def _page(texture, pbr, grid: int, k: int, tf: str, fmt: str, png, coded):
    """(colour, PBR maps, PNG bytes, other-format bytes) of page `k` of a bake of `grid` x `grid` pages;
    the whole bake's own when there is one page (`png`, `coded`: already encoded)."""
    if grid == 1:
        return texture, pbr, png, coded
    tex = grid_mod.crop(texture, grid, k)
    if pbr is not None:
        pbr = {**pbr, "images": {n: (grid_mod.crop(v, grid, k) if v is not None else None)
                                 for n, v in pbr["images"].items()}}
    return (tex, pbr, png_bytes(tex) if _png_fallback(tf, fmt) else None,
            encode(tex, tf, "colour") if tf in ("jpeg", "webp") else None)


def _paged_geom(geom, face_page: np.ndarray, grid: int, used: list[int]):
    """`geom` with every vertex's UV in its page's own square (a vertex lies on one page: charts never
    cross pages), and the faces' pages numbered 0.. in the order of `used`."""
    vpage = np.zeros(len(geom.uv), np.int64)
    vpage[np.asarray(geom.faces).reshape(-1)] = np.repeat(face_page, 3)
    local = np.asarray(geom.uv, np.float64) * grid - np.column_stack([vpage % grid, vpage // grid])
    return replace(geom, uv=local), np.searchsorted(used, face_page)


def export(mesh, texture: np.ndarray, path: str | os.PathLike, parts=None, png: bytes | None = None,
           suffix: str = ".png") -> list[str]:
    """Write `mesh` (a trimesh Trimesh or Scene) to `path` in the format its suffix names; returns every
    file written.

    `parts` (OBJ, one mesh): an `o NAME` line before each part's run of faces. OBJ: `png` is the
    texture file's bytes, `suffix` its type (.png, .jpg or .webp).
    """
    import trimesh  # lazy: as in textured_mesh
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
    files = obj_files(mesh, path, parts=parts, png=png if png is not None else png_bytes(texture), suffix=suffix)
    write_set_atomic(files, last=path)
    return [str(p) for p in files]


def obj_files(mesh, path: Path, parts=None, png: bytes | None = None, suffix: str = ".png", materials=None,
              face_page=None) -> dict:
    """{path: bytes} of an OBJ output: the OBJ, its MTL and its colour textures, in the order `export`
    lists them. `png`: the colour file's bytes (one material, "wood"); or `materials`, one per page of
    several atlases: (file tag, colour bytes, extra MTL lines (the PBR maps)), named wood_1.., used by
    the faces of `face_page`. trimesh's OBJ writer runs with SIGINT / SIGTERM held: it catches every
    exception around its UV block, a KeyboardInterrupt too, and would write an OBJ without UVs."""
    import trimesh  # lazy: as in textured_mesh
    path = Path(path)
    stem = path.stem
    mtl_name = f"{stem}.mtl"
    materials = materials if materials is not None else [("", png, [])]
    several = len(materials) > 1
    geom = mesh if isinstance(mesh, trimesh.Trimesh) else mesh.to_geometry()
    with signals_deferred():
        text, _ = trimesh.exchange.obj.export_obj(geom, include_normals=True, include_color=False,
                                                  include_texture=True, return_texture=True,
                                                  mtl_name=mtl_name, write_texture=False)
    if "\nvt " not in text or f"mtllib {mtl_name}" not in text:   # a failure trimesh caught and went on from
        raise RuntimeError("trimesh's OBJ writer left out the texture coordinates or the material")
    mtl = [f"{MTL_HEADER.decode()}, sRGB baseColor"]
    out_files = {path: b""}
    for i, (tag, data, extra) in enumerate(materials):
        image_name = f"{stem}{tag}{suffix}"
        mtl += [f"newmtl wood_{i + 1}" if several else "newmtl wood", "Ka 1.000 1.000 1.000", "Kd 1.000 1.000 1.000",
                "Ks 0.040 0.040 0.040", "Ns 20", "illum 2", f"map_Kd {image_name}", *extra]
        out_files[path.parent / image_name] = data
    lines = [ln for ln in text.splitlines() if not ln.startswith("usemtl ")
             and not (parts and ln.startswith(("o ", "g ")))]
    starts = {p.face_start: p.name for p in parts} if parts and len(parts) > 1 else {}
    out, nface, page = [], 0, None
    for ln in lines:
        if ln.startswith("f "):
            if nface in starts:
                out.append(f"o {_obj_name(starts[nface])}")
            now = int(face_page[nface]) if several else 0
            if now != page or nface in starts:       # a material line at each part and each change of page
                out.append(f"usemtl wood_{now + 1}" if several else "usemtl wood")
                page = now
            nface += 1
        out.append(ln)
    out_files[path] = ("\n".join(out) + "\n").encode()
    out_files[path.parent / mtl_name] = ("\n".join(mtl) + "\n").encode()
    return {k: out_files[k] for k in [path, path.parent / mtl_name] + [p for p in out_files if p.suffix != ".mtl" and p != path]}
