"""Topology over face arrays, against meshes whose answers are known by construction."""

from __future__ import annotations

import numpy as np

from bake.mesh.topology import (boundary_halfedges, components, edge_components, face_adjacency, halfedges,
                                twin_halfedges, unique_rows, walked_twice)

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
    lab = edge_components(two)
    assert len(set(lab[:4])) == 1 and len(set(lab[4:])) == 1 and lab[0] != lab[4]
    nbr = face_adjacency(TET)
    # in a tetrahedron every face borders the other three, once each
    for f in range(4):
        assert sorted(nbr[f]) == sorted(set(range(4)) - {f})
    # an edge shared by three faces is non-manifold: no neighbour across it
    fan = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert (face_adjacency(fan)[:, 0] == -1).all()


def test_unique_rows_compares_bits():
    a = np.array([[0.0, 1.0], [0.0, 1.0], [-0.0, 1.0], [2.0, 3.0]])
    first, inv = unique_rows(a)
    assert len(first) == 3                  # -0.0 and 0.0 differ bit for bit
    assert (a[first][inv] == a).all() and inv[0] == inv[1] != inv[2]


def test_components_number_as_scipy_does():
    """One component labelling for the repair, its check, the charts and the UV checks: the same labels as
    scipy's connected_components (first-node order), isolated nodes included."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(3)
    for n, m in ((1, 0), (9, 4), (200, 150), (500, 499), (1000, 3000)):
        rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
        lab, count = components(n, rows, cols)
        want_count, want = connected_components(coo_matrix((np.ones(m), (rows, cols)), shape=(n, n)), directed=False)
        assert count == want_count and np.array_equal(lab, want)


def test_twins_and_windings():
    i, j, crowded = twin_halfedges(TET)
    assert len(i) == 6 and not crowded                  # a closed tetrahedron: six edges, two half-edges each
    he = halfedges(TET, by_face=True)
    assert all(tuple(he[a]) == tuple(he[b][::-1]) for a, b in zip(i, j))
    assert not walked_twice(TET) and walked_twice(np.concatenate([TET[:1], TET[:1]]))
    fan = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert twin_halfedges(fan)[2]                       # three faces on the edge (0, 1)
