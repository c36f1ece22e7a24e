"""Vertex normals for the faces a file gave none: smooth across gentle edges, split at creases.

trimesh averages a missing normal over every face at the vertex, so a box or a board without `vn`
lines shades like a pillow (normals 45-55 degrees off its faces) and its normal map fades there
(bake.texture.pbr.relief_weights). Here the corners round a welded vertex share one normal only across
edges whose faces turn less than the crease angle (as three.js's toCreasedNormals and Blender's smooth
by angle do): a scan stays smooth, a box's 90-degree edges are hard, and UV seams do not split a normal.
Runs after the repair, so the faces' winding is the repaired one.
"""

from __future__ import annotations

import numpy as np

from bake.mesh.load import MeshData
from bake.mesh.topology import components, twin_halfedges, unique_rows

CREASE_DEG = 60.0   # three.js toCreasedNormals' default: a coarse 8-sided cylinder (45 deg) stays round


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) interior angle at each corner (radians; 0 on degenerate faces)."""
    tri = vertices[faces]
    out = np.empty(faces.shape, np.float64)
    for k in range(3):
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return out


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) unit normals by the winding (zero on degenerate faces)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)


def creased(vertices: np.ndarray, faces: np.ndarray, weld: np.ndarray,
            crease_deg: float = CREASE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(group of each corner (3F,), unit normal of each group): corners of one welded vertex are one group
    where a chain of faces round it joins them across edges turning less than `crease_deg`; a group's
    normal is its faces' normals weighted by the corner angles."""
    wf = weld[faces]
    fn = face_normals(vertices, faces)
    i, j, _ = twin_halfedges(wf)                # half-edge 3 f + k runs from corner 3 f + k to 3 f + (k + 1) % 3
    smooth = np.einsum("ij,ij->i", fn[i // 3], fn[j // 3]) >= np.cos(np.radians(crease_deg))
    i, j = i[smooth], j[smooth]
    i1, j1 = i - i % 3 + (i + 1) % 3, j - j % 3 + (j + 1) % 3
    flat = wf.reshape(-1)
    same = flat[i] == flat[j]                   # the two faces walk the edge the same way (wound apart)
    rows = np.concatenate([i, i1])
    cols = np.concatenate([np.where(same, j, j1), np.where(same, j1, j)])
    group, count = components(3 * len(faces), rows, cols)
    weight = (corner_angles(vertices, faces)[..., None] * fn[:, None, :]).reshape(-1, 3)
    n = np.stack([np.bincount(group, weights=weight[:, d], minlength=count) for d in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    first = np.full(count, -1, np.int64)
    first[group[::-1]] = np.arange(len(group))[::-1]
    n = np.where(length > 1e-30, n / np.maximum(length, 1e-300), np.repeat(fn, 3, axis=0)[first])
    return group, n


def shade(mesh: MeshData, weld_units: np.ndarray, crease_deg: float = CREASE_DEG) -> MeshData:
    """`mesh` with creased normals (`creased`) on the vertices whose normals the file did not give;
    `weld_units` (V,) keeps parts and boards apart (nothing welds across them). A vertex whose corners
    fall in several groups is split, one copy per group (and per UV); the file's normals stay as they are."""
    computed = mesh.computed_normals
    if computed is None or not computed.any():
        return mesh
    if mesh.topology is not None:
        weld = mesh.topology
    else:
        weld = unique_rows(np.concatenate([weld_units[:, None].astype(np.float64), mesh.vertices], axis=1))[1]
    group, normals = creased(mesh.vertices, mesh.faces, weld, crease_deg)
    corner_vertex = mesh.faces.reshape(-1)
    mine = computed[corner_vertex]
    # a file-normal corner keeps its vertex; a computed one becomes (its group, its UV): seams keep their UVs
    key = [np.where(mine, group, corner_vertex)[:, None].astype(np.float64), mine[:, None].astype(np.float64)]
    if mesh.uv is not None:
        key.append(np.where(mine[:, None], mesh.uv[corner_vertex], 0.0))
    first, inverse = unique_rows(np.concatenate(key, axis=1))
    order = np.argsort(first, kind="stable")         # new vertices in the order of their first corner
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    corners = first[order]
    out = mesh.with_vertices(corner_vertex[corners], rank[inverse].reshape(-1, 3), computed_normals=None)
    picked = mine[corners]
    out.normals[picked] = normals[group[corners[picked]]].astype(out.normals.dtype)
    return out
