"""PBR maps: roughness, normal and anisotropy maps baked beside the colour.

Everything is read back from the written GLB, as a viewer reads it: the images, and POSITION,
NORMAL, TANGENT, TEXCOORD_0 and the indices, decoded with the glTF conventions (v down, bitangent
cross(N, T) w, OpenGL green). The references are independent of the kernel: the procedural
specimens' own latewood density (bake.synth) evaluated by the numpy statement of eq. 1-6
(bake.wood.evaluate), the Khronos glTF-Validator, and the two sides of every UV seam.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import external as ext
from helpers import bake_small

from bake.mesh.gltf import read_doc
from bake.options import BakeOptions
from bake.pipeline import bake_file
from bake.specimen import procedural as synth
from bake.wood.model import WoodParams, evaluate
from bake.wood.placement import Placement

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "examples" / "sphere.obj"
VASE = ROOT / "examples" / "vase.obj"
SMALL = dict(resolution=256, samples=4)
_COMP = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


class Glb:
    """The JSON, images and first primitive's arrays of a GLB."""

    def __init__(self, path):
        self.doc, self.bin = read_doc(Path(path))

    def image(self, i: int) -> np.ndarray:
        v = self.doc["bufferViews"][self.doc["images"][i]["bufferView"]]
        data = self.bin[v.get("byteOffset", 0): v.get("byteOffset", 0) + v["byteLength"]]
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))

    def texture(self, ref: dict) -> np.ndarray:
        return self.image(self.doc["textures"][ref["index"]]["source"])

    def accessor(self, i: int) -> np.ndarray:
        a = self.doc["accessors"][i]
        v = self.doc["bufferViews"][a["bufferView"]]
        n = _N[a["type"]]
        arr = np.frombuffer(self.bin, _COMP[a["componentType"]], a["count"] * n, v.get("byteOffset", 0))
        return arr.reshape(a["count"], n) if n > 1 else arr

    def primitive(self, mesh: int = 0, prim: int = 0) -> dict:
        p = self.doc["meshes"][mesh]["primitives"][prim]
        out = {k: self.accessor(i).astype(np.float64) for k, i in p["attributes"].items()}
        out["indices"] = self.accessor(p["indices"]).reshape(-1, 3).astype(np.int64)
        return out

    @property
    def material(self) -> dict:
        return self.doc["materials"][0]


def _bilinear(img: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The viewer's bilinear (clamped) lookup at glTF UVs (s right, t down), float (N, C)."""
    h, w = img.shape[:2]
    x = np.clip(s * w - 0.5, 0, w - 1)
    y = np.clip(t * h - 0.5, 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(int), w - 2)
    y0 = np.minimum(np.floor(y).astype(int), h - 2)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    f = img.astype(np.float64)
    return ((f[y0, x0] * (1 - fx) + f[y0, x0 + 1] * fx) * (1 - fy)
            + (f[y0 + 1, x0] * (1 - fx) + f[y0 + 1, x0 + 1] * fx) * fy)


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def decoded_normals(glb: Glb, faces: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Object-space shading normals at points (face, barycentrics) as a viewer decodes the normal map:
    n = normalize(m.x T + m.y B + m.z N), T, B = cross(N, T) w and N interpolated and normalised."""
    p = glb.primitive()
    tri = p["indices"][faces]                                  # (K, 3)
    w = bary[:, :, None]
    uv = np.sum(p["TEXCOORD_0"][tri] * w, axis=1)
    n = _unit(np.sum(p["NORMAL"][tri] * w, axis=1))
    tg = p["TANGENT"][tri]
    t = _unit(np.sum(tg[..., :3] * w, axis=1))
    b = _unit(np.sum(np.cross(p["NORMAL"][tri], tg[..., :3]) * tg[..., 3:4] * w, axis=1))
    m = _bilinear(glb.texture(glb.material["normalTexture"]), uv[:, 0], uv[:, 1]) / 255.0 * 2.0 - 1.0
    return _unit(m[:, :1] * t + m[:, 1:2] * b + m[:, 2:3] * n)


def seam_points(glb: Glb, per_edge: int = 7):
    """Points on UV seams: for every edge whose two faces have different UVs for the same positions,
    `per_edge` points along it, as (face, barycentrics) on each side."""
    p = glb.primitive()
    f = p["indices"]
    key = np.round(p["POSITION"] * 1e5).astype(np.int64)
    _, pid = np.unique(key, axis=0, return_inverse=True)
    pid = pid.reshape(-1)
    edges = {}
    for fi, tri in enumerate(f):
        for a, b in ((0, 1), (1, 2), (2, 0)):
            k = tuple(sorted((pid[tri[a]], pid[tri[b]])))
            edges.setdefault(k, []).append((fi, a, b))
    ts = (np.arange(per_edge) + 0.5) / per_edge
    fa, fb, ba, bb = [], [], [], []
    for k, sides in edges.items():
        if len(sides) != 2:
            continue
        (f1, a1, b1), (f2, a2, b2) = sides
        v1 = (f[f1][a1], f[f1][b1])
        v2 = (f[f2][a2], f[f2][b2])
        if set(v1) == set(v2):        # same vertices: not a seam
            continue
        if pid[v2[0]] != pid[v1[0]]:  # orient side 2 like side 1
            a2, b2 = b2, a2
        for t in ts:
            x1 = np.zeros(3)
            x1[a1], x1[b1] = 1 - t, t
            x2 = np.zeros(3)
            x2[a2], x2[b2] = 1 - t, t
            fa.append(f1)
            fb.append(f2)
            ba.append(x1)
            bb.append(x2)
    return np.array(fa), np.array(ba), np.array(fb), np.array(bb)


def covered(glb: Glb) -> np.ndarray:
    """Texels inside some UV triangle (texel centres), from the file's own UVs."""
    p = glb.primitive()
    img = glb.image(0)
    h, w = img.shape[:2]
    mask = np.zeros((h, w), bool)
    uv = p["TEXCOORD_0"] * [w, h]
    ys, xs = np.mgrid[0:h, 0:w]
    cx, cy = xs.ravel() + 0.5, ys.ravel() + 0.5
    for tri in p["indices"]:
        a, b, c = uv[tri]
        x0, x1 = int(max(min(a[0], b[0], c[0]), 0)), int(min(max(a[0], b[0], c[0]) + 1, w))
        y0, y1 = int(max(min(a[1], b[1], c[1]), 0)), int(min(max(a[1], b[1], c[1]) + 1, h))
        if x1 <= x0 or y1 <= y0:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        px, py = xx + 0.5, yy + 0.5
        d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(d) < 1e-12:
            continue
        l1 = ((b[1] - c[1]) * (px - c[0]) + (c[0] - b[0]) * (py - c[1])) / d
        l2 = ((c[1] - a[1]) * (px - c[0]) + (a[0] - c[0]) * (py - c[1])) / d
        inside = (l1 >= 0) & (l2 >= 0) & (1 - l1 - l2 >= 0)
        mask[y0:y1, x0:x1] |= inside
    del cx, cy
    return mask


# ----------------------------------------------------------------------------- tests


def test_maps_base_is_the_colour_only_bake(tmp_path):
    """--maps base writes the colour-only asset (no TANGENT, one image, roughnessFactor 0.6), and the
    full bake's base colour is that very texture, byte for byte (the one pass changes no colour)."""
    base, s0 = bake_small(tmp_path, VASE, "base.glb", maps="base")
    full, s1 = bake_small(tmp_path, VASE, "full.glb")
    g0, g1 = Glb(base), Glb(full)
    assert s0["maps"] == ["base"] and s1["maps"] == ["base", "roughness", "normal"]
    assert len(g0.doc["images"]) == 1 and "TANGENT" not in g0.doc["meshes"][0]["primitives"][0]["attributes"]
    assert g0.material["pbrMetallicRoughness"]["roughnessFactor"] == 0.6 and "normalTexture" not in g0.material
    assert "extensionsUsed" not in g0.doc
    assert np.array_equal(g0.image(0), g1.image(0))
    assert len(g1.doc["images"]) == 3 and "TANGENT" in g1.doc["meshes"][0]["primitives"][0]["attributes"]
    assert s0["samples_evaluated"] == s1["samples_evaluated"]


@pytest.mark.parametrize("finish", ["raw", "oiled", "varnished"])
def test_pbr_glb_passes_the_validator(tmp_path, finish):
    """glTF-Validator: 0 errors, 0 warnings, with TANGENT and (glossy) clearcoat + anisotropy."""
    out, s = bake_small(tmp_path, VASE, f"{finish}.glb", finish=finish)
    report = ext.assert_valid_gltf(out)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, ext.issue_summary(report)
    g = Glb(out)
    ext_used = set(g.doc.get("extensionsUsed", []))
    assert ext_used == {"raw": set(), "oiled": {"KHR_materials_anisotropy"},
                        "varnished": {"KHR_materials_anisotropy", "KHR_materials_clearcoat"}}[finish]
    assert "metallicRoughnessTexture" in g.material["pbrMetallicRoughness"] and "normalTexture" in g.material
    t = g.primitive()["TANGENT"]
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1, atol=1e-5) and set(np.unique(t[:, 3])) <= {-1.0, 1.0}
    assert np.allclose(np.sum(t[:, :3] * g.primitive()["NORMAL"], axis=1), 0, atol=1e-4)
    mr = g.texture(g.material["pbrMetallicRoughness"]["metallicRoughnessTexture"])
    assert mr[..., 2].max() == 0                                 # metallic 0


def test_gltf_text_output_with_maps_is_valid(tmp_path):
    out, _ = bake_small(tmp_path, SPHERE, "s.gltf", finish="varnished")
    report = ext.assert_valid_gltf(out)
    assert report["issues"]["numWarnings"] == 0


def _plane_obj(path: Path, y0: float) -> Path:
    """A 2 x 4 quad in the x-z plane at height y0 (off the pith), UVs over [0, 1]^2."""
    path.write_text(f"v -1 {y0} -2\nv 1 {y0} -2\nv 1 {y0} 2\nv -1 {y0} 2\n"
                    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 1 0\nf 1/1/1 3/3/1 2/2/1\nf 1/1/1 4/4/1 3/3/1\n")
    return path


@pytest.mark.parametrize("entry", synth.BUNDLED, ids=lambda e: e["name"])
def test_roughness_follows_the_latewood(tmp_path, entry):
    """On every bundled specimen the baked roughness correlates with the procedural model's own
    latewood density at the same 3D points (|r| >= 0.5): eq. 1-6 of the density image (numpy)."""
    mesh = _plane_obj(tmp_path / "plane.obj", 0.35)
    out, s = bake_small(tmp_path, mesh, "p.glb", specimen=entry["name"], uv="keep", axis="z", resolution=192,
                   samples=4, specimen_width=2.4)
    g = Glb(out)
    rough = g.texture(g.material["pbrMetallicRoughness"]["metallicRoughnessTexture"])[..., 1] / 255.0
    h, w = rough.shape
    ys, xs = np.mgrid[0:h, 0:w]
    su, tv = (xs.ravel() + 0.5) / w, (ys.ravel() + 0.5) / h       # glTF UVs of the texel centres
    pts = np.column_stack([-1 + 2 * su, np.full(su.shape, 0.35), -2 + 4 * (1 - tv)])   # the quad's map
    pl = s["placement"]
    place = Placement(tuple(pl["centre"]), pl["axis"], tuple(pl["offset"]), pl["tilt"], pl["spin"],
                      s["specimen"]["px_per_unit"])
    _, dens = synth.synthesize(entry["style"], entry["seed"], 1024, 2048, 512.0, density=True)
    dens3 = np.repeat(dens[::-1, :, None], 3, axis=2).astype(np.float32)        # row 0 at the bottom
    late = evaluate(place.apply(pts), dens3, s["specimen"]["centre_u"], WoodParams())[:, 0]
    r = np.corrcoef(rough.ravel(), late)[0, 1]
    assert abs(r) >= 0.5, r
    assert r < 0                    # latewood is the smoother


def test_normal_map_tilts_and_agrees_across_seams(tmp_path):
    """The decoded normal map is not flat (mean tilt >= 1 deg on covered texels: the relief is
    band-limited to the texel grid, pbr.relief_l: measured 1.6 deg here) and its
    object-space normals on the two sides of every UV seam agree within 1 deg at the 95th percentile
    (unfiltered: 0.8 deg at 2048 texels, 2.2 at 1024, 3.7 at 512 on this vase)."""
    out, s = bake_small(tmp_path, VASE, "v.glb", resolution=2048, samples=16)
    g = Glb(out)
    m = g.texture(g.material["normalTexture"]) / 255.0 * 2.0 - 1.0
    cov = covered(g)
    tilt = np.degrees(np.arccos(np.clip(m[..., 2] / np.linalg.norm(m, axis=-1), -1, 1)))[cov]
    assert tilt.mean() >= 1.0, tilt.mean()
    fa, ba, fb, bb = seam_points(g)
    assert len(fa) > 100
    na, nb = decoded_normals(g, fa, ba), decoded_normals(g, fb, bb)
    ang = np.degrees(np.arccos(np.clip(np.sum(na * nb, axis=1), -1, 1)))
    assert np.percentile(ang, 95) <= 1.0, np.percentile(ang, [50, 95, 99])
    # and the map matters at the seams: the perturbed normals differ from the geometric ones there
    p = g.primitive()
    tri = p["indices"][fa]
    n0 = _unit(np.sum(p["NORMAL"][tri] * ba[:, :, None], axis=1))
    assert np.degrees(np.arccos(np.clip(np.sum(na * n0, axis=1), -1, 1))).mean() > 0.5


def test_anisotropy_follows_the_trunk_axis(tmp_path):
    """The anisotropy map's direction, decoded against TANGENT, is the trunk axis on the tangent plane."""
    out, s = bake_small(tmp_path, VASE, "o.glb", finish="oiled", resolution=256)
    g = Glb(out)
    p = g.primitive()
    a = g.texture(g.material["extensions"]["KHR_materials_anisotropy"]["anisotropyTexture"]) / 255.0
    rng = np.random.default_rng(0)
    faces = rng.integers(0, len(p["indices"]), 400)
    bary = rng.dirichlet((3, 3, 3), 400)
    tri = p["indices"][faces]
    w = bary[:, :, None]
    uv = np.sum(p["TEXCOORD_0"][tri] * w, axis=1)
    n = _unit(np.sum(p["NORMAL"][tri] * w, axis=1))
    t = _unit(np.sum(p["TANGENT"][tri][..., :3] * w, axis=1))
    b = _unit(np.sum(np.cross(p["NORMAL"][tri], p["TANGENT"][tri][..., :3]) * p["TANGENT"][tri][..., 3:4] * w, axis=1))
    v = _bilinear(a, uv[:, 0], uv[:, 1])
    d = _unit((v[:, :1] * 2 - 1) * t + (v[:, 1:2] * 2 - 1) * b)
    axis = np.zeros(3)
    axis["xyz".index(s["placement"]["axis"])] = 1.0
    proj = axis - np.sum(n * axis, axis=1, keepdims=True) * n
    strong = np.linalg.norm(proj, axis=1) > 0.5
    cosang = np.abs(np.sum(d * _unit(proj), axis=1))[strong]
    assert strong.sum() > 100 and np.median(cosang) > 0.99, np.median(cosang)
    # within half a texel of a face's edge the strength is the edge's (a gutter texel takes the frame the
    # viewer interpolates there, pbr.store_maps): measured max 0.020, p99 0.007 at 256^2 (at 128^2 the p99
    # of 400 points, their 4th worst, went with how many fell in that band: 0.026 to 0.040 by the packing)
    dev = np.abs(v[strong, 2] - np.linalg.norm(proj, axis=1)[strong])
    assert dev.max() <= 0.035 and np.percentile(dev, 99) <= 0.015, (dev.max(), np.percentile(dev, 99))


def test_obj_gets_the_pbr_mtl_lines(tmp_path):
    out, s = bake_small(tmp_path, SPHERE, "s.obj")
    mtl = (tmp_path / "s.mtl").read_text()
    assert "map_Pr s_roughness.png" in mtl and "norm s_normal.png" in mtl and "map_Kd s.png" in mtl
    assert {Path(p).name for p in s["outputs"]} == {"s.obj", "s.mtl", "s.png", "s_roughness.png", "s_normal.png"}
    rough = np.asarray(Image.open(tmp_path / "s_roughness.png"))
    assert rough.std() > 1


@pytest.mark.parametrize("args, message", [
    (["--maps", "base,gloss"], "unknown map 'gloss'"),
    (["--maps", "normal"], "lacks base"),
    (["--maps", "base,anisotropy"], "needs a glossy finish"),
    (["--finish", "waxed"], "waxed"),
])
def test_bad_maps_and_finish_are_one_line(tmp_path, args, message):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "bake", "bake", str(SPHERE), "-o", str(tmp_path / "x.glb"),
                           "-r", "32", "--samples", "1", *args], capture_output=True, text=True)
    assert proc.returncode != 0 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "x.glb").exists()


def test_maps_and_finish_reach_the_summary(tmp_path):
    out, s = bake_small(tmp_path, SPHERE, "s.glb", maps="base,normal", finish="varnished", resolution=64)
    assert s["maps"] == ["base", "normal"] and s["finish"] == "varnished"
    g = Glb(out)
    assert "metallicRoughnessTexture" not in g.material["pbrMetallicRoughness"]
    assert g.doc["extensionsUsed"] == ["KHR_materials_clearcoat"]
    json.dumps(s, allow_nan=False)


def test_frame_table_turns_by_the_placement_rotation():
    """frame_table's per-face rotation is the similarity's own: for X = s Q v + t with Q a rotation,
    the frame vectors it writes at each corner are Q times the object-space ones; with Q a reflection
    it is the rotation Q M (M the mirror in the face's plane: tangent-plane vectors turn as Q does,
    the face normal follows the mirrored face's own winding)."""
    from scipy.spatial.transform import Rotation

    import trimesh
    from bake.texture.pbr import frame_table, vertex_tangents

    m = trimesh.creation.icosphere(subdivisions=2)
    v, f, n = m.vertices, m.faces, m.vertex_normals
    uv = np.random.default_rng(3).random((len(v), 2))
    tg = vertex_tangents(v, f, n, uv)
    b = np.cross(n, tg[:, :3]) * tg[:, 3:4]
    for q in (Rotation.from_euler("xyz", [10, 70, -30], degrees=True).as_matrix(),
              np.diag([1.0, -1.0, 1.0]) @ Rotation.from_euler("z", 40, degrees=True).as_matrix()):
        x = 137.0 * v @ q.T + np.array([5.0, -2.0, 40.0])
        fr = frame_table(x, v, f, n, tg)
        nn = n / np.linalg.norm(n, axis=1, keepdims=True)
        co = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        uo = (co / np.linalg.norm(co, axis=1, keepdims=True))[:, None, :]
        for got, attr in zip((fr.normal, fr.tangent, fr.bitangent), (nn, tg[:, :3], b)):
            got = got.astype(np.float64)
            w = attr[f]                                              # (F, 3 corners, 3)
            if np.linalg.det(q) < 0:                                 # the mirror in the face plane first
                w = w - 2.0 * np.sum(w * uo, axis=2, keepdims=True) * uo
            want = w @ q.T
            assert np.abs(got[:, 0] - want[:, 0]).max() < 1e-5                 # at corner a
            assert np.abs(got[:, 1] - (want[:, 1] - want[:, 0])).max() < 1e-5  # its difference to corner b
        # barycentric map: W (P_b - P_a) = (1, 0), W (P_c - P_a) = (0, 1)
        w = fr.bary.astype(np.float64)
        e1 = x[f[:, 1]] - x[f[:, 0]]
        e2 = x[f[:, 2]] - x[f[:, 0]]
        assert np.allclose(np.einsum("fij,fj->fi", w, e1), [1.0, 0.0], atol=1e-4)
        assert np.allclose(np.einsum("fij,fj->fi", w, e2), [0.0, 1.0], atol=1e-4)


def test_colour_and_maps_are_one_compiled_kernel(tmp_path):
    """A PBR bake and a colour-only bake run the same compiled tile kernel (one signature: no
    second compile of the kernel for --maps base); synthesis adds its own only when used."""
    from bake.texture import bake as kernel

    bake_file(SPHERE, tmp_path / "a.glb", BakeOptions(**SMALL))
    after_pbr = list(kernel.bake_tiles.signatures)        # (other tests in this process may have added theirs)
    bake_file(SPHERE, tmp_path / "b.glb", BakeOptions(maps="base", **SMALL))
    assert list(kernel.bake_tiles.signatures) == after_pbr  # no new compile for the colour-only bake
    plain = [sg for sg in after_pbr if str(sg[3]).lower() == "none"]  # the synthesis argument: None, pruned
    assert len(plain) == 1, after_pbr


def test_synthesize_bakes_the_maps_through_the_synthesis_map(tmp_path):
    """--enlarge synthesize bakes roughness and normal maps, with L read through the same cells and
    weights as the colour: roughness (rho = a - b L) follows the baked colour's dark latewood bands
    (a lookup of L at the unsynthesised coordinates would not); the normal map tilts and its two
    sides of UV seams agree as closely as a plain bake's; the validator passes."""
    # rings coarse enough for the band-limited relief (pbr.relief_l) to keep some: C ~ 1.6 at 2048^2
    out, s = bake_small(tmp_path, VASE, "syn.glb", resolution=2048, samples=4, specimen_width=0.14,
                   enlarge="synthesize")
    assert s["specimen"]["enlarge"] > 1.5 and s["specimen"]["enlarge_method"] == "synthesize", s["specimen"]
    assert s["maps"] == ["base", "roughness", "normal"]
    report = ext.assert_valid_gltf(out)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, ext.issue_summary(report)
    g = Glb(out)
    cov = covered(g)
    col = g.image(0)[..., :3].astype(np.float64)[cov]
    lum = col @ [0.2126, 0.7152, 0.0722]
    rough = g.texture(g.material["pbrMetallicRoughness"]["metallicRoughnessTexture"])[..., 1].astype(np.float64)[cov]
    r = np.corrcoef(lum, rough)[0, 1]
    assert r >= 0.3, r                                        # dark (latewood) = smoother
    m = g.texture(g.material["normalTexture"]) / 255.0 * 2.0 - 1.0
    tilt = np.degrees(np.arccos(np.clip(m[..., 2] / np.linalg.norm(m, axis=-1), -1, 1)))[cov]
    assert tilt.mean() >= 0.5, tilt.mean()      # a flat map decodes to 0.32 deg (8-bit rounding)
    # seams: the disagreement is the texel footprint's, and synthesis keeps the ring scale (rings 2.8x
    # narrower than the auto-fitted plain bake's here), so it is bounded against the plain bake at the
    # same resolution (measured p95 6.0 vs 3.6 deg): a lookup that differed by side would be far off
    plain, _ = bake_small(tmp_path, VASE, "plain.glb", resolution=2048, samples=4)

    def seam_angles(glb):
        fa, ba, fb, bb = seam_points(glb)
        na, nb = decoded_normals(glb, fa, ba), decoded_normals(glb, fb, bb)
        return np.degrees(np.arccos(np.clip(np.sum(na * nb, axis=1), -1, 1)))

    ang, ref = seam_angles(g), seam_angles(Glb(plain))
    assert np.percentile(ang, 50) <= 1.5 and np.percentile(ang, 95) <= 2.0 * np.percentile(ref, 95), \
        (np.percentile(ang, [50, 95, 99]), np.percentile(ref, [50, 95, 99]))


@pytest.mark.parametrize("sigma", [3.0, 12.0, 20.0, 75.0])
def test_relief_blur_is_a_gaussian_of_that_sigma(sigma):
    """blur.gaussian_blur: the sampled Gaussian up to EXACT_SIGMA, beyond it boxes of the same variance: an
    impulse's response keeps its mass, has variance sigma^2 (to 2 %) on each axis, and stays within 10 % of
    the Gaussian's peak everywhere."""
    from scipy import ndimage

    from bake.texture.blur import EXACT_SIGMA, gaussian_blur
    n = int(12 * sigma) | 1
    img = np.zeros((n, n), np.float32)
    img[n // 2, n // 2] = 1.0
    got = gaussian_blur(img, sigma).astype(np.float64)
    want = ndimage.gaussian_filter(img.astype(np.float64), sigma, mode="nearest")
    if sigma <= EXACT_SIGMA:
        np.testing.assert_allclose(got, want, atol=1e-7)
    assert abs(got.sum() - 1.0) < 1e-4
    x = np.arange(n) - n // 2
    for marginal in (got.sum(axis=0), got.sum(axis=1)):
        assert abs(np.sqrt((marginal * x * x).sum()) / sigma - 1.0) < 0.02
    assert np.abs(got - want).max() <= 0.10 * want.max()


@pytest.mark.parametrize("shape", [(37, 53), (200, 64), (5, 300)])
def test_blur_matches_scipy_ndimage(shape):
    """The compiled filters (bake.texture.blur) against scipy.ndimage's, on random images with replicated
    edges: the sampled Gaussian as gaussian_filter(mode="nearest"), a box as uniform_filter1d, each
    within a float32 rounding (scipy is the independent implementation: the bake no longer imports it)."""
    from scipy import ndimage

    from bake.texture.blur import box1d, gaussian_blur

    rng = np.random.default_rng(sum(shape))
    img = rng.random(shape, dtype=np.float32) * 3.0
    for sigma in (0.6, 2.0, 7.5):
        want = ndimage.gaussian_filter(img, sigma, mode="nearest")
        np.testing.assert_allclose(gaussian_blur(img, sigma), want, rtol=0, atol=4e-6)
    for width in (1, 3, 9, 61):
        for axis in (0, 1):
            want = ndimage.uniform_filter1d(img, width, axis=axis, mode="nearest")
            np.testing.assert_allclose(box1d(img, width, axis), want, rtol=0, atol=4e-6)
