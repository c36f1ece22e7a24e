"""glTF input: the file's JSON and binary chunk, and a trimesh load that keeps the node tree.

trimesh turns each glTF primitive into a geometry of its own and renames nodes, so the loader
hands trimesh a renamed copy of the file's JSON in which every node is `wbn:<i>` and every
primitive hangs under a node `wbp:<node>:<primitive>` of its own; `GltfInfo` maps each part back
to (node, mesh, primitive) for the writer (`bake.export.gltf`).
"""

from __future__ import annotations

import copy
import io
import json
import re
import struct
from dataclasses import dataclass
from pathlib import Path

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
_PART = re.compile(r"^wbp:(\d+):(\d+)$")


@dataclass
class GltfInfo:
    """The input file's JSON (nodes, meshes, scenes, cameras) as read, for the writer; `shared`: each
    mesh was read once, at its first node (`--instances shared`), and every node placing it shares it."""

    doc: dict
    shared: bool = False

    def node_label(self, i: int) -> str:
        node = self.doc["nodes"][i]
        if node.get("name"):
            return str(node["name"])
        mesh = self.doc.get("meshes", [])[node["mesh"]] if "mesh" in node else {}
        return str(mesh.get("name") or f"node{i}")

    def part_key(self, frame: str) -> tuple[int, int] | None:
        """(node index, primitive index) of a loaded geometry frame, or None."""
        m = _PART.match(frame)
        return (int(m.group(1)), int(m.group(2))) if m else None

    def primitive_count(self, node: int) -> int:
        n = self.doc["nodes"][node]
        return len(self.doc["meshes"][n["mesh"]].get("primitives", [])) if "mesh" in n else 0


def _next_chunk(data: bytes, end: int, pad: int) -> int:
    """Where the next GLB chunk starts: after the padding the spec asks for, or right at `end` when a
    writer left a chunk's length unpadded (trimesh's own GLBs of some versions; trimesh reads them)."""
    if pad and end + 8 <= len(data) and struct.unpack_from("<I", data, end + 4)[0] in (CHUNK_JSON, CHUNK_BIN):
        return end
    return end + pad


def read_doc(path: Path) -> tuple[dict, bytes | None]:
    """The JSON of a .gltf or .glb and, for a GLB, its BIN chunk."""
    data = Path(path).read_bytes()
    if path.suffix.lower() == ".glb" or data[:4] == b"glTF":
        magic, _version, _length = struct.unpack_from("<III", data, 0)
        if magic != GLB_MAGIC:
            raise ValueError("not a GLB file (bad magic)")
        off, doc, binary = 12, None, None
        while off + 8 <= len(data):
            n, kind = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + n]
            if kind == CHUNK_JSON and doc is None:
                doc = json.loads(chunk.decode("utf-8"))
            elif kind == CHUNK_BIN and binary is None:
                binary = chunk
            off = _next_chunk(data, off + 8 + n, -n % 4)
        if doc is None:
            raise ValueError("GLB without a JSON chunk")
        return doc, binary
    return json.loads(data.decode("utf-8-sig")), None


def _first_placements(doc: dict) -> set[int]:
    """The nodes a scene reaches that place a mesh no lower-numbered reached node places, and their ancestors."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes") or []
    roots = [n for sc in scenes for n in sc.get("nodes", [])] if scenes else \
        [i for i in range(len(nodes)) if not any(i in n.get("children", []) for n in nodes)]
    parent, reached, stack = {}, set(), list(roots)
    while stack:   # a tree: check_gltf refused cycles and second parents
        i = stack.pop()
        if i in reached or not 0 <= i < len(nodes):
            continue
        reached.add(i)
        for c in nodes[i].get("children", []):
            parent.setdefault(c, i)
            stack.append(c)
    first: dict = {}
    for i in sorted(reached):
        if "mesh" in nodes[i]:
            first.setdefault(repr(nodes[i]["mesh"]), i)
    keep = set()
    for i in first.values():
        while i is not None and i not in keep:
            keep.add(i)
            i = parent.get(i)
    return keep


def renamed_doc(doc: dict, shared: bool = False) -> dict:
    """The document trimesh loads: nodes renamed `wbn:<i>`, each primitive under its own child node.
    `shared`: only the first placement of each mesh and the nodes above it (`--instances shared`: a
    building's 20,000 plank nodes cost trimesh about 11 s to read, their one plank nothing)."""
    out = copy.deepcopy(doc)
    if shared and out.get("nodes"):
        keep = _first_placements(out)
        index = {old: new for new, old in enumerate(sorted(keep))}
        nodes = []
        for old in sorted(keep):
            node = out["nodes"][old]
            node["name"] = f"wbn:{old}"
            if "children" in node:
                node["children"] = [index[c] for c in node["children"] if c in index]
            nodes.append(node)
        for sc in out.get("scenes") or []:
            sc["nodes"] = [index[n] for n in sc.get("nodes", []) if n in index]
        out["nodes"] = nodes
        return _primitives_apart(out, doc.get("meshes", []))
    for i, node in enumerate(out.get("nodes", [])):
        node["name"] = f"wbn:{i}"
    return _primitives_apart(out, doc.get("meshes", []))


def _primitives_apart(out: dict, meshes: list) -> dict:
    """Each primitive of a node's mesh under a child node of its own, `wbp:<node>:<primitive>` (the
    node's number from its `wbn:` name)."""
    nodes = out.get("nodes", [])
    new_meshes = []
    extra = []
    for node in nodes:
        i = int(node["name"][4:])
        node.pop("skin", None)
        if "mesh" in node:
            mi = node.pop("mesh")
            src = meshes[mi] if isinstance(mi, int) and 0 <= mi < len(meshes) else {"primitives": []}
            for pi, prim in enumerate(src.get("primitives", [])):
                mesh = {"name": f"wbm:{mi}:{pi}", "primitives": [prim]}
                if isinstance(src.get("extras"), dict):
                    mesh["extras"] = src["extras"]
                new_meshes.append(mesh)
                extra.append({"name": f"wbp:{i}:{pi}", "mesh": len(new_meshes) - 1})
                node.setdefault("children", []).append(len(nodes) + len(extra) - 1)
    out["nodes"] = nodes + extra
    out["meshes"] = new_meshes
    out.pop("skins", None)
    out.pop("animations", None)
    return out


def load_trimesh(path: Path, allow_anywhere: bool = False, shared: bool = False):
    """trimesh's scene of a glTF/GLB with the renamed structure, and the original document (its uris
    resolved inside the file's folder only, unless `allow_anywhere`: bake.mesh.refs). `shared`: each
    mesh at its first placement only (`renamed_doc`)."""
    import trimesh  # lazy: trimesh's imports cost ~0.6 s, and writing a GLB (bake.export.gltf) needs none

    doc, binary = read_doc(path)
    work = renamed_doc(doc, shared)
    text = json.dumps(work).encode("utf-8")
    if binary is not None or path.suffix.lower() == ".glb":
        text += b" " * (-len(text) % 4)
        chunks = struct.pack("<II", len(text), CHUNK_JSON) + text
        if binary is not None:
            pad = binary + b"\0" * (-len(binary) % 4)
            chunks += struct.pack("<II", len(pad), CHUNK_BIN) + pad
        blob = struct.pack("<III", GLB_MAGIC, 2, 12 + len(chunks)) + chunks
        loaded = trimesh.load(io.BytesIO(blob), file_type="glb", process=False, maintain_order=True)
    else:
        resolver = trimesh.resolvers.FilePathResolver(str(path), allow_anywhere=allow_anywhere)
        loaded = trimesh.load(io.BytesIO(text), file_type="gltf", resolver=resolver, process=False,
                              maintain_order=True)
    return loaded, GltfInfo(doc, shared)


# ----------------------------------------------------------------------------- writing
