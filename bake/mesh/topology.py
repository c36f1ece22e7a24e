"""Mesh topology over face arrays: half-edges, undirected edge keys, twins, boundaries, connected
components, face adjacency, and bit-exact unique rows. One statement each, shared by the repair, its
cheap check, the charts and the UV checks."""

from __future__ import annotations

import numpy as np
from numba import njit


def halfedges(faces: np.ndarray, by_face: bool = False) -> np.ndarray:
    """(3F, 2) directed edges, edge k of face f running from corner k to corner k + 1: all faces' edge 0,
    then edge 1, then edge 2 (row k F + f), or with `by_face` each face's three in turn (row 3 f + k)."""
    if by_face:
        return np.stack([faces.reshape(-1), faces[:, [1, 2, 0]].reshape(-1)], axis=1)
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first index of each unique row, inverse) with rows compared bit for bit.

    A stable lexsort of the rows' 64-bit patterns (a void-view np.unique compares rows with memcmp
    and took seconds on 100k-vertex scans)."""
    a = np.ascontiguousarray(a)
    if len(a) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    bits = a.view(np.int64) if a.dtype.itemsize == 8 else a.astype(np.int64)
    order = np.lexsort(bits.T[::-1])
    srt = bits[order]
    new = np.ones(len(a), bool)
    new[1:] = np.any(srt[1:] != srt[:-1], axis=1)
    inverse = np.empty(len(a), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return order[new], inverse


def edge_keys(he: np.ndarray, undirected: bool = False) -> np.ndarray:
    """One int64 per edge row (a, b), ordered as the rows are lexicographically; `undirected`: the key
    of (min, max), the same for (a, b) and (b, a)."""
    a, b = he[:, 0], he[:, 1]
    if undirected:
        a, b = np.minimum(a, b), np.maximum(a, b)
    n = int(max(a.max(), b.max())) + 1 if len(he) else 1
    return a.astype(np.int64) * n + b


def walked_twice(faces: np.ndarray) -> bool:
    """Whether two half-edges run the same way along one edge (faces wound against each other, or a
    duplicate face)."""
    he = halfedges(faces)
    return bool(len(he)) and bool(np.any(np.diff(np.sort(edge_keys(he))) == 0))


def twin_halfedges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """The face-major half-edges (rows 3 f + k, `halfedges(by_face=True)`) paired across their edge:
    (i, j) for every edge exactly two of them lie on, and whether some edge has three or more."""
    key = edge_keys(halfedges(faces, by_face=True), undirected=True)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = ks[1:] == ks[:-1]
    start = np.flatnonzero(same)
    before = np.concatenate([[False], same[:-1]])[start]     # preceded by an equal key: a third
    after = np.concatenate([same[1:], [False]])[start]       # followed by one
    two = start[~before & ~after]
    return order[two], order[two + 1], bool(np.any(same[1:] & same[:-1]))


def boundary_halfedges(faces: np.ndarray) -> np.ndarray:
    """Directed edges (a, b) of `faces` whose twin (b, a) and whose copies are absent: the boundary."""
    he = halfedges(faces)
    _, inv, cnt = np.unique(edge_keys(he, undirected=True), return_inverse=True, return_counts=True)
    return he[cnt[inv.reshape(-1)] == 1]


@njit(cache=True)
def _root(parent, x):
    """The root of x's tree, halving the path on the way."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def _union_find(n, rows, cols):
    parent = np.arange(n)
    for k in range(rows.shape[0]):
        a = _root(parent, rows[k])
        b = _root(parent, cols[k])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    label = np.full(n, -1, np.int64)
    out = np.empty(n, np.int64)
    count = 0
    for x in range(n):
        r = _root(parent, x)
        if label[r] < 0:
            label[r] = count
            count += 1
        out[x] = label[r]
    return out, count


def components(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, int]:
    """Connected components of the undirected graph on nodes 0..n-1 with edges (rows[k], cols[k]):
    (label of each node, count), labels numbered in the order of each component's first node (as
    scipy's connected_components numbers them, without its ~0.2 s of imports). A union-find compiled
    with numba: linear time, where the charts relabel 70k faces a few times per unwrap."""
    return _union_find(int(n), np.ascontiguousarray(rows, np.int64), np.ascontiguousarray(cols, np.int64))


def edge_components(faces: np.ndarray, edge: np.ndarray | None = None) -> np.ndarray:
    """Edge-connected component id of each face (ids in first-face order). `edge`: the undirected edge id
    of each face-major half-edge (row 3 f + k, ids 0..E-1), when the caller has numbered them already."""
    if edge is None:
        _, edge = np.unique(edge_keys(halfedges(faces, by_face=True), undirected=True), return_inverse=True)
    edge = edge.reshape(-1)
    nf = len(faces)
    # faces sharing an edge: each face is joined to a node per edge
    n_e = int(edge.max()) + 1 if len(edge) else 0
    return components(nf + n_e, np.repeat(np.arange(nf), 3), nf + edge)[0][:nf]


def face_adjacency(faces: np.ndarray) -> np.ndarray:
    """(F, 3) neighbour across edge k = (corner k, corner k+1), -1 where the edge is a boundary or non-manifold."""
    i, j, _ = twin_halfedges(faces)
    nbr = np.full(3 * len(faces), -1, np.int64)
    nbr[i] = j // 3
    nbr[j] = i // 3
    return nbr.reshape(len(faces), 3)
