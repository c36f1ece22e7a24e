"""Plain helpers shared by the test modules: paths, images, meshes, baked outputs, the CLI.

Imported as `from helpers import ...`: pytest puts tests/ (the folder of the root conftest.py) on
sys.path. Fixtures live in conftest.py; the contract's own statement in contract.py; the external
tools (glTF-Validator, a browser) in external.py.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from contract import srgb_decode, srgb_encode

from bake.colour import srgb_to_linear

ROOT = Path(__file__).resolve().parent.parent
#: Larger meshes and photos kept beside the checkout (not in the repository); tests that need them skip without.
SHARED = ROOT.parent / "shared" / "data"


def shared_path(*parts) -> Path:
    """A file of the shared data folder, or skip the test when it is absent."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not available (no shared data folder beside the checkout)")
    return p


# ----------------------------------------------------------------------------- images

def write_png(path: Path, srgb01: np.ndarray) -> Path:
    Image.fromarray(np.clip(np.round(srgb01 * 255), 0, 255).astype(np.uint8), "RGB").save(path)
    return path


def linear8(img) -> np.ndarray:
    """Linear light (float64) of 8-bit sRGB codes."""
    return srgb_decode(np.asarray(img, np.float64) / 255.0)


def specimen_linear(path) -> np.ndarray:
    """A specimen photo in linear light with row 0 at the bottom, as the contract reads it."""
    return linear8(Image.open(path).convert("RGB"))[::-1]


def object_mask(img: np.ndarray, background=(0, 0, 0), tol: int = 0) -> np.ndarray:
    """Pixels that differ from the background colour by more than ``tol`` in any channel."""
    diff = np.abs(img.astype(np.int16) - np.asarray(background, dtype=np.int16))
    return diff.max(axis=-1) > tol


def preview_mask(img: np.ndarray, tol: int = 3) -> np.ndarray:
    """The object's pixels in a preview render (off its grey background by more than ``tol``)."""
    from bake.preview.render import BACKGROUND_SRGB   # here: a stage's import error fails its tests only

    return object_mask(img, BACKGROUND_SRGB, tol)


def psnr(a, b, mask=None, *, peak: float = 1.0) -> float:
    """PSNR (dB) of b against a, values up to ``peak``, over ``mask`` if given; inf where they agree."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if mask is not None:
        a, b = a[mask], b[mask]
    mse = float(np.mean((a - b) ** 2)) if a.size else 0.0
    return float("inf") if mse == 0 else 10.0 * math.log10(peak ** 2 / mse)


def hue_chroma(rgb: np.ndarray):
    """HSV hue (degrees) and chroma (max - min) of (..., 3) values. Hue is unchanged by adding
    white or scaling, so in linear light it survives diffuse shading, white specular and
    blending with a grey background."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx, mn = rgb.max(-1), rgb.min(-1)
    ch = mx - mn
    safe = np.where(ch > 0, ch, 1.0)
    h = np.where(mx == r, ((g - b) / safe) % 6.0, np.where(mx == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
    return h * 60.0, ch


# ----------------------------------------------------------------------------- specimens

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


@lru_cache(maxsize=None)
def synthesized(style: str, seed: int, w: int = 256, h: int = 512, c: float | None = None) -> np.ndarray:
    """A procedural specimen (sRGB in [0, 1], read-only: one copy serves every test that asks)."""
    from bake.specimen import procedural   # here: a stage's import error fails its tests only

    img = procedural.synthesize(style, seed, w, h, c)
    img.setflags(write=False)
    return img


def synthetic_specimen(style: str = "pine_straight", w: int = 512, h: int = 384, seed: int = 3):
    """A procedural specimen as the library's `Specimen` (linear light, row 0 the bottom, centred)."""
    from bake.specimen import library, procedural   # here: a stage's import error fails its tests only

    px = srgb_to_linear(procedural.synthesize(style, seed, w, h)).astype(np.float32)
    return library.Specimen(pixels=np.ascontiguousarray(px[::-1]), path="mem", centre_u=w / 2)


# ----------------------------------------------------------------------------- meshes

def torus(major_sections: int = 48, minor_sections: int = 24) -> trimesh.Trimesh:
    """The tests' torus: major radius 1, minor radius 0.35."""
    return trimesh.creation.torus(1.0, 0.35, major_sections=major_sections, minor_sections=minor_sections)


def quad_obj(path: Path, w: float = 2.0, h: float = 4.0, uv=(0.0, 1.0)) -> Path:
    """A w x h quad in the y = 0 plane centred on the origin, UVs from uv[0] to uv[1] on both axes."""
    lo, hi = uv
    path.write_text(f"v {-w/2} 0 {-h/2}\nv {w/2} 0 {-h/2}\nv {w/2} 0 {h/2}\nv {-w/2} 0 {h/2}\n"
                    f"vt {lo} {lo}\nvt {hi} {lo}\nvt {hi} {hi}\nvt {lo} {hi}\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    return path


def tetra_obj(path: Path, scale: float = 1.0) -> Path:
    """A small closed tetrahedron as an OBJ (the cheapest mesh a batch can bake)."""
    s = scale
    path.write_text(f"v 0 0 0\nv {s} 0 0\nv 0 {s} 0\nv 0 0 {1.5 * s}\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    return path


def tetra_gltf(path: Path, buffer_uri: str, image_uri: str | None = None, buffer_file: Path | None = None) -> Path:
    """A closed tetrahedron as a .gltf whose buffer is the file `buffer_uri` (written to `buffer_file`, default
    beside `path`) and, with `image_uri`, a base colour image by that uri; the document is returned too."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.5]], np.float32)
    f = np.array([0, 2, 1, 0, 1, 3, 1, 2, 3, 2, 0, 3], np.uint32)
    buf = v.tobytes() + f.tobytes()
    (buffer_file or path.parent / buffer_uri).write_bytes(buf)
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"uri": buffer_uri, "byteLength": len(buf)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 48}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 1.5]},
                         {"bufferView": 1, "componentType": 5125, "count": 12, "type": "SCALAR"}]}
    if image_uri is not None:
        doc["images"] = [{"uri": image_uri}]
        doc["textures"] = [{"source": 0}]
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        doc["meshes"][0]["primitives"][0]["material"] = 0
    path.write_text(json.dumps(doc))
    return path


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


# ----------------------------------------------------------------------------- baked outputs

def load_baked(path) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A baked GLB/OBJ as (one trimesh mesh with V-up UVs, texture uint8 (H, W, 3))."""
    loaded = trimesh.load(str(path), process=False)
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry()
    mat = loaded.visual.material
    img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
    return loaded, np.asarray(img.convert("RGB"))


def mesh_bounds(path) -> np.ndarray:
    """(2, 3) lowest and highest corner of a mesh file's vertices, loaded as the bake loads it."""
    src = trimesh.load(str(path), process=False, force="mesh")
    return np.array([src.vertices.min(0), src.vertices.max(0)])


def texture_lookup(texture_srgb8: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an 8-bit sRGB texture at OBJ-style UVs (v up), in linear light."""
    h, w = texture_srgb8.shape[:2]
    lin = linear8(texture_srgb8)
    x = uv[:, 0] * w - 0.5
    y = (1 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0 = np.clip(x0, 0, w - 1).astype(int)
    i1 = np.clip(x0 + 1, 0, w - 1).astype(int)
    j0 = np.clip(y0, 0, h - 1).astype(int)
    j1 = np.clip(y0 + 1, 0, h - 1).astype(int)
    return ((lin[j0, i0] * (1 - fx) + lin[j0, i1] * fx) * (1 - fy) + (lin[j1, i0] * (1 - fx) + lin[j1, i1] * fx) * fy)


def uv_seams(mesh) -> list[tuple]:
    """Edges shared by two triangles with different UVs (UV seams): per seam (a0, a1, ac, fa, b0, b1,
    bc, fb): each side's two edge ends (lower 3D position first), its third corner and its face."""
    v = np.round(mesh.vertices, 9)
    _, pos = np.unique(v, axis=0, return_inverse=True)
    pos = pos.reshape(-1)
    edges = {}
    for fi, tri in enumerate(mesh.faces):
        for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            lo, hi = (tri[a], tri[b]) if pos[tri[a]] < pos[tri[b]] else (tri[b], tri[a])
            edges.setdefault((pos[lo], pos[hi]), []).append((lo, hi, tri[c], fi))
    out = []
    uv = mesh.visual.uv
    for sides in edges.values():
        if len(sides) == 2:
            (a0, a1, ac, fa), (b0, b1, bc, fb) = sides
            if np.abs(uv[[a0, a1]] - uv[[b0, b1]]).max() > 1e-6:
                out.append((a0, a1, ac, fa, b0, b1, bc, fb))
    return out


def seam_rms(out, trim: float = 0.0) -> float:
    """RMS (8-bit sRGB in [0, 1]) of the difference of the two sides' lookups along every UV seam of a bake,
    without its largest `trim` share of seam points (a point on a ring edge sharper than a texel differs by
    half the edge's contrast under any filter: one such point of hundreds would decide the RMS)."""
    mesh, texture = load_baked(out)
    uv = mesh.visual.uv
    pairs = [(uv[[a0, a1]], uv[[b0, b1]]) for a0, a1, _, _, b0, b1, _, _ in uv_seams(mesh)]
    assert len(pairs) > 10
    t = np.linspace(0.02, 0.98, 25)[:, None]
    diffs = np.concatenate([srgb_encode(texture_lookup(texture, a[0] + t * (a[1] - a[0])))
                            - srgb_encode(texture_lookup(texture, b[0] + t * (b[1] - b[0]))) for a, b in pairs])
    sq = np.sort(np.sum(diffs ** 2, axis=1))
    sq = sq[:len(sq) - int(trim * len(sq))]
    return float(np.sqrt(np.mean(sq) / diffs.shape[1]))


def bake_small(folder: Path, src, name: str = "a.glb", **options) -> tuple[Path, dict]:
    """(path, summary) of `src` baked to folder/name, 256 px and 4 samples unless `options` say otherwise."""
    from bake.options import BakeOptions   # here: a stage's import error fails its tests only
    from bake.pipeline import bake_file

    out = folder / name
    return out, bake_file(src, out, BakeOptions(**{"resolution": 256, "samples": 4, **options}))


# ----------------------------------------------------------------------------- the command line

def woodbake_subprocess(*args, cwd=None, env=None) -> subprocess.CompletedProcess:
    """`python -m bake ARGS` in a child process (text output captured), with a random hash seed so
    that no output may depend on it; `env` entries are added to the environment."""
    return subprocess.run([sys.executable, "-m", "bake", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONHASHSEED": "random", **(env or {})}, timeout=900)


def strict_json(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (they are not JSON)."""
    def bad(name):
        raise ValueError(f"non-JSON constant {name} in the output")
    return json.loads(text, parse_constant=bad)
