"""Mesh loading and checking: any file trimesh reads becomes one world-space triangle mesh.

Scenes (glTF, multi-object OBJ) are flattened with their node transforms applied; each
face remembers the part it came from so exports can keep parts apart.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import random
import sys
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from bake.errors import WoodbakeError
from bake.mesh.dedupe import duplicate_faces
from bake.mesh.gltf import load_trimesh
from bake.mesh.normals import vertex_normals
from bake.mesh.objfast import absolute_indices, read_obj
from bake.mesh.objscan import forget

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")   # what woodbake reads, the one list
GLTF_SUFFIXES = (".glb", ".gltf")


@dataclass
class Part:
    """One geometry instance of the asset: its name and its run of faces in the flat mesh."""

    name: str
    face_start: int
    face_stop: int
    node: str | None = None                         # scene node the part hangs under (glTF / scenes)
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))  # node -> world
    gltf: tuple[int, int] | None = None             # (node index, primitive index) of a glTF input


@dataclass
class MeshData:
    """A triangle mesh in world space, with per-vertex normals and optional UVs (V up)."""

    vertices: np.ndarray            # (V, 3) float64
    faces: np.ndarray               # (F, 3) int64
    normals: np.ndarray             # (V, 3) float32, unit
    uv: np.ndarray | None = None    # (V, 2) float64, OBJ-style: v up
    name: str = "mesh"
    parts: list[Part] = field(default_factory=list)
    topology: np.ndarray | None = None  # (V,) welded vertex id for the unwrapper (set by repair)
    scene: "SceneGraph | None" = None   # node hierarchy of a scene input, for export
    gltf: "object | None" = None        # bake.mesh.gltf.GltfInfo of a glTF/GLB input: its nodes and meshes, for export
    parts_without_uv: tuple[str, ...] = ()  # names of the loaded parts that had no UVs (when uv is None)
    face_group: np.ndarray | None = None  # (F,) board of each face (bake.mesh.boards): welded within a board only
    duplicate_faces: int = 0        # exact duplicate faces dropped on load (bake.mesh.dedupe), for repair's count
    computed_normals: np.ndarray | None = None  # (V,) bool: normals the file did not give (bake.mesh.normals
                                                # replaces them); None: every normal is the file's

    def with_faces(self, keep: np.ndarray) -> "MeshData":
        """This mesh with only the faces `keep` (bool mask); parts and boards follow."""
        starts = np.cumsum(np.concatenate([[0], keep]))
        parts = [Part(p.name, int(starts[p.face_start]), int(starts[p.face_stop]), p.node, p.transform, p.gltf)
                 for p in self.parts]
        return replace(self, faces=self.faces[keep], parts=[p for p in parts if p.face_stop > p.face_start],
                       face_group=self.face_group[keep] if self.face_group is not None else None)

    def with_vertices(self, src: np.ndarray, faces: np.ndarray, **changes) -> "MeshData":
        """This mesh over new vertices, vertex i a copy of old vertex `src[i]` (its position, normal, UV,
        weld), with `faces` indexing them; `changes` replace other fields."""
        def take(a):
            return a[src] if a is not None else None
        return replace(self, **{"vertices": self.vertices[src], "faces": faces, "normals": self.normals[src],
                                "uv": take(self.uv), "topology": take(self.topology),
                                "computed_normals": take(self.computed_normals), **changes})

    @property
    def bounds(self) -> np.ndarray:
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])


@dataclass
class SceneGraph:
    """A scene's node tree: edges (parent, child, local 4x4) in file order, and the root frame."""

    base_frame: str
    edges: list[tuple[str, str, np.ndarray]]


def _uv_of(geom) -> np.ndarray | None:
    uv = getattr(geom.visual, "uv", None)
    if uv is None or len(uv) != len(geom.vertices):
        return None
    return np.asarray(uv, dtype=np.float64)


def _normals_of(geom) -> tuple[np.ndarray, bool]:
    """(unit vertex normals, whether the file gave them): the file's when present and sane, else smooth
    ones from the faces (bake.mesh.normals.vertex_normals; the pipeline creases them after the repair)."""
    cached = geom._cache.cache.get("vertex_normals") if hasattr(geom, "_cache") else None
    if getattr(geom, "plain_obj", False):
        cached = geom.file_normals
    given = cached is not None and len(cached) == len(geom.vertices) and bool(np.all(np.isfinite(cached)))
    if given:
        n = np.asarray(cached, dtype=np.float64)
    else:
        n = vertex_normals(np.asarray(geom.vertices, np.float64), np.asarray(geom.faces, np.int64))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-12, n / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])
    return n.astype(np.float32), given


@contextlib.contextmanager
def deterministic_names(key: str):
    """Seed Python's `random` from `key` while trimesh runs, restoring it afterwards.

    trimesh names unnamed scene nodes (e.g. Duck.glb's camera) with random bits on load and
    export; seeding from the asset's name makes those names, and so the output bytes, repeatable.
    """
    state = random.getstate()
    random.seed(hashlib.sha256(f"woodbake-names\0{key}".encode()).digest())
    try:
        yield
    finally:
        random.setstate(state)


def load(path: str | os.PathLike, allow_outside_refs: bool = False, instances: str = "unique") -> MeshData:
    """Read a mesh file (OBJ, PLY, STL, OFF, GLB/glTF) into one world-space `MeshData`, exact duplicate
    faces dropped (bake.mesh.dedupe); the files it refers to are read only inside its folder unless
    `allow_outside_refs` (bake.mesh.refs). `instances="shared"`: a glTF mesh placed by several nodes is
    read once, at its first node (the export points every node at the one baked mesh)."""
    try:
        return without_duplicates(_load(path, allow_outside_refs, instances == "shared"))
    finally:
        forget()                 # the checks' and the loader's shared scan of an OBJ (bake.mesh.objscan)


def without_duplicates(mesh: MeshData) -> MeshData:
    """`mesh` without its exact duplicate faces (counted in `duplicate_faces`)."""
    dup = duplicate_faces(mesh.faces, len(mesh.vertices))
    if not dup.any():
        return mesh
    out = mesh.with_faces(~dup)
    out.duplicate_faces = mesh.duplicate_faces + int(dup.sum())
    return out


def _load(path: str | os.PathLike, allow_outside_refs: bool = False, shared: bool = False) -> MeshData:
    path = Path(path)
    if not path.exists():
        raise WoodbakeError(f"mesh {path} not found: check the path")
    if path.is_dir():
        raise WoodbakeError(f"mesh {path} is a folder: pass a mesh file (OBJ, PLY, STL, OFF, GLB, glTF)")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise WoodbakeError(f"mesh {path} has an unsupported type {path.suffix or '(none)'}: "
                            "use OBJ, PLY, STL, OFF, GLB or glTF")
    if path.stat().st_size == 0:
        raise WoodbakeError(f"mesh {path} is empty (0 bytes): re-export it")
    if path.suffix.lower() == ".obj":
        fast = read_obj(path)   # a plain triangle OBJ without trimesh (bake.mesh.objfast), else None
        if fast is not None:
            out = from_trimesh(fast, name=path.stem)
            out.duplicate_faces = fast.dropped
            return out
    try:
        import trimesh  # lazy: ~0.6 s of imports (scipy.spatial, networkx) that a plain OBJ does not need
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if path.suffix.lower() in GLTF_SUFFIXES:
                loaded, info = load_trimesh(path, allow_anywhere=allow_outside_refs, shared=shared)
            elif path.suffix.lower() == ".obj" and (text := absolute_indices(path.read_bytes())) is not None:
                resolver = trimesh.resolvers.FilePathResolver(str(path), allow_anywhere=allow_outside_refs)
                loaded = trimesh.load(io.BytesIO(text), file_type="obj", process=False, resolver=resolver)
                info = None
            else:
                resolver = trimesh.resolvers.FilePathResolver(str(path), allow_anywhere=allow_outside_refs)
                # An OBJ keeps one vertex per distinct (v, vt, vn) corner: with maintain_order trimesh keeps one
                # per `v` line and gives it the median of its corners' UVs and normals (a hard-edged box's
                # normals 90 degrees off its faces, its UV seams lost)
                loaded, info = trimesh.load(str(path), process=False, resolver=resolver,
                                            maintain_order=path.suffix.lower() != ".obj"), None
    except Exception as exc:  # trimesh raises many kinds on corrupt files
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WoodbakeError(f"mesh {path} could not be read ({msg[:120]}): the file is corrupt or truncated: re-export it") from None
    if path.suffix.lower() == ".ply":
        _check_ply_counts(path, loaded)
    return from_trimesh(loaded, name=path.stem, gltf=info)


def _check_ply_counts(path: Path, loaded) -> None:
    """trimesh reads a truncated ASCII PLY silently: compare with the header's element counts."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if end < 0:
        raise WoodbakeError(f"mesh {path} has no PLY end_header line: the file is corrupt or truncated: re-export it")
    counts = {}
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        bits = line.split()
        if len(bits) == 3 and bits[0] == "element" and bits[2].isdigit():
            counts[bits[1]] = int(bits[2])
    geoms = loaded.geometry.values() if _kind(loaded) == "scene" else [loaded]
    nv = sum(len(getattr(g, "vertices", ())) for g in geoms)
    nf = sum(len(getattr(g, "faces", ()) if getattr(g, "faces", None) is not None else ()) for g in geoms)
    if nv < counts.get("vertex", 0) or nf < counts.get("face", 0):
        raise WoodbakeError(f"mesh {path} is truncated: its header promises {counts.get('vertex', 0)} vertices and "
                            f"{counts.get('face', 0)} faces, the file holds {nv} and {nf}: re-export it")


def _kind(obj) -> str | None:
    """"scene" for a trimesh Scene, "mesh" for a trimesh Trimesh or a bake.mesh.objfast.PlainMesh, else None
    (without importing trimesh when no trimesh object can be there)."""
    if getattr(obj, "plain_obj", False):
        return "mesh"
    trimesh = sys.modules.get("trimesh")
    if trimesh is None:
        return None
    if isinstance(obj, trimesh.Scene):
        return "scene"
    return "mesh" if isinstance(obj, trimesh.Trimesh) else None


def from_trimesh(loaded, name: str = "mesh", gltf=None) -> MeshData:
    """Flatten a trimesh Trimesh or Scene (node transforms applied) into `MeshData`.

    `gltf` (a `bake.mesh.gltf.GltfInfo`, with `loaded` read by `bake.mesh.gltf.load_trimesh`): each part
    learns its (node, primitive) and is named after the node (or its mesh), `.<k>` per primitive
    of a multi-primitive mesh (with `gltf.shared`, `loaded` holds each mesh's first placement only).
    """
    graph = None
    kind = _kind(loaded)
    if kind == "scene":
        items = []
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if _kind(geom) == "mesh":
                items.append((str(node), geom, np.asarray(transform, dtype=np.float64)))
        edges = []
        for parent, child, data in loaded.graph.to_edgelist():
            edges.append((str(parent), str(child), np.asarray(data.get("matrix", np.eye(4)), np.float64)))
        graph = SceneGraph(str(loaded.graph.base_frame), edges)
    elif kind == "mesh":
        items = [(name, loaded, np.eye(4))]
    else:
        items = []
    items = [(n, g, t) for n, g, t in items if len(g.faces) > 0]
    if gltf is not None:   # the file's order: node, then primitive
        items.sort(key=lambda it: gltf.part_key(it[0]) or (1 << 62, 0))
    if not items:
        raise WoodbakeError(f"mesh {name} has no triangles (a point cloud, lines or an empty file): "
                            "export it with faces")
    verts, faces, normals, uvs, parts, computed = [], [], [], [], [], []
    offset = nface = 0
    has_uv = all(_uv_of(g) is not None for _, g, _ in items)
    without_uv = []
    for node, geom, tf in items:
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise WoodbakeError(f"mesh {name} has faces that index past its {len(v)} vertices: the file is corrupt: re-export it")
        if not np.all(np.isfinite(v)):
            raise WoodbakeError(f"mesh {name} has NaN or infinite vertex positions: fix the export")
        if not np.all(np.isfinite(tf)) or abs(np.linalg.det(tf[:3, :3])) < 1e-300:
            raise WoodbakeError(f"mesh {name}: node {node} has a singular or non-finite transform: fix the export")
        vw = v @ tf[:3, :3].T + tf[:3, 3]
        nrm, given = _normals_of(geom)
        nrm = nrm.astype(np.float64) @ np.linalg.inv(tf[:3, :3])   # (M^-1)^T n, as rows
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        verts.append(vw)
        faces.append(f + offset)
        normals.append(nrm.astype(np.float32))
        computed.append(np.full(len(v), not given))
        if has_uv:
            uvs.append(_uv_of(geom))
        key = gltf.part_key(node) if gltf is not None else None
        label = node
        if key is not None:
            gnode, prim = key
            label = gltf.node_label(gnode) + (f".{prim}" if gltf.primitive_count(gnode) > 1 else "")
        parts.append(Part(label, nface, nface + len(f), label if graph is not None else None, tf, key))
        if _uv_of(geom) is None:
            without_uv.append(label)
        offset += len(v)
        nface += len(f)
    return MeshData(
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        normals=np.concatenate(normals),
        uv=np.concatenate(uvs) if has_uv else None,
        name=name,
        parts=parts,
        scene=graph,
        gltf=gltf,
        parts_without_uv=tuple(without_uv),
        computed_normals=np.concatenate(computed) if any(c.any() for c in computed) else None,
    )


def check(mesh: MeshData) -> MeshData:
    """Drop faces that cannot be baked (repeated corners, zero area); refuse a mesh with none left."""
    v, f = mesh.vertices, mesh.faces
    e1 = v[f[:, 1]] - v[f[:, 0]]
    e2 = v[f[:, 2]] - v[f[:, 0]]
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    scale = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]) & (area2 > (scale * 1e-9) ** 2)
    if not keep.any():
        raise WoodbakeError(f"mesh {mesh.name} has only degenerate (zero-area) faces: nothing to bake: export it with faces of non-zero area")
    if keep.all():
        return mesh
    return mesh.with_faces(keep)
