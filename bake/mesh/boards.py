"""Boards: an asset split into the pieces of wood it is made of, each with its oriented box.

A board is an edge-connected piece of one part (the surface welded by position, so split normals
do not cut it), or, where one piece is plainly several boxes joined (a table top with its apron, an
L-bracket, a frame: faces on a few axis planes of the piece's frame), each of those boxes. A piece
that is neither box-like nor long (a vase, a bowl, a bust, a scanned figure) is a carving: all the
carvings of an asset stay one piece of wood, so the wood runs on across them as in one log.

Pure functions over face arrays; `split` is the entry point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bake.mesh.load import MeshData
from bake.mesh.topology import components, edge_components, edge_keys, face_adjacency, halfedges, unique_rows

BOARD_BOXINESS = 0.75   # a piece with this share of its area on its oriented box's faces is a board
BOARD_ELONGATION = 3.0  # ... as is one this many times longer than wide (a leg, a turned spindle, a rail)
AXIS_COS = np.cos(np.radians(12.0))   # a face "on" a box face: its normal within 12 degrees of the box axis
PLANE_TOL = 0.02        # ... and its plane within 2 % of the box's largest extent of that face
ORTHO_COS = np.cos(np.radians(3.0))   # a piece made of boxes: all but ORTHO_SLACK of its area on axis planes
ORTHO_SLACK = 0.02
MAX_CUTS = 16           # a box decomposition considers at most this many distinct planes per axis


@dataclass(frozen=True)
class Board:
    """One piece of wood: its faces, part, kind and oriented box (centre, axes, size).

    `axes` rows are unit vectors, right-handed: length, width, thickness (size descending), so the
    trunk axis of a board runs along axes[0]."""

    faces: np.ndarray        # (n,) face indices into the mesh
    part: int                # the part (glTF primitive, OBJ object) the faces belong to
    kind: str                # "board" | "carving"
    centre: np.ndarray       # (3,) mesh units
    axes: np.ndarray         # (3, 3) rows: length, width, thickness directions
    size: np.ndarray         # (3,) length >= width >= thickness, mesh units
    boxiness: float = 0.0    # the share of the area on the box's faces
    joined: bool = False     # cut out of a larger piece by the box decomposition


def welded_faces(vertices: np.ndarray, faces: np.ndarray, topology: np.ndarray | None = None) -> np.ndarray:
    """`faces` over welded vertex ids: the repair's topology when known, else bit-equal positions merged."""
    if topology is not None:
        return np.asarray(topology, np.int64)[faces]
    _, inverse = unique_rows(np.asarray(vertices, np.float64))
    return inverse[faces]


def manifold_components(welded: np.ndarray) -> np.ndarray:
    """Component id of each face, faces joined only across edges that exactly two faces share: boards
    that touch along an edge (planks side by side, welded by position) stay apart."""
    nbr = face_adjacency(welded)
    f = np.repeat(np.arange(len(welded)), 3)
    g = nbr.reshape(-1)
    ok = g >= 0
    return components(len(welded), f[ok], g[ok])[0]


def _face_geometry(vertices, faces):
    tri = np.asarray(vertices, np.float64)[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(area2, 1e-300)[:, None]
    return tri, normal, 0.5 * area2, tri.mean(axis=1)


def _extent(points: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, size) of the box of `points` in the frame `axes` (rows)."""
    local = points @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    return ((lo + hi) / 2.0) @ axes, hi - lo


SUPPORT_FACES = 2048   # the cone support of a direction is measured on at most this many faces


def _dominant(normal: np.ndarray, area: np.ndarray, cos: float) -> np.ndarray | None:
    """The face direction (up to sign) that carries the most area within the cone `cos`, refined to
    the area-weighted mean of that cone; None when there are no faces. Candidates are the 128
    largest faces, their support counted on the SUPPORT_FACES largest (a box's faces are among them)."""
    if not len(area) or area.sum() <= 0:
        return None
    big = np.argsort(-area, kind="stable")
    sample = big[:SUPPORT_FACES]
    cand = normal[big[:128]]
    support = (np.abs(cand @ normal[sample].T) >= cos) @ area[sample]
    best = cand[int(np.argmax(support))]
    cone = np.abs(normal @ best) >= cos
    mean = ((normal[cone] * np.sign(normal[cone] @ best)[:, None]) * area[cone, None]).sum(axis=0)
    return mean / np.linalg.norm(mean)


def _normal_frame(normal: np.ndarray, area: np.ndarray) -> np.ndarray | None:
    """A frame from the surface's dominant face directions: the direction carrying the most area,
    then the most-area direction at right angles to it (a box's own axes); None without flat faces."""
    first = _dominant(normal, area, AXIS_COS)
    if first is None:
        return None
    side = np.abs(normal @ first) < np.sin(np.radians(12.0))
    second = _dominant(normal[side], area[side], AXIS_COS) if side.any() else None
    if second is None:
        return None
    second = second - first * (second @ first)
    if np.linalg.norm(second) < 1e-9:
        return None
    second /= np.linalg.norm(second)
    return np.array([first, second, _cross(first, second)])


def _pca_frame(points: np.ndarray, weight: np.ndarray) -> np.ndarray:
    c = (points * weight[:, None]).sum(axis=0) / max(weight.sum(), 1e-300)
    d = points - c
    cov = (d * weight[:, None]).T @ d
    vec = np.linalg.eigh(cov)[1].T[::-1]
    vec[2] = _cross(vec[0], vec[1])
    return vec


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs tens of microseconds on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def oriented_box(points: np.ndarray, normal: np.ndarray, area: np.ndarray, centroid: np.ndarray):
    """(centre, axes, size) of a tight box about `points`: the box on the dominant face directions when
    the surface lies on it (a board), else the smaller of that and the principal-axes box; axes sorted
    so size descends (length, width, thickness)."""
    best = None
    nf = _normal_frame(normal, area)
    if nf is not None:
        centre, size = _extent(points, nf)
        best = (float(np.prod(size + 1e-9 * max(size.max(), 1e-300))), centre, nf, size)
        if boxiness(normal, area, centroid, centre, nf, size) < BOARD_BOXINESS:
            axes = _pca_frame(centroid, area)
            centre, size = _extent(points, axes)
            vol = float(np.prod(size + 1e-9 * max(size.max(), 1e-300)))
            if vol < best[0] * (1 - 1e-6):
                best = (vol, centre, axes, size)
    else:
        axes = _pca_frame(centroid, area)
        best = (0.0, *_extent(points, axes)[:1], axes, _extent(points, axes)[1])
    _, centre, axes, size = best
    order = np.argsort(-size, kind="stable")
    axes, size = axes[order], size[order]
    axes[2] = _cross(axes[0], axes[1])
    return centre, axes, size


def boxiness(normal, area, centroid, centre, axes, size) -> float:
    """The share of the area on the box's six faces (normal along a box axis, plane on the box face)."""
    total = area.sum()
    if total <= 0:
        return 0.0
    local = (centroid - centre) @ axes.T
    on = np.zeros(len(area), bool)
    for k in range(3):
        along = np.abs(normal @ axes[k]) >= AXIS_COS
        near = np.abs(np.abs(local[:, k]) - size[k] / 2.0) <= PLANE_TOL * max(size.max(), 1e-300)
        on |= along & near
    return float(area[on].sum() / total)


def _winding(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Generalised winding number of closed triangles `tri` at `points` (about 1 inside, 0 outside)."""
    out = np.zeros(len(points))
    for s in range(0, len(points), 2048):
        p = points[s:s + 2048, None, None, :]
        a, b, c = tri[None, :, 0] - p[:, :, 0], tri[None, :, 1] - p[:, :, 0], tri[None, :, 2] - p[:, :, 0]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("...i,...i->...", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("...i,...i->...", a, b) * lc + np.einsum("...i,...i->...", b, c) * la \
            + np.einsum("...i,...i->...", c, a) * lb
        out[s:s + 2048] = (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * np.pi)
    return out


def _cuts(values: np.ndarray, tol: float) -> np.ndarray:
    """Distinct plane positions among `values` (merged within `tol`)."""
    v = np.sort(values)
    keep = np.concatenate([[True], np.diff(v) > tol])
    groups = np.cumsum(keep) - 1
    return np.array([v[groups == g].mean() for g in range(groups[-1] + 1)])


def _largest_box(free: np.ndarray, widths: tuple[np.ndarray, np.ndarray, np.ndarray]):
    """The fully free cell box of most volume: ((i0, i1), (j0, j1), (k0, k1)) half-open, or None."""
    p = np.zeros(tuple(s + 1 for s in free.shape))
    p[1:, 1:, 1:] = free.cumsum(0).cumsum(1).cumsum(2)
    ranges = [np.array([(a, b) for a in range(n) for b in range(a + 1, n + 1)]) for n in free.shape]
    ri, rj, rk = ranges
    i0, i1 = ri[:, 0][:, None, None], ri[:, 1][:, None, None]
    j0, j1 = rj[:, 0][None, :, None], rj[:, 1][None, :, None]
    k0, k1 = rk[:, 0][None, None, :], rk[:, 1][None, None, :]
    count = (p[i1, j1, k1] - p[i0, j1, k1] - p[i1, j0, k1] - p[i1, j1, k0] + p[i0, j0, k1] + p[i0, j1, k0]
             + p[i1, j0, k0] - p[i0, j0, k0])
    cells = (i1 - i0) * (j1 - j0) * (k1 - k0)
    cw = [np.concatenate([[0.0], np.cumsum(w)]) for w in widths]
    vol = (cw[0][i1] - cw[0][i0]) * (cw[1][j1] - cw[1][j0]) * (cw[2][k1] - cw[2][k0])
    vol = np.where(count == cells, vol, -1.0)
    best = np.unravel_index(int(np.argmax(vol)), vol.shape)
    if vol[best] <= 0:
        return None
    return tuple(tuple(int(x) for x in r[b]) for r, b in zip(ranges, best))


SLIVER = 0.25   # a box thinner than this share of the box it touches most is part of that box


def _merge_slivers(label: np.ndarray, n: int, widths) -> np.ndarray:
    """Merge each box much thinner than the neighbour it shares most face area with into it (the
    slivers where two joined boards overlap by a little); labels renumbered in order."""
    cw = [np.concatenate([[0.0], np.cumsum(w)]) for w in widths]
    def size(b):
        idx = np.nonzero(label == b)
        return np.array([cw[k][idx[k].max() + 1] - cw[k][idx[k].min()] for k in range(3)])
    changed = True
    while changed and n > 1:
        changed = False
        sizes = {b: size(b) for b in range(n) if (label == b).any()}
        for b in sorted(sizes, key=lambda q: sizes[q].min()):
            contact = {}
            for k in range(3):
                a = np.moveaxis(label, k, 0)     # neighbours across the cell faces normal to axis k
                lo, hi = a[:-1], a[1:]
                other = [widths[j] for j in range(3) if j != k]
                areas = other[0][:, None] * other[1][None, :]
                for x, y in ((lo, hi), (hi, lo)):
                    m = (x == b) & (y >= 0) & (y != b)
                    for nb in np.unique(y[m]):
                        contact[int(nb)] = contact.get(int(nb), 0.0) + float(
                            (np.broadcast_to(areas, m.shape[1:])[None] * (m & (y == nb))).sum())
            if not contact:
                continue
            host = max(contact, key=contact.get)
            if sizes[b].min() < SLIVER * sizes[host].min():
                label[label == b] = host
                changed = True
                break
    _, out = np.unique(label, return_inverse=True)
    out = out.reshape(label.shape) - (1 if (label < 0).any() else 0)
    return np.where(label < 0, -1, out)


def box_decomposition(tri, normal, area, centroid, axes):
    """Split a closed piece whose faces lie on axis planes of the frame `axes` into boxes (largest
    first, on the grid of its face planes); returns each face's box index, or None when the piece is
    not made of a few boxes (curved or slanted faces, too many planes, not closed)."""
    along = np.abs(normal @ axes.T)                         # (F, 3)
    axis_of = np.argmax(along, axis=1)
    aligned = along.max(axis=1) >= ORTHO_COS
    if area[~aligned].sum() > ORTHO_SLACK * area.sum():
        return None
    local_c = centroid @ axes.T
    extent = np.ptp(tri.reshape(-1, 3) @ axes.T, axis=0)
    tol = 1e-3 * extent.max()
    cuts = []
    for k in range(3):
        sel = aligned & (axis_of == k)
        c = _cuts(local_c[sel, k], tol) if sel.any() else np.zeros(0)
        if len(c) < 2 or len(c) > MAX_CUTS:
            return None
        cuts.append(c)
    mids = np.meshgrid(*[(c[1:] + c[:-1]) / 2 for c in cuts], indexing="ij")
    cells = np.stack([m.reshape(-1) for m in mids], axis=1)
    inside = (_winding(cells @ axes, tri) > 0.5).reshape(mids[0].shape)
    if not inside.any():
        return None
    widths = tuple(np.diff(c) for c in cuts)
    label = np.full(inside.shape, -1)
    free = inside.copy()
    n = 0
    while free.any():
        box = _largest_box(free, widths)
        if box is None:
            break
        (i0, i1), (j0, j1), (k0, k1) = box
        label[i0:i1, j0:j1, k0:k1] = n
        free[i0:i1, j0:j1, k0:k1] = False
        n += 1
    label = _merge_slivers(label, n, widths)
    n = int(label.max()) + 1
    if n < 2:
        return None
    # each face belongs to the box just inside it: a quarter of the thinnest cell behind its centre
    delta = 0.25 * min(float(w.min()) for w in widths)
    probe = local_c - (normal @ axes.T) * delta
    idx = [np.clip(np.searchsorted(cuts[k], probe[:, k]) - 1, 0, len(cuts[k]) - 2) for k in range(3)]
    face_box = label[idx[0], idx[1], idx[2]]
    if (face_box < 0).any():
        return None
    return face_box


def _piece(faces_idx, part, tri, normal, area, centroid, *, kind=None, joined=False, points=None) -> Board:
    """A Board of the faces `faces_idx` (their triangles, normals, areas, centroids; `points`: their
    vertices once each, else the triangles' corners), its kind found here unless given."""
    points = tri.reshape(-1, 3) if points is None else points
    centre, axes, size = oriented_box(points, normal, area, centroid)
    box = boxiness(normal, area, centroid, centre, axes, size)
    if kind is None:
        long = size[0] >= BOARD_ELONGATION * max(size[1], 1e-300)
        kind = "board" if box >= BOARD_BOXINESS or long else "carving"
    return Board(np.asarray(faces_idx, np.int64), int(part), kind, centre, axes, size, box, joined)


def _rims(welded: np.ndarray, label: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face corner-edge (face-major): is it a rim of its face's piece (not exactly two faces of
    that piece on it), and is it shared with faces of other pieces."""
    a = welded.reshape(-1)
    b = welded[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b) * (int(welded.max()) + 1) + np.maximum(a, b)
    fs = np.repeat(label, 3)
    _, e = np.unique(key, return_inverse=True)
    _, within = np.unique(e * (int(label.max()) + 1) + fs, return_inverse=True)
    n_within = np.bincount(within)[within]                   # faces of the same piece on this edge
    n_all = np.bincount(e)[e]                                # faces of any piece on this edge
    return n_within != 2, n_all > n_within


def _flat(tri, normal, extent) -> bool:
    n0 = normal[0]
    off = (tri.reshape(-1, 3) - tri[0, 0]) @ n0
    return bool(np.all(np.abs(off) <= 1e-6 * extent) and np.all(np.abs(normal @ n0) > 0.999))


def _touching_boards(welded, tri, normal, centroid) -> np.ndarray | None:
    """The closed boards of one shell that touch along edges or faces (planks side by side, welded by
    position): its pieces joined across manifold edges only, each flat piece that lies on another's
    face (the face two touching boards share) given to the piece behind it. Returns each face's
    board, or None when that does not give closed boards (a double-sided or torn surface)."""
    label = manifold_components(welded)
    n = int(label.max()) + 1
    if n == 1:
        return None
    rim, shared = _rims(welded, label)
    fs = np.repeat(label, 3)
    has_rim = np.bincount(fs[rim], minlength=n) > 0
    all_shared = np.ones(n, bool)
    np.logical_and.at(all_shared, fs[rim], shared[rim])
    maybe = has_rim & all_shared                           # open, every rim edge another piece's
    # boards of at least 4 faces and their shared faces of 2 or more: smaller pieces are a torn surface
    if not maybe.any() or 3 * n > len(welded):
        return None
    groups = _groups(label)
    extent = np.ptp(tri.reshape(-1, 3), axis=0).max()
    glued = [g for g in np.flatnonzero(maybe) if _flat(tri[groups[g]], normal[groups[g]], extent)]
    hosts = [h for h in range(n) if h not in set(glued)]
    if not glued or not hosts:
        return None
    probe = centroid - normal * (1e-3 * extent)
    boxes = [(h, oriented_box(tri[groups[h]].reshape(-1, 3), normal[groups[h]], np.ones(len(groups[h])),
                              centroid[groups[h]])) for h in hosts]
    out = label.copy()
    for g in glued:
        sel = groups[g]
        inside = [np.all(np.abs((probe[sel] - c) @ axes.T) <= size / 2 + 2e-4 * extent, axis=1).mean()
                  for _, (c, axes, size) in boxes]
        best = int(np.argmax(inside))
        if inside[best] < 0.5:
            return None
        out[sel] = boxes[best][0]
    if _rims(welded, out)[0].any():
        return None
    return np.unique(out, return_inverse=True)[1].reshape(-1)


DEBRIS = 0.02   # an open piece with less of the asset's area than this joins the carving, if there is one


def _groups(label: np.ndarray) -> list[np.ndarray]:
    """The face indices of each label, in the order of their first face."""
    order = np.argsort(label, kind="stable")
    return sorted(np.split(order, np.flatnonzero(np.diff(label[order])) + 1), key=lambda g: int(g[0]))


def _used(faces: np.ndarray, n: int) -> np.ndarray:
    """The vertices `faces` use, ascending (np.unique's answer, by counting instead of sorting)."""
    return np.flatnonzero(np.bincount(faces.reshape(-1), minlength=n))


def split(vertices: np.ndarray, faces: np.ndarray, face_part: np.ndarray | None = None,
          topology: np.ndarray | None = None) -> list[Board]:
    """The boards of a mesh, in the order of their first face.

    Each part's edge-connected shells (positions welded); a shell of closed boards touching one
    another split into them; a piece neither box-like nor long split into its boxes where it is made
    of a few (`box_decomposition`); every other piece a carving, and all carvings (with the small
    open debris beside them) one piece, kind "carving", its box the carvings' together."""
    faces = np.asarray(faces, np.int64)
    if len(faces) == 0:
        return []
    face_part = np.zeros(len(faces), np.int64) if face_part is None else np.asarray(face_part, np.int64)
    welded = welded_faces(vertices, faces, topology)
    _, edge, uses = np.unique(edge_keys(halfedges(welded, by_face=True), undirected=True), return_inverse=True,
                              return_counts=True)
    comp = edge_components(welded, edge)
    if face_part.max() > 0:
        _, shell = np.unique(comp * (int(face_part.max()) + 1) + face_part, return_inverse=True)
    else:
        shell = comp      # one part: the shells are the components, already numbered 0.. in first-face order
    # boards touch where an edge has more than two faces: only shells with such an edge are looked into
    crowded = np.zeros(int(shell.max()) + 1, bool)
    crowded[np.repeat(shell.reshape(-1), 3)[uses[edge.reshape(-1)] > 2]] = True
    tri, normal, area, centroid = _face_geometry(vertices, faces)
    total = max(float(area.sum()), 1e-300)
    vertices = np.asarray(vertices, np.float64)

    def piece(h, kind=None, joined=False) -> Board:
        return _piece(h, int(face_part[h[0]]), tri[h], normal[h], area[h], centroid[h], kind=kind, joined=joined,
                      points=vertices[_used(faces[h], len(vertices))])

    pieces, carved = [], []
    for g in _groups(shell.reshape(-1)):
        touching = _touching_boards(welded[g], tri[g], normal[g], centroid[g]) if crowded[shell[g[0]]] else None
        for h in ([g] if touching is None else [g[t] for t in _groups(touching)]):
            p = piece(h)
            if p.kind == "board":
                pieces.append(p)
                continue
            boxes = box_decomposition(tri[h], normal[h], area[h], centroid[h], p.axes)
            if boxes is None:
                carved.append((h, p))
                continue
            pieces += [piece(h[boxes == b], "board", True) for b in range(int(boxes.max()) + 1) if (boxes == b).any()]
    if len(carved) == 1 and not pieces:   # one carving and nothing else: the piece as it is
        return [carved[0][1]]
    if carved:
        debris = [b for b in pieces if area[b.faces].sum() < DEBRIS * total
                  and _rims(welded[b.faces], np.zeros(len(b.faces), np.int64))[0].any()]
        pieces = [b for b in pieces if not any(b is d for d in debris)]
        pieces.append(piece(np.sort(np.concatenate([h for h, _ in carved] + [d.faces for d in debris])), "carving"))
    return sorted(pieces, key=lambda b: int(b.faces[0]))


def grouped(mesh: MeshData, boards: list[Board]) -> MeshData:
    """`mesh` with each face's board in `face_group` and every vertex two boards share given to each
    of them (their own copies, first use first), so nothing welds boards together again."""
    face_group = np.empty(len(mesh.faces), np.int64)
    for i, b in enumerate(boards):
        face_group[b.faces] = i
    key = mesh.faces.reshape(-1).astype(np.int64) * np.int64(len(boards)) + np.repeat(face_group, 3)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")           # new vertices in the order of their first use
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    src = mesh.faces.reshape(-1)[first[order]]
    return mesh.with_vertices(src, rank[inverse.reshape(-1)].reshape(-1, 3), topology=None, face_group=face_group)
