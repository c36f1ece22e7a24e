"""Mesh repair before unwrapping, with pymeshlab, keeping the asset's UV seams and parts.

The repair works on a *topology* copy of the mesh in which coincident positions of one part
are welded (so STL soups and split normals become a connected surface); pymeshlab removes
duplicate and zero-area faces, repairs non-manifold edges and vertices and re-orients faces
coherently there. Every face carries its original index through pymeshlab (as face quality),
so the result is mapped back onto the asset's own vertices: UVs, normals and UV seams are
never welded, only exact duplicates (same part, position, UV and normal) are merged. Holes the
repair itself opened (removing a face instead of a fin) are closed again.

`repair` returns the repaired mesh and the counts reported under `repair` in the summary.
"""

from __future__ import annotations

import numpy as np

from bake.errors import WoodbakeError
from bake.mesh.load import MeshData, Part
from bake.mesh.repair_check import pymeshlab_noop
from bake.mesh.topology import (boundary_halfedges, edge_components, edge_keys, halfedges, unique_rows,
                                walked_twice)

MAX_FILL_LOOP = 64  # longest hole (edges) the repair closes again


def _groups(mesh: MeshData) -> int:
    """How many boards the mesh's faces are grouped in (1 without boards)."""
    return int(mesh.face_group.max()) + 1 if mesh.face_group is not None and len(mesh.face_group) else 1


def _face_parts(mesh: MeshData) -> np.ndarray:
    """The weld unit of each face: its part, and within it its board (part * boards + board), so that
    nothing welds across parts or boards; `_regroup` recovers both."""
    fp = np.zeros(len(mesh.faces), np.int64)
    for i, p in enumerate(mesh.parts):
        fp[p.face_start:p.face_stop] = i
    if mesh.face_group is not None:
        fp = fp * _groups(mesh) + mesh.face_group
    return fp


def part_of_vertex(mesh: MeshData) -> np.ndarray:
    """The weld unit of each vertex (`_face_parts` of a face using it; no vertex is two boards')."""
    part = np.zeros(len(mesh.vertices), np.int64)
    part[mesh.faces.reshape(-1)] = np.repeat(_face_parts(mesh), 3)
    return part


def _fill_new_holes(faces: np.ndarray, old_boundary: set) -> tuple[np.ndarray, int]:
    """Fan-fill boundary loops made only of edges that were interior before the repair."""
    bnd = boundary_halfedges(faces)
    if not len(bnd):
        return np.empty((0, 3), np.int64), 0
    new = np.array([(min(a, b), max(a, b)) not in old_boundary for a, b in bnd])
    bnd = bnd[new]
    nxt: dict[int, int] = {}
    ambiguous = set()
    for a, b in bnd:
        if a in nxt:
            ambiguous.add(int(a))
        nxt[int(a)] = int(b)
    seen: set[int] = set()
    fill, holes = [], 0
    for start in sorted(nxt):
        if start in seen or start in ambiguous:
            continue
        loop, v, ok = [start], nxt[start], True
        while v != start:
            if v in seen or v in ambiguous or v not in nxt or len(loop) > MAX_FILL_LOOP:
                ok = False
                break
            loop.append(v)
            v = nxt[v]
        seen.update(loop)
        if not ok or len(loop) < 3:
            continue
        holes += 1
        # The loop runs along existing faces' half-edges; fill faces run the other way.
        for i in range(1, len(loop) - 1):
            fill.append((loop[0], loop[i + 1], loop[i]))
    return np.asarray(fill, np.int64).reshape(-1, 3), holes


def _regroup(mesh: MeshData, verts, normals, uv, faces_out, fpart_out, weld_id, computed) -> MeshData:
    """5. Faces grouped by part again (stable), parts renumbered; each face keeps its board."""
    g = _groups(mesh)
    order = np.argsort(fpart_out // g, kind="stable")
    faces_out, unit = faces_out[order], fpart_out[order]
    fpart_out = unit // g
    parts = []
    for i, p in enumerate(mesh.parts):
        idx = np.nonzero(fpart_out == i)[0]
        if len(idx):
            parts.append(Part(p.name, int(idx[0]), int(idx[-1]) + 1, p.node, p.transform, p.gltf))
    if not mesh.parts:
        parts = [Part(mesh.name, 0, len(faces_out))]
    return MeshData(vertices=verts, faces=faces_out, normals=normals, uv=uv, name=mesh.name, parts=parts,
                    topology=np.asarray(weld_id, np.int64), scene=mesh.scene, gltf=mesh.gltf,
                    face_group=unit % g if mesh.face_group is not None else None, computed_normals=computed)


def repair(mesh: MeshData, quick: bool = True) -> tuple[MeshData, dict]:
    """Repair `mesh` (see module doc); returns (repaired mesh, counts). With `quick`, a mesh that the
    pymeshlab filters would leave as it is (bake/mesh/repair_check.py) skips them: same result, less time."""
    report = {"duplicate_vertices": 0, "unreferenced_vertices": 0, "duplicate_faces": 0, "zero_area_faces": 0,
              "non_manifold_faces_removed": 0, "non_manifold_vertices_split": 0, "faces_flipped": 0,
              "holes_closed": 0, "faces_added": 0}
    report["duplicate_faces"] = int(mesh.duplicate_faces)   # dropped on load already (bake.mesh.dedupe)
    v, f = mesh.vertices, mesh.faces
    vpart = part_of_vertex(mesh)
    fpart = _face_parts(mesh)

    # 1. Unreferenced vertices, then exact duplicates (part, position, UV, normal): no seam is welded.
    used = np.zeros(len(v), bool)
    used[f.reshape(-1)] = True
    report["unreferenced_vertices"] = int((~used).sum())
    cols = [vpart[:, None].astype(np.float64), v, mesh.normals.astype(np.float64)]
    if mesh.uv is not None:
        cols.append(mesh.uv)
    key = np.concatenate(cols, axis=1)[used]
    keep_idx = np.nonzero(used)[0]
    first, inv = unique_rows(key)
    report["duplicate_vertices"] = int(len(keep_idx) - len(first))
    remap = np.full(len(v), -1, np.int64)
    remap[keep_idx] = inv
    vsel = keep_idx[first]
    verts, normals = v[vsel], mesh.normals[vsel]
    uv = mesh.uv[vsel] if mesh.uv is not None else None
    computed = mesh.computed_normals[vsel] if mesh.computed_normals is not None else None
    vpart = vpart[vsel]
    faces = remap[f]

    # 2. Topology copy: coincident positions of one part welded. Parts stay apart: two parts that
    # touch along a face keep both faces (each part is its own closed object).
    tfirst, topo = unique_rows(np.concatenate([vpart[:, None].astype(np.float64), verts], axis=1))
    tverts = verts[tfirst]
    tfaces = topo[faces]
    if quick and pymeshlab_noop(tverts, tfaces):   # nothing for pymeshlab: its result is known
        return _regroup(mesh, verts, normals, uv, faces, fpart, topo, computed), report

    import pymeshlab  # heavy: imported only when a repair runs
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=tverts, face_matrix=tfaces.astype(np.int32),
                               f_scalar_array=np.arange(len(tfaces), dtype=np.float64)))

    def nfaces():
        return ms.current_mesh().face_number()

    n0 = nfaces()
    ms.meshing_remove_duplicate_faces()
    report["duplicate_faces"] += n0 - nfaces()
    n0 = nfaces()
    ms.meshing_remove_null_faces()
    report["zero_area_faces"] = n0 - nfaces()
    n0 = nfaces()
    ms.meshing_repair_non_manifold_edges(method=0)  # remove the fewest faces
    report["non_manifold_faces_removed"] = n0 - nfaces()
    nv0 = ms.current_mesh().vertex_number()
    ms.meshing_repair_non_manifold_vertices()
    report["non_manifold_vertices_split"] = ms.current_mesh().vertex_number() - nv0
    # Re-orient only when some edge is walked the same way by two faces: pymeshlab re-orients every
    # component from its first face and would otherwise turn consistent regions around.
    if walked_twice(np.asarray(ms.current_mesh().face_matrix(), np.int64)):
        ms.meshing_re_orient_faces_coherently()
    cm = ms.current_mesh()
    out_f = np.asarray(cm.face_matrix(), np.int64)
    src = np.rint(np.asarray(cm.face_scalar_array())).astype(np.int64)
    out_v = np.asarray(cm.vertex_matrix(), np.float64)
    if len(out_f) == 0:
        raise WoodbakeError(f"mesh {mesh.name} has no usable faces after repair (only duplicate, degenerate or "
                            "broken ones): fix the export")

    # 3. Back onto the asset's vertices: pymeshlab keeps each face's corners, maybe rotated or
    # reversed; match its corners to the original ones by position (a face's corners differ).
    order = np.argsort(src, kind="stable")
    out_f, src = out_f[order], src[order]
    pv = out_v[out_f]                      # (F, 3, 3) pymeshlab corners
    ov = tverts[tfaces[src]]               # (F, 3, 3) original corners
    perm = np.zeros((len(src), 3), np.int64)
    for k in range(3):
        for j in range(3):
            perm[np.all(pv[:, k] == ov[:, j], axis=1), k] = j
    flipped = ((perm[:, 1] - perm[:, 0]) % 3) != 1
    # pymeshlab orients each component after its first face: a closed component is turned to enclose a
    # positive volume (outward, as renderers cull), an open one keeps the file's majority orientation (by
    # area), so consistently wound pieces are never turned inside out.
    _, edge, uses = np.unique(edge_keys(halfedges(out_f, by_face=True), undirected=True), return_inverse=True,
                              return_counts=True)
    comp = edge_components(out_f, edge)
    area = np.linalg.norm(np.cross(pv[:, 1] - pv[:, 0], pv[:, 2] - pv[:, 0]), axis=1)
    flipped_area = np.bincount(comp, weights=area * flipped)
    total_area = np.bincount(comp, weights=area)
    centre = pv.reshape(-1, 3).mean(axis=0)
    volume = np.bincount(comp, weights=np.einsum("ij,ij->i", pv[:, 0] - centre,
                                                 np.cross(pv[:, 1] - centre, pv[:, 2] - centre)))
    open_face = (uses[edge.reshape(-1)] != 2).reshape(-1, 3).any(axis=1)    # on a boundary (or a fin)
    closed = np.bincount(comp, weights=open_face, minlength=len(volume)) == 0
    invert = np.where(closed, volume < 0, flipped_area > 0.5 * total_area)[comp]
    out_f = np.where(invert[:, None], out_f[:, ::-1], out_f)
    perm = np.where(invert[:, None], perm[:, ::-1], perm)
    flipped = ((perm[:, 1] - perm[:, 0]) % 3) != 1
    report["faces_flipped"] = int(flipped.sum())
    # asset vertices in the (possibly inverted) corner order of out_f: corner k of `aligned` and of
    # `out_f` are the same point (before, inverted components paired a corner with its neighbour's weld id)
    aligned = np.take_along_axis(faces[src], perm, axis=1)
    topo_faces = topo[aligned]             # welded ids before the repair (hole detection)

    # Non-manifold vertex splits: a corner's topology id is pymeshlab's vertex; an asset vertex used
    # under two ids is split so the unwrapper sees the repaired topology.
    corner_vertex, corner_weld = aligned.reshape(-1), out_f.reshape(-1)
    cfirst, cinv = unique_rows(np.stack([corner_vertex, corner_weld], axis=1))
    new_src_vertex = corner_vertex[cfirst]
    weld_id = corner_weld[cfirst]
    faces_out = cinv.reshape(-1, 3)
    verts, normals = verts[new_src_vertex], normals[new_src_vertex]
    uv = uv[new_src_vertex] if uv is not None else None
    computed = computed[new_src_vertex] if computed is not None else None
    fpart_out = fpart[src]

    # 4. Close the holes the repair opened (found on the old topology; a fill corner reuses one
    # asset vertex at that position).
    old_bnd = {(int(min(a, b)), int(max(a, b))) for a, b in boundary_halfedges(tfaces)}
    fill, holes = _fill_new_holes(topo_faces, old_bnd)
    if len(fill):
        rep_vertex = np.full(len(tverts), -1, np.int64)
        rep_vertex[topo_faces.reshape(-1)[::-1]] = faces_out.reshape(-1)[::-1]  # first corner wins
        fill_faces = rep_vertex[fill]
        owner = {}
        for e0, e1 in ((0, 1), (1, 2), (2, 0)):
            for a, b, fp in zip(topo_faces[:, e0], topo_faces[:, e1], fpart_out):
                owner[(int(b), int(a))] = int(fp)
        fill_part = np.array([owner.get((int(a), int(b)), owner.get((int(b), int(c)), 0)) for a, b, c in fill])
        faces_out = np.concatenate([faces_out, fill_faces])
        fpart_out = np.concatenate([fpart_out, fill_part])
        report["holes_closed"] = int(holes)
        report["faces_added"] = int(len(fill))

    return _regroup(mesh, verts, normals, uv, faces_out, fpart_out, weld_id, computed), report
