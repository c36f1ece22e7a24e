"""The cheap check before repair's pymeshlab work: does the welded topology have anything pymeshlab's
filters would change?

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
from numba import njit

from bake.mesh.topology import components, twin_halfedges, unique_rows, walked_twice

MIN_AREA_REL = 1e-10   # a face's double area below this x (bounding-box diagonal)^2 is left to pymeshlab


@njit(cache=True)
def _double_area(a, b, c):
    """|(b - a) x (c - a)| with the differences and the cross product in the points' own precision."""
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    vx, vy, vz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    return np.sqrt(np.float64(cx) ** 2 + np.float64(cy) ** 2 + np.float64(cz) ** 2)


@njit(cache=True)
def _all_areas_above(v64, v32, f, bound):
    """Whether every face's double area exceeds `bound` both in float64 and in float32 arithmetic (one pass,
    where numpy's two cross products over copies took 0.4 s on 1.3M faces)."""
    for k in range(f.shape[0]):
        a, b, c = f[k, 0], f[k, 1], f[k, 2]
        if not (_double_area(v64[a], v64[b], v64[c]) > bound and _double_area(v32[a], v32[b], v32[c]) > bound):
            return False
    return True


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
    if not _all_areas_above(v, v.astype(np.float32), f, MIN_AREA_REL * diag2):
        return False
    # duplicate faces (same vertex set, any order or winding)
    sf = np.sort(f, axis=1)
    if int(sf[:, 2].max()) < (1 << 21):     # one int64 per face: a sort of keys, not of rows
        key = np.sort((sf[:, 0] << 42) | (sf[:, 1] << 21) | sf[:, 2])
        if np.any(key[1:] == key[:-1]):
            return False
    elif len(unique_rows(sf)[0]) != nf:
        return False
    # edges: at most two faces, walked in opposite directions (so no re-orientation either)
    if walked_twice(f):
        return False
    first, second, crowded = twin_halfedges(f)     # half-edge a->b (corner 3f+k -> 3f+k+1) and its twin b->a
    if crowded:                                    # three or more half-edges on one edge
        return False
    # vertices: the corners around each vertex are one fan, connected across the interior edges
    nxt = (np.arange(3 * nf) // 3) * 3 + (np.arange(3 * nf) % 3 + 1) % 3
    rows = np.concatenate([first, nxt[first]])
    cols = np.concatenate([nxt[second], second])
    return components(3 * nf, rows, cols)[1] == int(np.count_nonzero(np.bincount(f.reshape(-1))))
