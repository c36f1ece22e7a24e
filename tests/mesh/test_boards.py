"""Boards: generated furniture splits into exactly the boards it was built from, each with its own
oriented box (touching planks and a top united with its apron included); carvings stay one piece."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import trimesh

from bake.mesh import boards as boards_mod
from helpers import ROOT, shared_path

spec = importlib.util.spec_from_file_location("furniture", ROOT / "examples" / "furniture.py")
furniture = importlib.util.module_from_spec(spec)
spec.loader.exec_module(furniture)

# (name, boards, tolerance in metres: the table's rails lose the 5 mm they reach into the top in the union)
FURNITURE = [("stool", 11, 1e-6), ("crate", 19, 1e-6), ("shelf", 6, 1e-6), ("chair", 12, 1e-6),
             ("table", 9, 0.011), ("planks", 2, 1e-6)]


@pytest.mark.parametrize("name,count,tol", FURNITURE)
def test_furniture_splits_into_the_boards_it_was_built_from(name, count, tol):
    mesh = furniture.as_one_object(furniture.FURNITURE[name]())
    got = boards_mod.split(mesh.vertices, mesh.faces)
    assert len(got) == count, [len(b.faces) for b in got]
    assert {b.kind for b in got} == {"board"}
    assert sorted(np.concatenate([b.faces for b in got]).tolist()) == list(range(len(mesh.faces)))
    truth = furniture.boards(name)
    for b in got:
        t = truth[int(np.argmin([np.linalg.norm(b.centre - t.vertices.mean(axis=0)) for t in truth]))]
        assert np.linalg.norm(b.centre - t.vertices.mean(axis=0)) < tol + 0.006, (name, b.centre)
        # the board's box is the generated box: its edges along the box's axes, of the box's lengths
        local = (t.vertices - b.centre) @ b.axes.T
        assert np.allclose(np.ptp(local, axis=0), b.size, atol=tol), (name, np.ptp(local, axis=0), b.size)
        assert np.all(np.diff(b.size) <= 0) and np.allclose(np.cross(b.axes[0], b.axes[1]), b.axes[2])
        assert np.allclose(b.axes @ b.axes.T, np.eye(3), atol=1e-9)


def test_a_splayed_leg_gets_its_own_axis():
    """The stool's legs are splayed 8 degrees about two axes: each board's long axis is its own leg's."""
    mesh = furniture.as_one_object(furniture.FURNITURE["stool"]())
    legs = [b for b in boards_mod.split(mesh.vertices, mesh.faces) if b.size[0] > 0.44]
    assert len(legs) == 4
    for b in legs:
        tilt = np.degrees(np.arccos(abs(b.axes[0] @ [0.0, 1.0, 0.0])))
        assert 10.0 < tilt < 12.5, tilt                 # 8 degrees about x and about z: 11.3 from vertical
    assert len({tuple(np.round(np.abs(b.axes[0]), 3)) for b in legs}) == 1                          # same splay
    assert len({tuple(np.round(b.axes[0] * np.sign(b.axes[0][1]), 3)) for b in legs}) == 4           # own directions


def test_planks_touching_along_their_faces_are_apart():
    """Four seat planks side by side, their shared faces welded by position: four boards, not one slab."""
    mesh = furniture.as_one_object(furniture.FURNITURE["chair"]()[:4])
    got = boards_mod.split(mesh.vertices, mesh.faces)
    assert len(got) == 4 and all(len(b.faces) == 12 for b in got)
    assert all(np.allclose(b.size, [0.42, 0.11, 0.025]) for b in got)


def _example(name: str) -> trimesh.Trimesh:
    return trimesh.load(ROOT / "examples" / f"{name}.obj", process=False, force="mesh")


@pytest.mark.parametrize("name", ["vase", "torus", "sphere"])
def test_a_carving_stays_one_piece(name):
    mesh = _example(name)
    got = boards_mod.split(mesh.vertices, mesh.faces)
    assert len(got) == 1 and got[0].kind == "carving" and len(got[0].faces) == len(mesh.faces)


@pytest.mark.parametrize("name", ["stanford-bunny.obj", "spot.obj", "bunny_zipper_res2_broken.ply",
                                  "chair_model_broken.obj"])
def test_real_carvings_and_broken_scans_stay_one_piece(name):
    mesh = trimesh.load(shared_path("meshes", name), process=False, force="mesh")
    got = boards_mod.split(mesh.vertices, mesh.faces)
    assert len(got) == 1 and got[0].kind == "carving", [(b.kind, len(b.faces)) for b in got]


def test_a_plank_box_is_a_board_along_its_length():
    mesh = _example("box")   # 0.30 x 0.18 x 0.12, split normals: its faces share no vertex
    got = boards_mod.split(mesh.vertices, mesh.faces)
    assert len(got) == 1 and got[0].kind == "board"
    assert np.allclose(got[0].size, [0.30, 0.18, 0.12]) and abs(got[0].axes[0][0]) == pytest.approx(1.0)


def test_parts_never_share_a_board():
    """Two boards' faces in one piece but in different parts (OBJ objects) are two boards."""
    a, b = furniture.board((0.4, 0.02, 0.1)), furniture.board((0.4, 0.02, 0.1), (0.0, 0.02, 0.0))
    mesh = trimesh.util.concatenate([a, b])
    one = boards_mod.split(mesh.vertices, mesh.faces)
    two = boards_mod.split(mesh.vertices, mesh.faces, face_part=np.repeat([0, 1], 12))
    assert len(two) == 2 and {b.part for b in two} == {0, 1}
    assert len(one) == 2   # touching along a face: apart anyway


def test_an_l_bracket_of_one_shell_is_two_boards():
    import pymeshlab  # the union, as examples/furniture.py makes the table
    a = furniture.board((0.30, 0.02, 0.06), (0.0, 0.0, 0.0))
    b = furniture.board((0.02, 0.20, 0.06), (0.14, 0.09, 0.0))
    ms = pymeshlab.MeshSet()
    for m in (a, b):
        ms.add_mesh(pymeshlab.Mesh(m.vertices, m.faces))
    ms.generate_boolean_union(first_mesh=0, second_mesh=1)
    u = ms.current_mesh()
    got = boards_mod.split(u.vertex_matrix(), u.face_matrix())
    assert len(got) == 2 and all(b.joined for b in got)
    # the corner goes to one of the two (a face across it may widen the other's box)
    lengths = sorted(round(float(b.size[0]), 3) for b in got)
    assert lengths in ([0.18, 0.3], [0.2, 0.28], [0.2, 0.3]), lengths
    assert all(np.allclose(b.size[1:], [0.06, 0.02]) for b in got)
    assert abs(got[0].axes[0] @ got[1].axes[0]) < 1e-6     # one along x, one along y
