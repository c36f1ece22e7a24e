"""Repair's cheap check (bake/mesh/repair_check.py): a clean mesh skips pymeshlab, a broken one
does not, and the result is byte for byte the full repair's either way."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh

from helpers import shared_path, two_part_scene

from bake.mesh import load as mesh_mod
from bake.mesh import repair as repair_mod
from bake.mesh.repair_check import pymeshlab_noop


def _md(v, f, name="m", uv=None):
    v = np.asarray(v, np.float64)
    f = np.asarray(f, np.int64)
    t = trimesh.Trimesh(v, f, process=False)
    return mesh_mod.MeshData(v, f, np.asarray(t.vertex_normals, np.float32), uv, name,
                             [mesh_mod.Part(name, 0, len(f))])


def _assert_same(a, b):
    (ma, ra), (mb, rb) = a, b
    assert ra == rb
    for k in ("vertices", "faces", "normals", "uv", "topology"):
        x, y = getattr(ma, k), getattr(mb, k)
        assert (x is None) == (y is None), k
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), k
    assert [(p.name, p.face_start, p.face_stop, p.node) for p in ma.parts] == \
           [(p.name, p.face_start, p.face_stop, p.node) for p in mb.parts]


def _topology(md):
    """The welded (tverts, tfaces) repair hands to pymeshlab (no duplicates or unreferenced vertices here)."""
    v, inv = np.unique(md.vertices, axis=0, return_inverse=True)
    return v, inv.reshape(-1)[md.faces]


def _box_uv():
    """A box with a UV seam on every edge (24 vertices, split normals and UVs)."""
    b = trimesh.creation.box()
    v = b.vertices[b.faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    uv = np.random.default_rng(1).uniform(0, 1, (len(v), 2))
    return _md(v, f, "box", uv)


def _clean():
    yield "icosphere", _md(trimesh.creation.icosphere(4).vertices, trimesh.creation.icosphere(4).faces)
    t = trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12)
    yield "torus", _md(t.vertices, t.faces)
    yield "box-uv-seams", _box_uv()
    a = trimesh.creation.annulus(0.5, 1.0, 1.0)          # an open surface: boundary edges are fine
    yield "open-tube", _md(a.vertices, a.faces)


def _broken():
    ico = trimesh.creation.icosphere(2)
    v, f = np.asarray(ico.vertices), np.asarray(ico.faces)
    yield "duplicate-face", _md(v, np.vstack([f, f[:1]]))
    yield "reversed-twin", _md(v, np.vstack([f, f[:1, ::-1]]))
    yield "zero-area", _md(np.vstack([v, (v[f[0, 0]] + v[f[0, 1]]) / 2]), np.vstack([f, [[f[0, 0], f[0, 1], len(v)]]]))
    yield "repeated-vertex", _md(v, np.vstack([f, [[f[0, 0], f[0, 0], f[0, 1]]]]))
    yield "fin", _md(np.vstack([v, [[2.0, 2.0, 2.0]]]), np.vstack([f, [[f[0, 0], f[0, 1], len(v)]]]))
    g = f.copy()
    g[5] = g[5, ::-1]
    yield "one-face-flipped", _md(v, g)
    # two spheres touching in one vertex (a bowtie vertex): the second's vertex 0 is the first's vertex 0
    w = -v + 2 * v[0]                                     # point reflection through vertex 0
    v2 = np.vstack([v, w[1:]])
    f2 = np.where(f == 0, 0, f + len(v) - 1)
    yield "bowtie-vertex", _md(v2, np.vstack([f, f2[:, ::-1]]))


@pytest.mark.parametrize("name,md", list(_clean()), ids=[n for n, _ in _clean()])
def test_clean_mesh_skips_pymeshlab_same_result(name, md, monkeypatch):
    assert pymeshlab_noop(*_topology(md))
    full = repair_mod.repair(md, quick=False)
    monkeypatch.setitem(sys.modules, "pymeshlab", None)     # importing it now fails: the quick path must not
    quick = repair_mod.repair(md)
    _assert_same(quick, full)
    assert all(v == 0 for k, v in quick[1].items() if k not in ("duplicate_vertices", "unreferenced_vertices"))


@pytest.mark.parametrize("name,md", list(_broken()), ids=[n for n, _ in _broken()])
def test_broken_mesh_runs_pymeshlab_same_result(name, md):
    assert not pymeshlab_noop(*_topology(md))
    full = repair_mod.repair(md, quick=False)
    assert any(v for k, v in full[1].items() if k not in ("duplicate_vertices", "unreferenced_vertices")), \
        "the fixture must be something pymeshlab repairs"
    _assert_same(repair_mod.repair(md), full)


def test_multipart_scene_same_result(tmp_path):
    """Two touching boxes in two parts (each part welded on its own): quick and full agree."""
    m = mesh_mod.check(mesh_mod.load(str(two_part_scene(tmp_path / "two.glb"))))
    assert len(m.parts) == 2
    _assert_same(repair_mod.repair(m), repair_mod.repair(m, quick=False))


@pytest.mark.parametrize("name", ["stanford-bunny.obj", "spot.obj", "chair_model_broken.obj",
                                  "bunny_zipper_res2_broken.ply", "teapot.obj"])
def test_shared_meshes_same_result(name):
    m = mesh_mod.check(mesh_mod.load(shared_path("meshes", name)))
    _assert_same(repair_mod.repair(m), repair_mod.repair(m, quick=False))
