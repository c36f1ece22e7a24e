"""Checks of a mesh file before (and just after) the loader reads it, for files the loader would read
wrongly or fail on deep inside: one true line naming the fault and the fix instead.

OBJ: vertex lines that are not three decimal numbers (`v 0 0`, hex floats), indices from 0 (a zero-based
writer: trimesh reads index 0 as the last vertex), a last line cut off mid-record (noted). glTF: node
transforms that are not finite, node cycles and nodes with two parents, POSITION / NORMAL / TEXCOORD
accessors of the wrong type. Loaded: coordinates too large to square (a box scaled by 1e307).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from bake.errors import WoodbakeError
from bake.mesh.objscan import scan_file

_NUM = rb"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[nN][aA][nN]|[iI][nN][fF](?:inity)?)"   # nan, inf: load's own line
# a `v` line that is not: v x y z [w | r g b [a]] with decimal numbers (an optional trailing comment)
_BAD_V = re.compile(rb"^v[ \t]+(?=[^ \t])(?!" + _NUM + rb"[ \t]+" + _NUM + rb"[ \t]+" + _NUM
                    + rb"(?:[ \t]+" + _NUM + rb"){0,4}[ \t]*(?:#[^\n]*)?\r?$)[^\n]*", re.M)
_ZERO_F = re.compile(rb"^f(?=[ \t])[^\n]*?[ \t]0(?=[/ \t\r\n]|$)", re.M)
_RECORD = re.compile(rb"^(?:v|vt|vn|f)[ \t]")
NOTE_MARK = "it may be truncated"   # in the note's text: bake.app.progress shows such notes
MAX_COORD = 1e12   # |coordinate| beyond this overflows squared lengths and areas, in any unit a mesh uses


def _line_no(data: bytes, pos: int) -> int:
    return data.count(b"\n", 0, pos) + 1


def _shown(raw: bytes) -> str:
    text = raw.decode("utf-8", "replace").strip()
    return repr(text[:60]) if len(text) <= 60 else repr(text[:57] + "...")


def check_obj(path: Path, data: bytes, scanned=None) -> list[str]:
    """Refuse an OBJ the loader would misread; the notes of what looks suspicious but bakes. `scanned`: the
    data's bake.mesh.objscan.scan_obj, whose plain file has only vertices of three decimal numbers (so
    only its faces' indices are looked at here)."""
    plain = isinstance(scanned, tuple)
    bad = None if plain else _BAD_V.search(data)
    if bad:
        raise WoodbakeError(f"mesh {path}: line {_line_no(data, bad.start())} {_shown(bad.group(0))} is not a vertex "
                            "of three decimal numbers: the file is damaged or not a standard OBJ: re-export it")
    zero = None if plain and (not len(scanned[2]) or scanned[2].min() >= 1) else _ZERO_F.search(data)
    if zero:
        raise WoodbakeError(f"mesh {path}: line {_line_no(data, zero.start())} {_shown(zero.group(0))} uses index 0, "
                            "but OBJ indices start at 1 (it was written zero-based): re-export it with a standard "
                            "OBJ writer")
    notes = []
    tail = data.rstrip(b" \t")
    if tail and not tail.endswith(b"\n"):
        last = tail[tail.rfind(b"\n") + 1:]
        if _RECORD.match(last):
            notes.append(f"mesh {path.name} ends in the middle of a line ({_shown(last)}): it may be truncated "
                         "(the last record was read as it stands): re-export it if faces are missing")
    return notes


def _finite_list(value, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)


_TRS = {"matrix": 16, "translation": 3, "rotation": 4, "scale": 3}
_ATTR_TYPES = {"POSITION": ("VEC3",), "NORMAL": ("VEC3",), "TEXCOORD_0": ("VEC2",), "TEXCOORD_1": ("VEC2",)}


def check_gltf(path: Path, doc: dict) -> None:
    """Refuse a glTF whose node tree or accessors no loader can place: one line naming the node or accessor."""
    if not isinstance(doc, dict):
        raise WoodbakeError(f"mesh {path}: its glTF JSON is not an object: the file is corrupt: re-export it")
    nodes = doc.get("nodes", [])
    nodes = nodes if isinstance(nodes, list) else []
    parent: dict[int, int] = {}
    for i, node in enumerate(nodes):
        if not isinstance(node, dict):
            raise WoodbakeError(f"mesh {path}: node {i} is not a JSON object: the file is corrupt: re-export it")
        for key, n in _TRS.items():
            if key in node and not _finite_list(node[key], n):
                raise WoodbakeError(f"mesh {path}: node {i} has a {key} that is not {n} finite numbers "
                                    f"({str(node[key])[:60]}): fix the node's transform and re-export it")
        children = node.get("children", [])
        for c in children if isinstance(children, list) else [children]:
            if not isinstance(c, int) or isinstance(c, bool) or not 0 <= c < len(nodes):
                raise WoodbakeError(f"mesh {path}: node {i} names a child {c!r} that is not a node: re-export it")
            if c in parent or c == i:
                raise WoodbakeError(f"mesh {path}: node {c} has two parents or is its own child (a node tree must be "
                                    "a tree): fix the scene and re-export it")
            parent[c] = i
    for start in parent:   # every node reached upwards must end at a root: else a cycle
        seen, n = set(), start
        while n in parent:
            if n in seen:
                raise WoodbakeError(f"mesh {path}: its nodes form a cycle (node {n} is its own ancestor): fix the "
                                    "scene and re-export it")
            seen.add(n)
            n = parent[n]
    accessors = doc.get("accessors", [])
    accessors = accessors if isinstance(accessors, list) else []
    meshes = doc.get("meshes", [])
    for mi, mesh in enumerate(meshes if isinstance(meshes, list) else []):
        prims = mesh.get("primitives", []) if isinstance(mesh, dict) else []
        for pi, prim in enumerate(prims if isinstance(prims, list) else []):
            attrs = prim.get("attributes", {}) if isinstance(prim, dict) else {}
            for name, types in _ATTR_TYPES.items():
                a = attrs.get(name) if isinstance(attrs, dict) else None
                if a is None:
                    continue
                acc = accessors[a] if isinstance(a, int) and 0 <= a < len(accessors) else None
                if not isinstance(acc, dict) or acc.get("type") not in types:
                    got = acc.get("type") if isinstance(acc, dict) else "no accessor"
                    raise WoodbakeError(f"mesh {path}: mesh {mi} primitive {pi} has a {name} of type {got}, not "
                                        f"{types[0]}: the file is corrupt: re-export it")


MAX_PARTS = 4096               # node placements of meshes (instances) a bake gives each its own wood
MAX_INSTANCED_FACES = 4_000_000   # faces after instancing: at ~500 B a face, 2 GB of bake
BYTES_PER_FACE = 500


def _instances(doc: dict, shared: bool = False) -> tuple[int, int, int]:
    """(placements of meshes, parts = placements x primitives, faces after instancing) of a glTF's scene,
    from its JSON alone (node tree and accessor counts), before any geometry is read. `shared`
    (`--instances shared`): parts and faces of each mesh once, however many nodes place it."""
    nodes = doc.get("nodes") if isinstance(doc.get("nodes"), list) else []
    meshes = doc.get("meshes") if isinstance(doc.get("meshes"), list) else []
    accessors = doc.get("accessors") if isinstance(doc.get("accessors"), list) else []

    def faces_of(mi) -> tuple[int, int]:
        mesh = meshes[mi] if isinstance(mi, int) and 0 <= mi < len(meshes) and isinstance(meshes[mi], dict) else {}
        prims = mesh.get("primitives") if isinstance(mesh.get("primitives"), list) else []
        total = 0
        for prim in prims:
            if not isinstance(prim, dict) or prim.get("mode", 4) != 4:
                continue
            ref = prim.get("indices", (prim.get("attributes") or {}).get("POSITION"))
            acc = accessors[ref] if isinstance(ref, int) and 0 <= ref < len(accessors) else {}
            count = acc.get("count", 0) if isinstance(acc, dict) else 0
            total += count // 3 if isinstance(count, int) else 0
        return len(prims), total

    scenes = doc.get("scenes") if isinstance(doc.get("scenes"), list) else []
    roots = []
    for sc in scenes:
        roots += [n for n in (sc.get("nodes", []) if isinstance(sc, dict) else []) if isinstance(n, int)]
    if not scenes:
        children = {c for n in nodes if isinstance(n, dict) for c in n.get("children", []) if isinstance(c, int)}
        roots = [i for i in range(len(nodes)) if i not in children]
    placements = parts = faces = 0
    stack = list(roots)
    seen = set()
    while stack:   # a tree (check_gltf refused cycles and second parents): each node once per root path
        i = stack.pop()
        node = nodes[i] if 0 <= i < len(nodes) and isinstance(nodes[i], dict) else {}
        if "mesh" in node:
            placements += 1
            if not (shared and repr(node["mesh"]) in seen):
                seen.add(repr(node["mesh"]))
                n_prims, n_faces = faces_of(node["mesh"])
                parts += n_prims
                faces += n_faces
        stack += [c for c in node.get("children", []) if isinstance(c, int)]
    return placements, parts, faces


def check_instances(path: Path, doc: dict, shared: bool = False) -> None:
    """Refuse, before any geometry is read, a glTF whose instances would make more parts or faces than a
    bake can give each its own wood within the memory and time budgets: one line with the figures.
    `shared` (`--instances shared`): each mesh counts once."""
    placements, parts, faces = _instances(doc, shared)
    need = faces * BYTES_PER_FACE
    if parts > MAX_PARTS or faces > MAX_INSTANCED_FACES:
        why = (f"more than the {MAX_PARTS} parts a bake gives each its own wood" if parts > MAX_PARTS else
               f"about {need / 2**30:.1f} GiB to bake, more than the {MAX_INSTANCED_FACES // 1_000_000}M faces "
               "a bake takes")
        raise WoodbakeError(f"mesh {path} places {placements} mesh instances ({parts} parts, {faces} faces in "
                            f"all): {why}: " + ("join meshes in your 3D tool" if shared else
                                               "bake them with --instances shared (one wood for all), or join "
                                               "the instances into fewer meshes in your 3D tool"))


def check_file(path: str | Path, shared_instances: bool = False) -> list[str]:
    """Check the file at `path` before loading (OBJ, glTF, GLB); the notes it makes.
    `shared_instances`: a glTF's instances are baked once (`--instances shared`)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return check_obj(path, *scan_file(path))
    if suffix in (".gltf", ".glb"):
        from bake.mesh.gltf import read_doc   # lazy: only glTF inputs need the glTF reader
        try:
            doc, _ = read_doc(path)
        except Exception:   # noqa: BLE001 - not parseable: the loader's own line says so
            return []
        check_gltf(path, doc)
        check_instances(path, doc, shared_instances)
    return []


def check_loaded(mesh) -> None:
    """Refuse a loaded mesh whose world coordinates (node transforms applied) overflow the bake's arithmetic."""
    v = mesh.vertices
    if not len(v):
        return
    big = float(np.max(np.abs(v))) if np.all(np.isfinite(v)) else math.inf
    if not big <= MAX_COORD:
        raise WoodbakeError(f"mesh {mesh.name}: its coordinates reach {big:.3g} (node transforms applied), beyond what "
                            f"can be baked (|x| <= {MAX_COORD:.0e}): fix its scale and re-export it")
