"""Repair, the crash-safe unwrap, kept UVs and multi-part assets."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import trimesh

from helpers import two_part_scene


from bake.mesh import load as mesh_mod
from bake.mesh import repair as repair_mod
from bake.atlas import unwrap as unwrap_mod
from bake.errors import WoodbakeError
from bake.pipeline import bake_file
from bake.options import BakeOptions

FAST = dict(resolution=64, samples=1, padding=2)


def _glb_json(path):
    data = open(path, "rb").read()
    n = struct.unpack("<I", data[12:16])[0]
    return json.loads(data[20:20 + n])


def test_icosphere6_crash_is_retried_with_jitter():
    """xatlas segfaults on icosphere(6); the jittered retry unwraps it, positions untouched."""
    ico = trimesh.creation.icosphere(subdivisions=6)
    md = mesh_mod.from_trimesh(ico, "ico6")
    atlas = unwrap_mod.unwrap(md, 128, 2)
    assert atlas.attempts > 1
    assert len(atlas.faces) == len(ico.faces)
    assert np.array_equal(np.unique(atlas.vertices, axis=0), np.unique(np.asarray(ico.vertices), axis=0))


def test_unwrap_timeout_stops_with_advice():
    md = mesh_mod.from_trimesh(trimesh.creation.icosphere(4), "ball")
    with pytest.raises(WoodbakeError, match="--unwrap-timeout"):
        unwrap_mod.unwrap(md, 64, 2, timeout=0.01)


def test_output_is_deterministic(tmp_path):
    src = tmp_path / "t.obj"
    trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12).export(src)
    bake_file(src, tmp_path / "a.glb", BakeOptions(**FAST))
    bake_file(src, tmp_path / "b.glb", BakeOptions(**FAST))
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


def test_repair_fixes_fin_duplicates_and_winding():
    box = trimesh.creation.box()
    v = np.asarray(box.vertices)
    f = np.asarray(box.faces)
    fin_v = np.vstack([v, [[2.0, 2.0, 2.0]]])
    f2 = np.vstack([f, f[:1], f[1:2, ::-1], [[f[0, 0], f[0, 1], len(v)]]])   # duplicate, reversed twin, fin
    f2[3] = f2[3, ::-1]                                                       # one face wound wrongly
    md = mesh_mod.MeshData(fin_v, f2, np.zeros((len(fin_v), 3), np.float32) + [0, 0, 1], name="broken",
                           parts=[mesh_mod.Part("broken", 0, len(f2))])
    fixed, rep = repair_mod.repair(md)
    assert rep["duplicate_faces"] == 2 and rep["unreferenced_vertices"] == 0
    assert rep["non_manifold_faces_removed"] >= 1
    t = trimesh.Trimesh(fixed.vertices, fixed.faces, process=False)
    t.merge_vertices()
    assert t.is_winding_consistent


def test_repair_keeps_uv_seams():
    """Two vertices at one position with different UVs stay two vertices."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    uv = np.array([[0, 0], [0.4, 0], [0, 0.4], [0.6, 0.6], [1, 0.6], [0.6, 1]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    md = mesh_mod.MeshData(v, f, np.tile(np.float32([0, 0, 1]), (6, 1)), uv, "seam", [mesh_mod.Part("seam", 0, 2)])
    fixed, rep = repair_mod.repair(md)
    assert len(fixed.vertices) == 6 and rep["duplicate_vertices"] == 0
    assert np.array_equal(np.sort(fixed.uv, axis=0), np.sort(uv, axis=0))


def test_clean_uvs_are_kept_exactly(tmp_path):
    """A box whose six faces sit apart in [0,1]: --uv auto keeps its UVs bit for bit."""
    quads = []
    for i in range(6):
        x0, y0 = (i % 3) * 0.33 + 0.02, (i // 3) * 0.5 + 0.05
        quads.append([[x0, y0], [x0 + 0.28, y0], [x0 + 0.28, y0 + 0.4], [x0, y0 + 0.4]])
    box = trimesh.creation.box()
    verts, uvs, faces = [], [], []
    normals = {(0, 1): None}
    del normals
    for i, (axis, sign) in enumerate([(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)]):
        u, w = [a for a in range(3) if a != axis]
        corners = []
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = np.zeros(3)
            p[axis], p[u], p[w] = 0.5 * sign, 0.5 * a, 0.5 * b
            corners.append(p)
        base = len(verts)
        verts += corners
        uvs += quads[i]
        tri = [[0, 1, 2], [0, 2, 3]] if sign > 0 else [[0, 2, 1], [0, 3, 2]]
        faces += [[base + t for t in tr] for tr in tri]
    del box
    src = tmp_path / "box.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in verts] + [f"vt {a} {b}" for a, b in uvs]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    src.write_text("\n".join(lines) + "\n")
    out = tmp_path / "box.glb"
    summary = bake_file(src, out, BakeOptions(**FAST))
    assert summary["atlas"]["method"] == "kept", summary["atlas"]["uv"]
    got = trimesh.load(str(out), process=False, force="mesh")
    key_in = np.round(np.hstack([np.array(verts), np.array(uvs)]), 6)
    key_out = np.round(np.hstack([got.vertices, got.visual.uv]), 6)
    assert sorted(map(tuple, key_in)) == sorted(map(tuple, key_out))


def test_multipart_keeps_node_tree(tmp_path):
    src = two_part_scene(tmp_path / "two.glb")
    out = tmp_path / "out.glb"
    summary = bake_file(src, out, BakeOptions(resolution=128, samples=1, padding=2))
    assert sorted(summary["parts"]) == ["left", "right"]
    gin, gout = _glb_json(src), _glb_json(out)
    def tree(g):
        names = [n.get("name") for n in g["nodes"]]
        return {n.get("name"): sorted(names[c] for c in n.get("children", [])) for n in g["nodes"]}
    assert tree(gout) == tree(gin)
    mats_in = {n["name"]: np.array(n.get("matrix", np.eye(4).ravel())) for n in gin["nodes"]}
    mats_out = {n["name"]: np.array(n.get("matrix", np.eye(4).ravel())) for n in gout["nodes"]}
    for k in mats_in:
        assert np.allclose(mats_in[k], mats_out[k]), k
    assert len(gout["materials"]) == 1 and len(gout["images"]) == 3      # colour, roughness, normal

    # continuity across the shared face: tests/e2e/test_continuity.py (a bound set from measured values,
    # shown to refuse --per-part)


def test_per_part_gives_each_part_its_own_placement(tmp_path):
    src = two_part_scene(tmp_path / "two.glb")
    summary = bake_file(src, tmp_path / "out.glb", BakeOptions(resolution=64, samples=1, padding=2, per_part=True))
    centres = {p["name"]: p["centre"] for p in summary["parts"]}
    assert set(centres) == {"left", "right"}
    assert np.allclose(centres["left"], [0, 2, 0]) and np.allclose(centres["right"], [1, 2, 0])


def test_no_repair_skips(tmp_path):
    src = tmp_path / "t.obj"
    trimesh.creation.box().export(src)
    summary = bake_file(src, tmp_path / "o.glb", BakeOptions(repair=False, **FAST))
    assert summary["repair"] == {"skipped": True}
