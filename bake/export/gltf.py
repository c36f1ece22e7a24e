"""glTF output: write the baked asset back into the input's node tree (`bake.mesh.gltf.GltfInfo`).

The writer emits the input's nodes (names, TRS or matrix, children,
cameras, extras) and meshes (names, one primitive per input primitive) with new vertex arrays
(a UV seam splits vertices), new UVs and one wood material.

`--up z` converts a Z-up asset to glTF's Y-up on the way out: every vertex and normal is rotated
by R (x, y, z) -> (x, z, -y) and every node transform conjugated (R M R^T), so world positions
become R p; the wood, baked before, does not change.
"""

from __future__ import annotations

import base64
import copy
import struct

import numpy as np

from bake.files import dumps_json, finite_or_none
from bake.mesh.gltf import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, GltfInfo
from bake.export.pbr import add_alternates, add_material, local_tangents

UP_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])   # (x, y, z) -> (x, z, -y)


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([[1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
                     [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
                     [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def _matrix_quat(m: np.ndarray) -> list[float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method), w >= 0."""
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return [float(c) for c in q]


def _conjugate_node(node: dict, rot: np.ndarray, camera: bool) -> dict:
    """`node`'s local transform M as R M R^T (a camera: R M R^T R = R M, so it keeps its view)."""
    right = np.eye(3) if camera else rot.T
    if "matrix" in node:
        m = np.asarray(node["matrix"], np.float64).reshape(4, 4).T
        r4, q4 = np.eye(4), np.eye(4)
        r4[:3, :3], q4[:3, :3] = rot, right
        node["matrix"] = [float(c) for c in (r4 @ m @ q4).T.reshape(-1)]
        return node
    if "translation" in node:
        node["translation"] = [float(c) for c in rot @ np.asarray(node["translation"], np.float64)]
    if "scale" in node and not camera:
        node["scale"] = [float(c) for c in np.abs(rot) @ np.asarray(node["scale"], np.float64)]
    q = _quat_matrix(node.get("rotation", [0.0, 0.0, 0.0, 1.0]))
    new = rot @ q @ right
    if "rotation" in node or not np.allclose(new, np.eye(3)):
        node["rotation"] = _matrix_quat(new)
    return node


class _Buffer:
    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, raw: bytes, target: int | None = None) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data += raw
        self.views.append(view)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, kind: str, component: int, target: int, minmax: bool = False) -> int:
        acc = {"bufferView": self.view(np.ascontiguousarray(array).tobytes(), target),
               "componentType": component, "count": int(len(array)), "type": kind}
        if minmax:
            acc["min"] = [float(c) for c in array.min(axis=0)]
            acc["max"] = [float(c) for c in array.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _primitive(buf: _Buffer, geom, faces, to_local: np.ndarray, rot: np.ndarray | None, tangents=None,
               material: int = 0) -> dict:
    """One triangle primitive of `faces` of `geom` (world-space vertices, normals, uv), in the frame
    `to_local` (4x4 world -> node), with `material`. `tangents` (V, 4): also a TANGENT attribute, turned
    like directions (w flips with a mirroring frame)."""
    used, inverse = np.unique(faces.reshape(-1), return_inverse=True)
    v = np.asarray(geom.vertices, np.float64)[used]
    n = np.asarray(geom.normals, np.float64)[used]
    if not np.allclose(to_local, np.eye(4)):
        v = v @ to_local[:3, :3].T + to_local[:3, 3]
        n = n @ np.linalg.inv(to_local[:3, :3])          # normals: inverse-transpose of to_local
    if rot is not None:
        v, n = v @ rot.T, n @ rot.T
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-12, n / np.maximum(length, 1e-12), [0.0, 0.0, 1.0]).astype(np.float32)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.asarray(geom.uv, np.float64)[used]
    t = np.column_stack([t[:, 0], 1.0 - t[:, 1]]).astype(np.float32)   # glTF: v down
    v32 = v.astype(np.float32)
    idx = inverse.reshape(-1).astype(np.uint32)
    attributes = {"POSITION": buf.accessor(v32, "VEC3", 5126, 34962, minmax=True),
                  "NORMAL": buf.accessor(n, "VEC3", 5126, 34962)}
    if tangents is not None:
        attributes["TANGENT"] = buf.accessor(local_tangents(np.asarray(tangents)[used], to_local, rot, n),
                                             "VEC4", 5126, 34962)
    attributes["TEXCOORD_0"] = buf.accessor(t, "VEC2", 5126, 34962)
    return {"attributes": attributes,
            "indices": buf.accessor(idx, "SCALAR", 5125, 34963),
            "material": int(material), "mode": 4}


def _primitives(buf: _Buffer, geom, start: int, stop: int, to_local, rot, tangents, face_page) -> list[dict]:
    """The primitives of faces [start, stop) of `geom`: one per page (material) they lie on."""
    faces = np.asarray(geom.faces)[start:stop]
    if face_page is None:
        return [_primitive(buf, geom, faces, to_local, rot, tangents)]
    page = np.asarray(face_page)[start:stop]
    return [_primitive(buf, geom, faces[page == k], to_local, rot, tangents, material=k) for k in np.unique(page)]


def _input_scene(buf: _Buffer, geom, parts, info: GltfInfo, rot, tangents, face_page=None):
    """The input's own scene: its nodes (names, TRS or matrix, children, cameras, extras) and one mesh per
    input mesh with one primitive per input primitive, in each node's local frame.
    Returns (nodes, meshes, cameras, scenes, scene index)."""
    faces = np.asarray(geom.faces)
    doc = info.doc
    nodes, meshes = [], []
    for node in doc.get("nodes", []):
        keep = {k: copy.deepcopy(node[k]) for k in ("name", "children", "matrix", "translation", "rotation",
                                                     "scale", "camera") if k in node}
        if "extras" in node:
            keep["extras"] = finite_or_none(node["extras"])   # the input's own data: NaN / Infinity become null
        if "matrix" in keep and np.allclose(np.asarray(keep["matrix"], np.float64), np.eye(4).reshape(-1)):
            del keep["matrix"]
        nodes.append(keep)
    by_node: dict[int, list] = {}
    for p in parts:
        if p.gltf is not None:
            by_node.setdefault(p.gltf[0], []).append(p)
    baked: dict = {}   # input mesh -> output mesh, for the nodes that share it (`GltfInfo.shared`)
    for i, node in enumerate(nodes):
        got = sorted(by_node.get(i, []), key=lambda p: p.gltf[1])
        if not got:
            if info.shared and repr(doc["nodes"][i].get("mesh")) in baked:
                node["mesh"] = baked[repr(doc["nodes"][i]["mesh"])]
            continue
        src = doc["meshes"][doc["nodes"][i]["mesh"]]
        mesh = {"primitives": []}
        if src.get("name") is not None:
            mesh["name"] = src["name"]
        if isinstance(src.get("extras"), dict):
            mesh["extras"] = finite_or_none(src["extras"])
        to_local = np.linalg.inv(got[0].transform)
        for p in got:
            mesh["primitives"] += _primitives(buf, geom, p.face_start, p.face_stop, to_local, rot, tangents, face_page)
        meshes.append(mesh)
        node["mesh"] = len(meshes) - 1
        baked[repr(doc["nodes"][i]["mesh"])] = node["mesh"]
    if rot is not None:
        for node in nodes:
            _conjugate_node(node, rot, "camera" in node)
    scenes_in = doc.get("scenes") or [{"nodes": [i for i in range(len(nodes))
                                                 if not any(i in n.get("children", []) for n in nodes)]}]
    scene_index = int(doc.get("scene", 0)) if doc.get("scenes") else 0
    scenes = [finite_or_none({k: s[k] for k in ("name", "nodes", "extras") if k in s}) for s in scenes_in]
    return nodes, meshes, doc.get("cameras"), scenes, scene_index


def _part_scene(buf: _Buffer, geom, parts, name: str, rot, tangents, face_page=None):
    """A node and a mesh per part (or one for the whole asset), each in its part's frame.
    Returns (nodes, meshes, cameras, scenes, scene index) like `_input_scene`."""
    faces = np.asarray(geom.faces)
    nodes, meshes = [], []
    for p in parts or [None]:
        start, stop = (0, len(faces)) if p is None else (p.face_start, p.face_stop)
        label = name if p is None else p.name
        tf = np.eye(4) if p is None else np.asarray(p.transform, np.float64)
        meshes.append({"name": label, "primitives": _primitives(buf, geom, start, stop, np.linalg.inv(tf), rot, tangents,
                                                                face_page)})
        node = {"name": label, "mesh": len(meshes) - 1}
        if not np.allclose(tf, np.eye(4)):
            node["matrix"] = [float(c) for c in tf.T.reshape(-1)]
            if rot is not None:
                _conjugate_node(node, rot, False)
        nodes.append(node)
    return nodes, meshes, None, [{"nodes": list(range(len(nodes)))}], 0


def scene_doc(geom, parts, info: GltfInfo | None, textures: list[dict], *, name: str, up: str = "y",
              face_page: np.ndarray | None = None, tangents: np.ndarray | None = None) -> tuple[dict, bytes]:
    """The glTF JSON and binary buffer of the baked asset: `geom` (world-space vertices, faces, normals,
    uv: an atlas) in the input's scene when `info` is known, else a node per part of `parts`.
    `textures`: one texture set per page (several atlases, bake.atlas.pages; usually one), each
    {"image": the colour's bytes, "mime": their type (PNG or JPEG), "extra": bake.export.pbr.gltf_extra
    of the PBR maps or None, "alternates": (MIME type, the image of every texture of the set in it) or
    None}: WebP or KTX2 over the PNG fallbacks (`bake.export.pbr.add_alternates`). `face_page` (F,): the
    page of each face, its primitive's material (None: all 0). `tangents` (V, 4): the TANGENT attribute."""
    rot = UP_Z_TO_Y if up == "z" else None
    buf = _Buffer()
    if info is not None:
        nodes, meshes, cameras, scenes, scene_index = _input_scene(buf, geom, parts or [], info, rot, tangents, face_page)
    else:
        nodes, meshes, cameras, scenes, scene_index = _part_scene(buf, geom, parts or [], name, rot, tangents, face_page)
    out = {"asset": {"version": "2.0", "generator": "woodbake"},
           "scene": scene_index, "scenes": scenes, "nodes": nodes, "meshes": meshes,
           "materials": [], "textures": [],
           "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
           "images": [], "accessors": buf.accessors, "bufferViews": buf.views}
    for k, page in enumerate(textures):
        add_material(out, buf, page["image"], page["extra"], page["mime"],
                     name="wood" if len(textures) == 1 else f"wood_{k + 1}")
        if page.get("alternates"):
            add_alternates(out, buf, page["alternates"][1], page["alternates"][0])
    out["buffers"] = [{"byteLength": len(buf.data)}]
    if cameras:
        out["cameras"] = finite_or_none(cameras)
    else:
        for node in nodes:
            node.pop("camera", None)
    if not meshes:
        raise ValueError("no triangles to write")
    return out, bytes(buf.data)


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    text = dumps_json(doc, indent=None, separators=(",", ":")).encode("utf-8")   # strict: no NaN / Infinity
    text += b" " * (-len(text) % 4)
    binary = binary + b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(text), CHUNK_JSON) + text + struct.pack("<II", len(binary), CHUNK_BIN) + binary
    return struct.pack("<III", GLB_MAGIC, 2, 12 + len(body)) + body


def gltf_bytes(doc: dict, binary: bytes) -> bytes:
    doc = dict(doc)
    doc["buffers"] = [{"byteLength": len(binary),
                       "uri": "data:application/octet-stream;base64," + base64.b64encode(binary).decode("ascii")}]
    return dumps_json(doc, indent=1).encode("utf-8")
