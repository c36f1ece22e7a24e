"""Long faces cut for several atlases (bake.mesh.subdivide): the surface is the same (area, every new
face in its source face's plane), no edge is longer than asked, no T-junction (welded, every edge has
two faces), normals and UVs interpolated, parts and boards keep their faces."""

from __future__ import annotations

import numpy as np
import trimesh

from bake.mesh.load import MeshData, Part
from bake.mesh.subdivide import split_long_edges


def _mesh(tm: trimesh.Trimesh, parts=None, uv_of=None) -> MeshData:
    v = np.asarray(tm.vertices, np.float64)
    return MeshData(v, np.asarray(tm.faces, np.int64), np.asarray(tm.vertex_normals, np.float32),
                    uv=None if uv_of is None else uv_of(v), parts=parts or [], topology=np.arange(len(v)),
                    face_group=np.arange(len(tm.faces)) % 3)


def _edges(m: MeshData) -> np.ndarray:
    p = m.vertices[m.faces]
    return np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)


def test_a_beam_is_cut_into_faces_no_longer_than_asked_and_stays_the_same_surface():
    box = trimesh.creation.box((20.0, 0.2, 0.3))
    src = _mesh(box, parts=[Part("a", 0, 5), Part("b", 5, 12)])
    out, added = split_long_edges(src, 0.5)
    assert added == len(out.faces) - 12 > 0 and _edges(out).max() <= 0.5
    after = trimesh.Trimesh(out.vertices, out.faces, process=False)
    assert abs(after.area - box.area) < 1e-9 * box.area
    welded = trimesh.Trimesh(out.vertices, out.faces)                     # merged by position
    assert welded.is_watertight and welded.is_winding_consistent          # no T-junction, winding kept
    # every new face lies in its source face's plane with the same orientation
    (a0, a1), (b0, b1) = (out.parts[0].face_start, out.parts[0].face_stop), (out.parts[1].face_start,
                                                                           out.parts[1].face_stop)
    assert a0 == 0 and a1 == b0 and b1 == len(out.faces)
    normals = after.face_normals
    src_normals = box.face_normals
    for (lo, hi), sources in (((a0, a1), range(0, 5)), ((b0, b1), range(5, 12))):   # each part's own faces
        seen = np.zeros(hi - lo, bool)
        for f in sources:
            n = src_normals[f]
            plane = float(box.vertices[box.faces[f, 0]] @ n)
            inside = np.abs(out.vertices[out.faces[lo:hi]] @ n - plane).max(axis=1) < 1e-9
            seen |= inside & (normals[lo:hi] @ n > 1 - 1e-9)
        assert seen.all()
    assert len(out.face_group) == len(out.faces) and set(out.face_group) == {0, 1, 2}
    assert len(out.topology) == len(out.vertices)


def test_normals_and_uvs_are_interpolated_and_a_short_mesh_is_unchanged():
    sphere = trimesh.creation.icosphere(2)
    affine = np.array([[0.3, -0.2], [0.1, 0.5], [0.7, 0.05]])
    src = _mesh(sphere, uv_of=lambda v: v @ affine + 0.5)
    out, added = split_long_edges(src, 0.2)
    assert added > 0 and _edges(out).max() <= 0.2
    assert np.allclose(out.uv, out.vertices @ affine + 0.5, atol=1e-12)    # midpoints: linear in position
    new = np.arange(len(src.vertices), len(out.vertices))
    assert np.allclose(np.linalg.norm(out.normals[new], axis=1), 1.0, atol=1e-5)
    assert np.all(np.sum(out.normals[new] * out.vertices[new] / np.linalg.norm(out.vertices[new], axis=1,
                                                                                  keepdims=True), axis=1) > 0.98)
    same, none = split_long_edges(src, 10.0)
    assert none == 0 and same is src
