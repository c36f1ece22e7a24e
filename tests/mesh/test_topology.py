"""Topology over face arrays, against meshes whose answers are known by construction."""

from __future__ import annotations

import numpy as np

from bake.mesh.topology import boundary_halfedges, edge_components, face_adjacency, halfedges, unique_rows

TET = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])


def test_halfedges_are_each_faces_three_directed_edges():
    he = halfedges(TET)
    assert he.shape == (12, 2)
    for f, (a, b, c) in enumerate(TET):
        assert {tuple(he[f]), tuple(he[4 + f]), tuple(he[8 + f])} == {(a, b), (b, c), (c, a)}


def test_closed_surface_has_no_boundary_and_an_open_one_does():
    assert len(boundary_halfedges(TET)) == 0
    open_ = TET[:3]                        # one face removed: its three edges become the boundary
    bnd = {tuple(e) for e in boundary_halfedges(open_)}
    assert {tuple(sorted(e)) for e in bnd} == {(0, 2), (2, 3), (0, 3)}


def test_components_and_adjacency():
    two = np.concatenate([TET, TET + 4])
    lab = edge_components(two, 8)
    assert len(set(lab[:4])) == 1 and len(set(lab[4:])) == 1 and lab[0] != lab[4]
    nbr = face_adjacency(TET, 4)
    # in a tetrahedron every face borders the other three, once each
    for f in range(4):
        assert sorted(nbr[f]) == sorted(set(range(4)) - {f})
    # an edge shared by three faces is non-manifold: no neighbour across it
    fan = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert (face_adjacency(fan, 5)[:, 0] == -1).all()


def test_unique_rows_compares_bits():
    a = np.array([[0.0, 1.0], [0.0, 1.0], [-0.0, 1.0], [2.0, 3.0]])
    first, inv = unique_rows(a)
    assert len(first) == 3                  # -0.0 and 0.0 differ bit for bit
    assert (a[first][inv] == a).all() and inv[0] == inv[1] != inv[2]
