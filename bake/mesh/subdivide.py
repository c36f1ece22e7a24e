"""Faces longer than an atlas page cut into smaller ones: a 20 m beam modelled as a box has faces
20 m long, more texels than any texture at a chosen density holds, and a chart is never split across
textures. Every edge longer than the limit is halved (by both faces that share it, so no T-junction)
and each face split by the pattern of its halved edges, until no edge is longer: the surface is the
same (new vertices lie on the edges; normals and UVs interpolated), only finer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bake.mesh.load import MeshData, Part

MAX_ROUNDS = 40   # each round halves every long edge: 2^40 times the limit is beyond any float mesh


def _edge_lengths(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) length of edge k of each face: corner k to corner k + 1."""
    p = vertices[faces]
    return np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)


def _round(mesh: MeshData, long: np.ndarray) -> tuple[MeshData, np.ndarray]:
    """One round: every edge flagged in `long` (F, 3) halved, shared edges once; returns the finer mesh
    and for every new face the index of the face it came from (in order)."""
    faces = mesh.faces
    a, b = faces, faces[:, [1, 2, 0]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo.astype(np.int64) * np.int64(len(mesh.vertices)) + hi
    # an edge is halved when any face flags it: both faces of an edge see the same length, and a
    # duplicated vertex (split normals) gives the same key on both sides only when it is shared
    cut_keys, first = np.unique(key[long], return_index=True)
    mid_of = np.full(faces.shape, -1, np.int64)
    hit = np.isin(key, cut_keys)
    base = len(mesh.vertices)
    mid_of[hit] = base + np.searchsorted(cut_keys, key[hit])
    ea, eb = lo[long][first], hi[long][first]
    verts = np.concatenate([mesh.vertices, 0.5 * (mesh.vertices[ea] + mesh.vertices[eb])])
    n = mesh.normals[ea].astype(np.float64) + mesh.normals[eb]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    normals = np.concatenate([mesh.normals, n.astype(mesh.normals.dtype)])
    uv = None if mesh.uv is None else np.concatenate([mesh.uv, 0.5 * (mesh.uv[ea] + mesh.uv[eb])])
    topology = None
    if mesh.topology is not None:   # a midpoint's welded id: one per welded edge
        ta, tb = mesh.topology[ea], mesh.topology[eb]
        tkey = np.minimum(ta, tb).astype(np.int64) * np.int64(mesh.topology.max() + 1) + np.maximum(ta, tb)
        _, tinv = np.unique(tkey, return_inverse=True)
        topology = np.concatenate([mesh.topology, mesh.topology.max() + 1 + tinv.reshape(-1)])
    out, src = _split_faces(faces, mid_of)
    return replace(mesh, vertices=verts, faces=out, normals=normals, uv=uv, topology=topology), src


def _split_faces(faces: np.ndarray, mid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each face split by its halved edges (`mid` (F, 3): the midpoint of edge k, or -1), winding kept:
    none 1 face, one edge 2, two edges 3, all three 4. Returns (faces, source face of each), in the
    order of the source faces."""
    cut = mid >= 0
    count = cut.sum(axis=1)
    # turn each face's corners so its pattern starts at edge 0: one cut -> edge 0 cut; two -> edge 2 whole
    shift = np.zeros(len(faces), np.int64)
    one = count == 1
    shift[one] = np.argmax(cut[one], axis=1)
    two = count == 2
    shift[two] = (np.argmin(cut[two], axis=1) + 1) % 3
    r = (np.arange(3)[None, :] + shift[:, None]) % 3
    v = np.take_along_axis(faces, r, axis=1)
    m = np.take_along_axis(mid, r, axis=1)
    v0, v1, v2, m0, m1, m2 = v[:, 0], v[:, 1], v[:, 2], m[:, 0], m[:, 1], m[:, 2]
    pieces = {
        0: [(v0, v1, v2)],
        1: [(v0, m0, v2), (m0, v1, v2)],
        2: [(m0, v1, m1), (v0, m0, m1), (v0, m1, v2)],
        3: [(v0, m0, m2), (m0, v1, m1), (m2, m1, v2), (m0, m1, m2)],
    }
    per = np.array([1, 2, 3, 4])[count]
    start = np.concatenate([[0], np.cumsum(per)[:-1]])
    out = np.empty((int(per.sum()), 3), np.int64)
    for k, tris in pieces.items():
        sel = np.flatnonzero(count == k)
        for j, (x, y, z) in enumerate(tris):
            out[start[sel] + j] = np.column_stack([x[sel], y[sel], z[sel]])
    return out, np.repeat(np.arange(len(faces)), per)


def split_long_edges(mesh: MeshData, max_len: float) -> tuple[MeshData, int]:
    """`mesh` with no edge longer than `max_len` (mesh units), and the number of faces added. Parts keep
    their runs of faces, boards their faces; a mesh with no long edge comes back as it is."""
    if not len(mesh.faces) or not np.isfinite(max_len) or max_len <= 0:
        return mesh, 0
    start_faces = len(mesh.faces)
    origin = np.arange(start_faces)
    for _ in range(MAX_ROUNDS):
        long = _edge_lengths(mesh.vertices, mesh.faces) > max_len
        if not long.any():
            break
        mesh, src = _round(mesh, long)
        origin = origin[src]
    if len(mesh.faces) == start_faces:
        return mesh, 0
    bounds = np.searchsorted(origin, np.arange(start_faces + 1))   # new face runs of each old face
    parts = [Part(p.name, int(bounds[p.face_start]), int(bounds[p.face_stop]), p.node, p.transform, p.gltf)
             for p in mesh.parts]
    group = None if mesh.face_group is None else np.asarray(mesh.face_group)[origin]
    return replace(mesh, parts=parts, face_group=group), len(mesh.faces) - start_faces
