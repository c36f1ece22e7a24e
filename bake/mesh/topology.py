"""Mesh topology over face arrays: half-edges, undirected edge keys, boundaries, edge-connected
components, face adjacency, and bit-exact unique rows. One statement each, shared by the repair, the
charts and the UV checks."""

from __future__ import annotations

import numpy as np


def halfedges(faces: np.ndarray) -> np.ndarray:
    """(3F, 2) directed edges: all faces' edge (0, 1), then (1, 2), then (2, 0) (row k F + f is edge k of face f)."""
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


def edge_keys(und: np.ndarray) -> np.ndarray:
    """One int64 per undirected edge (rows (a, b), a <= b), ordered as the rows are lexicographically."""
    n = int(und.max()) + 1 if len(und) else 1
    return und[:, 0].astype(np.int64) * n + und[:, 1]


def boundary_halfedges(faces: np.ndarray) -> np.ndarray:
    """Directed edges (a, b) of `faces` whose twin (b, a) and whose copies are absent: the boundary."""
    he = halfedges(faces)
    und = np.sort(he, axis=1)
    _, inv, cnt = np.unique(edge_keys(und), return_inverse=True, return_counts=True)
    return he[cnt[inv.reshape(-1)] == 1]


def edge_components(faces: np.ndarray, nverts: int) -> np.ndarray:
    """Edge-connected component id of each face."""
    import scipy.sparse as sp  # lazy: scipy (~0.2 s of imports) only when repair's pymeshlab pass ran
    from scipy.sparse.csgraph import connected_components  # lazy: as above
    he = halfedges(faces)
    und = np.sort(he, axis=1)
    _, inv = np.unique(edge_keys(und), return_inverse=True)
    inv = inv.reshape(-1)
    fid = np.tile(np.arange(len(faces)), 3)
    # faces sharing an edge: connect each face to a node per edge
    n_e = int(inv.max()) + 1 if len(inv) else 0
    g = sp.coo_matrix((np.ones(len(fid)), (fid, len(faces) + inv)), shape=(len(faces) + n_e,) * 2)
    _, lab = connected_components(g, directed=False)
    return lab[:len(faces)]


def face_adjacency(faces: np.ndarray, nverts: int) -> np.ndarray:
    """(F, 3) neighbour across edge k = (corner k, corner k+1), -1 where the edge is a boundary or non-manifold."""
    f = len(faces)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo.astype(np.int64) * np.int64(nverts) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    nbr = np.full(3 * f, -1, np.int64)
    same = ks[1:] == ks[:-1]
    # an edge shared by exactly two corners-edges (not three or more)
    start = np.flatnonzero(same)
    ok = np.ones(len(start), bool)
    ok &= ~np.concatenate([[False], same[:-1]])[start]          # not preceded by an equal key
    nxt = np.concatenate([same[1:], [False]])
    ok &= ~nxt[start]                                             # not followed by a third
    i, j = order[start[ok]], order[start[ok] + 1]
    nbr[i] = j // 3
    nbr[j] = i // 3
    return nbr.reshape(f, 3)
