"""A multi-mesh, multi-primitive glTF keeps its scene through a bake.

The fixture is hand-built glTF JSON (trimesh cannot write several primitives per mesh): two
named meshes, `body` with three primitives and `handle` with one, under five nodes (named and
unnamed, TRS and matrix transforms, an empty group). The baked GLB / glTF must have the same
nodes (names, children, transforms, mesh references), the same meshes (names, primitives per
mesh), one wood material, and pass the Khronos validator with no errors and no warnings.
"""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
import trimesh

from bake.mesh.gltf import read_doc
from bake.pipeline import bake_file
from bake.options import BakeOptions

import external as ext

FAST = dict(resolution=128, samples=1, padding=2, filter="none")


def _pieces():
    """Four closed pieces (vertices, faces): the body's three primitives and the handle."""
    a = trimesh.creation.box(extents=[1.0, 1.0, 0.4])
    b = trimesh.creation.icosphere(subdivisions=1, radius=0.4)
    b.apply_translation([0.0, 0.0, 0.6])
    c = trimesh.creation.cylinder(radius=0.2, height=0.6, sections=12)
    c.apply_translation([0.0, 0.0, -0.5])
    d = trimesh.creation.box(extents=[0.2, 0.8, 0.2])
    return [(np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)) for m in (a, b, c, d)]


def scene_gltf(binary_glb: bool) -> bytes:
    """The fixture as GLB or as a .gltf with an embedded buffer."""
    blob = bytearray()
    views, accessors, prims = [], [], []
    for v, f in _pieces():
        ids = []
        for arr, kind, comp, target in ((v, "VEC3", 5126, 34962), (f.reshape(-1), "SCALAR", 5125, 34963)):
            blob += b"\0" * (-len(blob) % 4)
            views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": arr.nbytes, "target": target})
            blob += arr.tobytes()
            acc = {"bufferView": len(views) - 1, "componentType": comp, "count": int(len(arr)), "type": kind}
            if kind == "VEC3":
                acc["min"], acc["max"] = v.min(axis=0).tolist(), v.max(axis=0).tolist()
            accessors.append(acc)
            ids.append(len(accessors) - 1)
        prims.append({"attributes": {"POSITION": ids[0]}, "indices": ids[1]})
    rot = [0.0, 0.0, float(np.sin(np.pi / 8)), float(np.cos(np.pi / 8))]   # 45 degrees about z
    mat = np.eye(4)
    mat[:3, 3] = [2.0, 0.0, 0.5]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"children": [1, 2]},                                                    # unnamed root
            {"name": "chair", "mesh": 0, "translation": [0.0, 1.0, 0.0], "rotation": rot, "scale": [1.0, 1.0, 1.5]},
            {"children": [3, 4]},                                                    # unnamed group
            {"mesh": 1, "matrix": mat.T.reshape(-1).tolist()},                     # unnamed, matrix
            {"name": "empty"},
        ],
        "meshes": [{"name": "body", "primitives": prims[:3]}, {"name": "handle", "primitives": prims[3:]}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    if not binary_glb:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()
        return json.dumps(doc).encode()
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _structure(doc):
    nodes = [{"name": n.get("name"), "children": n.get("children", []),
              "transform": {k: n[k] for k in ("translation", "rotation", "scale", "matrix") if k in n},
              "mesh": (doc["meshes"][n["mesh"]].get("name"), len(doc["meshes"][n["mesh"]]["primitives"]))
              if "mesh" in n else None} for n in doc["nodes"]]
    return {"scene": doc["scenes"][doc.get("scene", 0)]["nodes"], "nodes": nodes,
            "meshes": [(m.get("name"), len(m["primitives"])) for m in doc["meshes"]]}


def _world_triangles(path):
    scene = trimesh.load(str(path), process=False)
    return np.concatenate([scene.geometry[g].triangles @ tf[:3, :3].T + tf[:3, 3]
                           for tf, g in (scene.graph[n] for n in scene.graph.nodes_geometry)])


@pytest.mark.parametrize("src_kind", ["glb", "gltf"])
@pytest.mark.parametrize("out_kind", ["glb", "gltf"])
def test_scene_names_structure_and_transforms_survive(tmp_path, src_kind, out_kind):
    src = tmp_path / f"scene.{src_kind}"
    src.write_bytes(scene_gltf(src_kind == "glb"))
    out = tmp_path / f"out.{out_kind}"
    summary = bake_file(src, out, BakeOptions(**FAST))
    din, _ = read_doc(src)
    dout, _ = read_doc(out)
    assert _structure(dout) == _structure(din)
    assert len(dout["meshes"]) == 2 and [len(m["primitives"]) for m in dout["meshes"]] == [3, 1]
    assert len(dout["materials"]) == 1 and len(dout["images"]) == 3 and len(dout["textures"]) == 3  # + PBR maps
    assert all(p["material"] == 0 and "TEXCOORD_0" in p["attributes"] and "NORMAL" in p["attributes"]
               for m in dout["meshes"] for p in m["primitives"])
    assert sorted(summary["parts"]) == ["chair.0", "chair.1", "chair.2", "handle"]
    # the same surface in world space: sorted triangle centroids agree
    def centroids(p):
        c = _world_triangles(p).mean(axis=1)
        return c[np.lexsort(np.round(c, 4).T)]
    assert np.allclose(centroids(out), centroids(src), atol=1e-5)
    ext.assert_valid_gltf(out)


def test_scene_obj_output_names_parts(tmp_path):
    src = tmp_path / "scene.glb"
    src.write_bytes(scene_gltf(True))
    out = tmp_path / "out.obj"
    bake_file(src, out, BakeOptions(**FAST))
    names = [ln.split()[1] for ln in out.read_text().splitlines() if ln.startswith("o ")]
    assert names == ["chair.0", "chair.1", "chair.2", "handle"]


def test_single_obj_to_glb_is_valid_and_named(tmp_path):
    src = tmp_path / "cube.obj"
    trimesh.creation.box().export(src)
    out = tmp_path / "cube.glb"
    bake_file(src, out, BakeOptions(**FAST))
    doc, _ = read_doc(out)
    assert [n.get("name") for n in doc["nodes"]] == ["cube"] and doc["meshes"][0]["name"] == "cube"
    ext.assert_valid_gltf(out)
