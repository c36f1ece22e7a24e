"""The cheap check before repair's pymeshlab work (issue 12): does the welded topology have anything
pymeshlab's filters would change?

`repair` (bake/mesh/repair.py) runs four pymeshlab filters on the topology copy (duplicate faces, null
faces, non-manifold edges, non-manifold vertices) and re-orients only when some edge is walked the
same way twice. `pymeshlab_noop` is True only when none of them can act: every face has three
different vertices and a clearly positive area, no two faces have the same vertex set, every edge
has at most two faces and those walk it in opposite directions, and the faces around every vertex
form one edge-connected fan. Then repair's result is known without pymeshlab (the faces as they
are, welded ids as topology); anything doubtful answers False and the full repair runs.
"""

from __future__ import annotations

import numpy as np

MIN_AREA_REL = 1e-10   # a face's double area below this x (bounding-box diagonal)^2 is left to pymeshlab


def _sorted_rows_unique(rows: np.ndarray) -> bool:
    """True when no two rows of the (N, 3) int array are equal."""
    if len(rows) < 2:
        return True
    order = np.lexsort(rows.T[::-1])
    s = rows[order]
    return not np.any(np.all(s[1:] == s[:-1], axis=1))


def pymeshlab_noop(tverts: np.ndarray, tfaces: np.ndarray) -> bool:
    """True when repair's pymeshlab filters would leave (tverts, tfaces) exactly as they are."""
    f = np.asarray(tfaces, np.int64)
    nf = len(f)
    if nf == 0:
        return False
    # degenerate: a repeated vertex, or an area that is (nearly) zero in double or single precision
    if np.any((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])):
        return False
    v = np.asarray(tverts, np.float64)
    diag2 = float(np.sum(np.ptp(v, axis=0) ** 2)) if len(v) else 0.0
    if not np.isfinite(v).all() or diag2 <= 0:
        return False
    for dtype in (np.float64, np.float32):
        p = v.astype(dtype)[f]
        c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        dbl = np.sqrt(np.einsum("ij,ij->i", c.astype(np.float64), c.astype(np.float64)))
        if not np.all(dbl > MIN_AREA_REL * diag2):
            return False
    # duplicate faces (same vertex set, any order or winding)
    if not _sorted_rows_unique(np.sort(f, axis=1)):
        return False
    # edges: at most two faces, walked in opposite directions (so no re-orientation either)
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    n = int(f.max()) + 1
    directed = a * n + b
    ds = np.sort(directed)
    if np.any(ds[1:] == ds[:-1]):
        return False
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    und = lo * n + hi
    order = np.argsort(und, kind="stable")
    us = und[order]
    same = us[1:] == us[:-1]
    if np.any(same[1:] & same[:-1]):          # three or more half-edges on one edge
        return False
    # vertices: the corners around each vertex are one fan, connected across the interior edges
    first = order[:-1][same]                  # half-edge a->b of face f (corner ids 3f+k -> 3f+k+1)
    second = order[1:][same]                  # its twin b->a
    nxt = (np.arange(3 * nf) // 3) * 3 + (np.arange(3 * nf) % 3 + 1) % 3
    rows = np.concatenate([first, nxt[first]])
    cols = np.concatenate([nxt[second], second])
    return component_count(3 * nf, rows, cols) == int(np.count_nonzero(np.bincount(a)))


def component_count(n: int, rows: np.ndarray, cols: np.ndarray) -> int:
    """Connected components of the undirected graph on nodes 0..n-1 with edges (rows[k], cols[k]), in numpy
    (scipy's connected_components needs ~0.2 s of imports, most of a small bake's repair): hooking each
    root onto the smallest root it touches, then pointer jumping, until every edge lies in one tree; the
    trees touching another tree at least halve in number every round."""
    lab = np.arange(n, dtype=np.int64)
    rows = np.asarray(rows, np.int64)
    cols = np.asarray(cols, np.int64)
    while True:
        a, b = lab[rows], lab[cols]
        diff = a != b
        if not diff.any():
            return int(np.count_nonzero(lab == np.arange(n)))
        a, b = a[diff], b[diff]
        lo = np.minimum(a, b)
        np.minimum.at(lab, a, lo)
        np.minimum.at(lab, b, lo)
        while True:                        # pointer jumping: every node to its tree's root
            up = lab[lab]
            if np.array_equal(up, lab):
                break
            lab = up
