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
from numba import njit

from bake.mesh.topology import components, twin_halfedges, unique_rows

CREASE_DEG = 60.0   # three.js toCreasedNormals' default: a coarse 8-sided cylinder (45 deg) stays round


@njit(cache=True)
def _faces_and_angles(vertices, faces):
    """(unit face normals (F, 3), zero on degenerate faces; interior angle at each corner (F, 3), radians):
    one pass, where numpy's cross products and arctan2 took 0.7 s on 1.3M faces."""
    nf = faces.shape[0]
    fn = np.zeros((nf, 3))
    ang = np.zeros((nf, 3))
    e = np.empty((3, 3))                    # e[k] = corner k+1 - corner k
    for f in range(nf):
        for k in range(3):
            i, j = faces[f, k], faces[f, (k + 1) % 3]
            for d in range(3):
                e[k, d] = vertices[j, d] - vertices[i, d]
        nx = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
        ny = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
        nz = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0.0:
            fn[f, 0], fn[f, 1], fn[f, 2] = nx / length, ny / length, nz / length
        for k in range(3):
            o = (k + 2) % 3                 # corner k sees edges e[k] (out) and -e[o] (in)
            cx = -(e[k, 1] * e[o, 2] - e[k, 2] * e[o, 1])
            cy = -(e[k, 2] * e[o, 0] - e[k, 0] * e[o, 2])
            cz = -(e[k, 0] * e[o, 1] - e[k, 1] * e[o, 0])
            dot = 0.0 - (e[k, 0] * e[o, 0] + e[k, 1] * e[o, 1] + e[k, 2] * e[o, 2])   # +0 on a zero edge
            ang[f, k] = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), dot)
    return fn, ang


def face_normals_and_angles(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals by the winding (F, 3), zero on degenerate faces; corner angles (F, 3), radians)."""
    return _faces_and_angles(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64))


@njit(cache=True)
def _corner_sums(target, count, fn, angles):
    """Per target (a vertex, or a group of corners; `target[3 f + k]` is corner k of face f's): the face
    normals of its corners weighted by their angles, normalised; where they cancel, its first corner's
    face normal, and (0, 0, 1) for a target no corner names."""
    n = np.zeros((count, 3))
    first = np.full(count, -1, np.int64)
    for c in range(target.shape[0]):
        g, f = target[c], c // 3
        if first[g] < 0:
            first[g] = c
        w = angles[f, c % 3]
        for d in range(3):
            n[g, d] += w * fn[f, d]
    for g in range(count):
        length = np.sqrt(n[g, 0] ** 2 + n[g, 1] ** 2 + n[g, 2] ** 2)
        for d in range(3):
            if length > 1e-30:
                n[g, d] /= length
            elif first[g] >= 0:
                n[g, d] = fn[first[g] // 3, d]
            else:
                n[g, d] = 1.0 if d == 2 else 0.0
    return n


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit normals weighted by corner angle, smooth over every face at a vertex (trimesh's rule):
    what a loaded mesh without normals carries until `shade` creases them."""
    fn, angles = face_normals_and_angles(vertices, faces)
    return _corner_sums(np.ascontiguousarray(faces, np.int64).reshape(-1), len(vertices), fn, angles)


def creased(vertices: np.ndarray, faces: np.ndarray, weld: np.ndarray,
            crease_deg: float = CREASE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(group of each corner (3F,), unit normal of each group): corners of one welded vertex are one group
    where a chain of faces round it joins them across edges turning less than `crease_deg`; a group's
    normal is its faces' normals weighted by the corner angles."""
    wf = weld[faces]
    fn, angles = face_normals_and_angles(vertices, faces)
    i, j, _ = twin_halfedges(wf)                # half-edge 3 f + k runs from corner 3 f + k to 3 f + (k + 1) % 3
    smooth = np.einsum("ij,ij->i", fn[i // 3], fn[j // 3]) >= np.cos(np.radians(crease_deg))
    i, j = i[smooth], j[smooth]
    i1, j1 = i - i % 3 + (i + 1) % 3, j - j % 3 + (j + 1) % 3
    flat = wf.reshape(-1)
    same = flat[i] == flat[j]                   # the two faces walk the edge the same way (wound apart)
    rows = np.concatenate([i, i1])
    cols = np.concatenate([np.where(same, j, j1), np.where(same, j1, j)])
    group, count = components(3 * len(faces), rows, cols)
    return group, _corner_sums(group, count, fn, angles)


def shade(mesh, weld_units: np.ndarray, crease_deg: float = CREASE_DEG):
    """`mesh` (a bake.mesh.load.MeshData, which imports this module) with creased normals (`creased`) on
    the vertices whose normals the file did not give; `weld_units` (V,) keeps parts and boards apart
    (nothing welds across them). A vertex whose corners fall in several groups is split, one copy per
    group (and per UV); the file's normals stay as they are."""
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
    if mesh.uv is None and mine.all():               # one vertex per group (numbered by first corner already)
        rank, inverse = np.arange(len(normals)), group
        corners = np.full(len(normals), -1, np.int64)
        corners[group[::-1]] = np.arange(len(group))[::-1]
    else:
        # a file-normal corner keeps its vertex; a computed one becomes (its group, its UV): seams keep their UVs
        key = [np.where(mine, group, corner_vertex)[:, None].astype(np.float64), mine[:, None].astype(np.float64)]
        if mesh.uv is not None:
            key.append(np.where(mine[:, None], mesh.uv[corner_vertex], 0.0))
        first, inverse = unique_rows(np.concatenate(key, axis=1))
        order = np.argsort(first, kind="stable")     # new vertices in the order of their first corner
        rank = np.empty(len(order), np.int64)
        rank[order] = np.arange(len(order))
        corners = first[order]
    out = mesh.with_vertices(corner_vertex[corners], rank[inverse].reshape(-1, 3), computed_normals=None)
    picked = mine[corners]
    out.normals[picked] = normals[group[corners[picked]]].astype(out.normals.dtype)
    return out
