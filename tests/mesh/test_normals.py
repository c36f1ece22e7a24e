"""Vertex normals: a file's `vn` lines are read per corner, and normals a file lacks are creased
(bake.mesh.normals): hard at a box's 90-degree edges, smooth on a sphere and across UV seams. Checked
against the file's own lines and against the faces' geometry, not against earlier output."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bake.mesh.load import MeshData, load
from bake.mesh.normals import CREASE_DEG, face_normals_and_angles, shade, vertex_normals
from bake.mesh.repair import part_of_vertex
from bake.options import BakeOptions
from bake.pipeline import bake_file
from bake.pipeline.stages import repair_mesh

# A cube as Blender writes it: 8 `v`, 14 `vt`, 6 `vn`, quads whose corners pair one `v` with a face's `vn`.
CUBE = """o Cube
v 1 1 -1
v 1 -1 -1
v 1 1 1
v 1 -1 1
v -1 1 -1
v -1 -1 -1
v -1 1 1
v -1 -1 1
vt 0.625 0.5
vt 0.875 0.5
vt 0.875 0.75
vt 0.625 0.75
vt 0.375 0.75
vt 0.625 1
vt 0.375 1
vt 0.375 0
vt 0.625 0
vt 0.625 0.25
vt 0.375 0.25
vt 0.125 0.5
vt 0.375 0.5
vt 0.125 0.75
vn 0 1 0
vn 0 0 1
vn -1 0 0
vn 0 -1 0
vn 1 0 0
vn 0 0 -1
s off
f 1/1/1 5/2/1 7/3/1 3/4/1
f 4/5/2 3/4/2 7/6/2 8/7/2
f 8/8/3 7/9/3 5/10/3 6/11/3
f 6/12/4 2/13/4 4/5/4 8/14/4
f 2/13/5 1/1/5 3/4/5 4/5/5
f 6/11/6 5/10/6 1/1/6 2/13/6
"""


def _corner_angles(mesh) -> np.ndarray:
    """Degrees between each corner's vertex normal and its face's normal, (F, 3)."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    dots = np.einsum("fk,fck->fc", fn, mesh.normals[f].astype(np.float64))
    return np.degrees(np.arccos(np.clip(dots, -1.0, 1.0)))


def _file_corners(text: str):
    """(position, uv, normal) of every polygon corner of an OBJ text, from its own lines."""
    rows = {"v": [], "vt": [], "vn": []}
    corners = []
    for line in text.splitlines():
        bits = line.split()
        if bits and bits[0] in rows:
            rows[bits[0]].append([float(x) for x in bits[1:]])
        elif bits and bits[0] == "f":
            for c in bits[1:]:
                a, b, n = (int(x) - 1 for x in c.split("/"))
                corners.append((tuple(rows["v"][a]), tuple(rows["vt"][b]), tuple(rows["vn"][n])))
    return corners


def test_hard_edged_obj_keeps_each_corners_vn_and_vt(tmp_path):
    path = tmp_path / "cube.obj"
    path.write_text(CUBE)
    mesh = load(path)
    assert mesh.computed_normals is None                       # every normal is the file's
    assert len(mesh.vertices) == 24 and mesh.uv is not None    # one vertex per distinct (v, vt, vn)
    want = set(_file_corners(CUBE))
    got = {(tuple(mesh.vertices[i]), tuple(mesh.uv[i]), tuple(mesh.normals[i].astype(float)))
           for i in mesh.faces.reshape(-1)}
    assert got == want
    assert _corner_angles(mesh).max() < 1e-6


def _export(mesh: trimesh.Trimesh, path, **kw) -> None:
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, **kw))


@pytest.mark.parametrize("suffix", [".obj", ".stl"])
def test_box_without_normals_gets_hard_edges(tmp_path, suffix):
    path = tmp_path / f"box{suffix}"
    box = trimesh.creation.box((1.0, 0.4, 0.1))
    if suffix == ".obj":
        _export(box, path, include_texture=False)
    else:
        box.export(path)                                       # a soup: three vertices per face
    loaded = load(path)
    assert loaded.computed_normals is not None and loaded.computed_normals.all()
    mesh, _ = repair_mesh(loaded, BakeOptions())
    assert _corner_angles(mesh).max() < 1e-5                  # every corner shades its own face
    assert len(mesh.vertices) == 24                            # 8 corners x 3 faces, the STL soup welded too
    assert mesh.computed_normals is None


def test_sphere_without_normals_stays_smooth_and_whole(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    path = tmp_path / "ico.obj"
    _export(sphere, path, include_texture=False)
    mesh, _ = repair_mesh(load(path), BakeOptions())
    assert len(mesh.vertices) == len(sphere.vertices)          # no vertex split
    radial = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    off = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", radial, mesh.normals), -1, 1)))
    assert off.max() < 1.0


def test_uv_seams_do_not_split_a_normal():
    sphere = trimesh.creation.uv_sphere(radius=1.0, count=[16, 16])
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    # cut a seam: faces on one side of the x = 0 meridian get their own copies of the meridian's vertices
    centre = v[f].mean(axis=1)
    on_seam = np.abs(v[:, 0]) < 1e-9
    right = centre[:, 0] > 0
    copy = np.full(len(v), -1)
    copy[on_seam] = len(v) + np.arange(on_seam.sum())
    f2 = np.where(right[:, None] & on_seam[f], copy[f], f)
    v2 = np.concatenate([v, v[on_seam]])
    uv = np.concatenate([np.zeros((len(v), 2)), np.ones((on_seam.sum(), 2))])
    mesh = MeshData(v2, f2, np.zeros((len(v2), 3), np.float32), uv=uv, computed_normals=np.ones(len(v2), bool))
    out = shade(mesh, np.zeros(len(v2), np.int64))
    assert len(out.vertices) == len(v2)                        # the seam's copies stay (their UVs differ), none added
    radial = out.vertices / np.linalg.norm(out.vertices, axis=1, keepdims=True)
    off = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", radial, out.normals), -1, 1)))
    assert off.max() < 8.0                                     # smooth across the seam: no half-fan normal
    pos = {}
    for i, p in enumerate(map(tuple, out.vertices)):
        pos.setdefault(p, []).append(i)
    for ids in pos.values():                                   # every copy of a point has one normal
        assert np.allclose(out.normals[ids], out.normals[ids[0]], atol=1e-6)


def test_crease_angle_decides_a_cylinder():
    """Sides turn 360/n degrees from face to face: smooth under the crease angle, hard over it; the caps
    (90 degrees from the sides) are always hard."""
    for sections, smooth in ((16, True), (5, False)):
        assert (360.0 / sections < CREASE_DEG) == smooth
        cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections)
        v, f = np.asarray(cyl.vertices), np.asarray(cyl.faces)
        mesh = MeshData(v, f, np.zeros((len(v), 3), np.float32), computed_normals=np.ones(len(v), bool))
        out = shade(mesh, part_of_vertex(mesh))
        ang = _corner_angles(out)
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        side = np.abs(fn[:, 2]) < 1e-9 * np.linalg.norm(fn, axis=1)
        assert ang[~side].max() < 1e-5                         # caps flat
        if smooth:
            assert 0.5 * 360.0 / sections - 1e-3 < ang[side].max() < 0.5 * 360.0 / sections + 1e-3
        else:
            assert ang[side].max() < 1e-5


@pytest.mark.parametrize("inward", [[1, 4, 7], [0, 1, 2, 3, 5, 6, 8, 9, 10]])
def test_repaired_winding_turns_computed_normals_with_it(tmp_path, inward):
    """A closed soup with some faces wound inward (most of them, in the second case: the file's majority is
    inside out) is wound outward by the repair, and its computed normals follow the new winding."""
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    f = np.asarray(box.faces).copy()
    f[inward] = f[inward][:, ::-1]
    path = tmp_path / "wound.stl"
    trimesh.Trimesh(box.vertices, f, process=False).export(path)
    mesh, report = repair_mesh(load(path), BakeOptions())
    assert report["faces_flipped"] == len(inward)
    assert _corner_angles(mesh).max() < 1e-5
    centre = mesh.vertices.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", mesh.vertices - centre, mesh.normals) > 0)   # outward


def test_file_normals_are_kept(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "n.obj"
    path.write_text(trimesh.exchange.obj.export_obj(sphere, include_normals=True))
    loaded = load(path)
    mesh, _ = repair_mesh(loaded, BakeOptions())
    assert loaded.computed_normals is None
    by_position = {tuple(p): n for p, n in zip(loaded.vertices, loaded.normals)}
    assert all(np.array_equal(n, by_position[tuple(p)]) for p, n in zip(mesh.vertices, mesh.normals))


@pytest.mark.parametrize("suffix", [".glb", ".obj"])
def test_baked_box_without_normals_exports_hard_normals(tmp_path, suffix):
    """The exported file carries the creased normals: read back by trimesh (one vertex per corner for OBJ),
    each corner's normal is its face's."""
    src = tmp_path / "plank.obj"
    _export(trimesh.creation.box((2.0, 0.3, 0.05)), src, include_texture=False)
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / f"plank{suffix}"
    bake_file(src, out, BakeOptions(resolution=64, samples=1, padding=2, filter="none", maps="base"))
    got = trimesh.load(str(out), process=False, force="mesh")
    mesh = MeshData(np.asarray(got.vertices, np.float64), np.asarray(got.faces, np.int64),
                    np.asarray(got.vertex_normals, np.float32))
    assert _corner_angles(mesh).max() < 0.1


def test_face_normals_and_angles_equal_numpy():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(60, 3))
    f = rng.integers(0, 60, (400, 3))                          # some with a repeated corner: degenerate
    fn, ang = face_normals_and_angles(v, f)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(fn, np.where(length > 0, n / np.where(length > 0, length, 1), 0), atol=1e-12)
    for k in range(3):
        a, b = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
        assert np.allclose(ang[:, k], np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(1)), atol=1e-12)
    good = length[:, 0] > 0
    assert np.allclose(ang[good].sum(axis=1), np.pi)


def test_smooth_vertex_normals_equal_trimesh():
    """The loader's normals for a file without them: trimesh's angle-weighted rule (compiled here)."""
    rng = np.random.default_rng(5)
    s = trimesh.creation.icosphere(subdivisions=3)
    lumpy = trimesh.Trimesh(s.vertices * rng.uniform(0.7, 1.3, (len(s.vertices), 1)), s.faces, process=False)
    got = vertex_normals(np.asarray(lumpy.vertices), np.asarray(lumpy.faces))
    assert np.abs(got - lumpy.vertex_normals).max() < 1e-9
