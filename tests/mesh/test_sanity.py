"""Files the loader would misread or fail on deep inside get one true line (exit 1, no output, never
"internal error"); a file cut off mid-line bakes with a note; GLB / glTF outputs are strict JSON even
when the input's extras hold NaN. Each case runs the CLI in a child process."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from helpers import strict_json, tetra_gltf, woodbake_subprocess

from bake.app.progress import COMPILE_NOTICE

TINY = ["-r", "32", "--samples", "1", "--padding", "2"]
TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5\n"
OBJ_CASES = {   # name: (text, words the one line must hold)
    "hex_float": ("v 0x1p3 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n", "line 1"),
    "two_numbers": ("v 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n", "three decimal numbers"),
    "nan_vertex": ("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n", "NaN or infinite"),
    "zero_based": (TETRA + "f 0 2 1\nf 0 1 3\nf 1 2 3\nf 2 0 3\n", "zero-based"),
    "zero_based_slashes": (TETRA + "vt 0 0\nf 0/1 2/1 1/1\nf 0/1 1/1 3/1\n", "index 0"),
}


def _one_line_failure(proc, words: str):
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln != COMPILE_NOTICE]   # a first run's notice
    assert len(lines) == 1, lines
    assert "internal error" not in lines[0] and "Traceback" not in proc.stderr
    assert words in lines[0], lines[0]


@pytest.mark.parametrize("case", sorted(OBJ_CASES))
def test_bad_obj_is_one_true_line(tmp_path, case):
    text, words = OBJ_CASES[case]
    (tmp_path / f"{case}.obj").write_text(text)
    proc = woodbake_subprocess(tmp_path / f"{case}.obj", "-o", tmp_path / "out.glb", *TINY)
    _one_line_failure(proc, words)
    assert not (tmp_path / "out.glb").exists()


def test_blank_runs_and_tabs_in_vertex_lines_are_fine():
    """`v  0 1 2` (two blanks, as some exporters write), tabs, a fourth weight and colours pass the check."""
    from bake.mesh.sanity import check_obj

    for line in (b"v  0.0 11.84 0.67", b"v\t0 1 2", b"v \t 1e3 -2 .5 1.0", b"v 0 0 1 0.5 0.5 0.5", b"v 1 2 3 # c"):
        assert check_obj(Path("m.obj"), line + b"\nf 1 1 1\n") == [], line


def test_obj_cut_off_mid_line_bakes_with_a_note(tmp_path):
    (tmp_path / "cut.obj").write_text(TETRA + "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 ")
    proc = woodbake_subprocess(tmp_path / "cut.obj", "-o", tmp_path / "out.glb", *TINY)
    assert proc.returncode == 0, proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: note:")]
    assert len(notes) == 1 and "truncated" in notes[0] and "'f 3 1'" in notes[0], proc.stderr
    (tmp_path / "whole.obj").write_text(TETRA + "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4")   # no final newline: fine
    proc = woodbake_subprocess(tmp_path / "whole.obj", "-o", tmp_path / "w.glb", *TINY)
    assert proc.returncode == 0 and "note" in proc.stderr   # the last line cannot be told from a cut one
    (tmp_path / "nl.obj").write_text(TETRA + "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    proc = woodbake_subprocess(tmp_path / "nl.obj", "-o", tmp_path / "n.glb", *TINY)
    assert proc.returncode == 0 and "note" not in proc.stderr, proc.stderr


def _gltf_with(tmp_path, change) -> object:
    src = tetra_gltf(tmp_path / "t.gltf", "t.bin")
    doc = json.loads(src.read_text())
    change(doc)
    text = json.dumps(doc)   # allow_nan: the input may hold NaN / Infinity (Python's json reads them)
    src.write_text(text)
    return src


def _empty_with(**node):
    def change(doc):
        doc["nodes"].append(node)
        doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)
    return change


GLTF_CASES = {
    "nan_matrix": (_empty_with(name="e", matrix=[float("nan")] + [0.0] * 15), "node 1 has a matrix"),
    "scale_1e400": (_empty_with(name="e", scale=[float("inf"), 1, 1]), "node 1 has a scale"),
    "cycle": (lambda d: (d["nodes"].extend([{"children": [2]}, {"children": [1]}])), "form a cycle"),
    "self_child": (lambda d: d["nodes"][0].update(children=[0]), "its own child"),
    "scalar_position": (lambda d: d["accessors"][0].update(type="SCALAR"), "POSITION of type SCALAR"),
    "huge_scale": (lambda d: d["nodes"][0].update(scale=[1e307, 1e307, 1e307]), "coordinates reach"),
}


@pytest.mark.parametrize("case", sorted(GLTF_CASES))
def test_bad_gltf_is_one_true_line(tmp_path, case):
    change, words = GLTF_CASES[case]
    src = _gltf_with(tmp_path, change)
    proc = woodbake_subprocess(src, "-o", tmp_path / "out.glb", *TINY)
    _one_line_failure(proc, words)
    assert not (tmp_path / "out.glb").exists()


def _glb_json_text(path) -> str:
    data = path.read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    return data[20:20 + n].decode("utf-8")


def test_nan_extras_give_strict_json_outputs(tmp_path):
    def change(doc):
        doc["nodes"][0]["extras"] = {"weight": float("nan"), "list": [1.0, float("inf")], "name": "leg"}
        doc["nodes"].append({"name": "empty", "extras": {"x": float("-inf")}})
        doc["scenes"][0]["nodes"].append(1)
        doc["scenes"][0]["extras"] = {"y": float("nan")}
    src = _gltf_with(tmp_path, change)
    assert "NaN" in src.read_text()
    for out in (tmp_path / "out.glb", tmp_path / "out.gltf"):
        proc = woodbake_subprocess(src, "-o", out, *TINY)
        assert proc.returncode == 0, proc.stderr
        doc = strict_json(_glb_json_text(out) if out.suffix == ".glb" else out.read_text())
        assert doc["nodes"][0]["extras"] == {"weight": None, "list": [1.0, None], "name": "leg"}
        assert doc["nodes"][1]["extras"] == {"x": None}
        assert np.isfinite(doc["accessors"][0]["max"]).all()


def _instanced_glb(path, n: int, shift: float = 0.0):
    """A GLB of one 12-face plank placed by `n` nodes (instances, as buildings hold them), node i at
    (shift, 0.06 i, 0)."""
    v = np.array([[x, y, z] for x in (0, 2) for y in (0, 0.05) for z in (0, 0.2)], np.float32)
    f = np.array([0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1, 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4,
                  1, 5, 7, 1, 7, 3], np.uint32)
    buf = v.tobytes() + f.tobytes()
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(n))}],
           "nodes": [{"mesh": 0, "translation": [shift, 0.06 * i, 0.0]} for i in range(n)],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"byteLength": len(buf)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 96}, {"buffer": 0, "byteOffset": 96,
                                                                              "byteLength": 144}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                          "min": [0, 0, 0], "max": [2, 0.05, 0.2]},
                         {"bufferView": 1, "componentType": 5125, "count": 36, "type": "SCALAR"}]}
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(buf), 0x004E4942) + buf
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    return path


def test_twenty_thousand_instances_are_one_line_before_loading(tmp_path):
    """20,000 placements of a plank: refused from the JSON alone (its figures in the line), before trimesh
    builds the scene or the unwrap packs 20,000 charts."""
    src = _instanced_glb(tmp_path / "planks.glb", 20000)
    proc = woodbake_subprocess(src, "-o", tmp_path / "out.glb", *TINY)
    _one_line_failure(proc, "20000 mesh instances (20000 parts, 240000 faces")
    assert not (tmp_path / "out.glb").exists()
    from bake.mesh import sanity
    doc = json.loads(src.read_bytes()[20:20 + struct.unpack("<I", src.read_bytes()[12:16])[0]])
    assert sanity._instances(doc) == (20000, 20000, 240000)
    doc["nodes"] = [{"children": list(range(1, 4))}] + [{"mesh": 0}] * 3   # a tree: each placement once
    doc["scenes"] = [{"nodes": [0]}]
    assert sanity._instances(doc) == (3, 3, 36)


def test_shared_instances_bake_one_plank_that_every_node_places(tmp_path):
    """`--instances shared`: 20,000 placements of a plank bake as one (the same UVs and material for all),
    every node of the output keeps its transform and points at the one baked mesh, and placed by those
    transforms the baked mesh lies where each input instance lies; OBJ output, which has no instances,
    is refused before any work."""
    src = _instanced_glb(tmp_path / "planks.glb", 20000, shift=5.0)
    out = tmp_path / "out.glb"
    proc = woodbake_subprocess(src, "-o", out, *TINY, "--instances", "shared", "--json", "-q")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert len(s["parts"]) == 1 and s["atlas"]["faces"] == 12
    assert sanity_instances(src, shared=True) == (20000, 1, 12)
    text = out.read_bytes()
    doc = json.loads(text[20:20 + struct.unpack("<I", text[12:16])[0]])
    assert len(doc["meshes"]) == 1 and len(doc["nodes"]) == 20000
    assert all(n["mesh"] == 0 for n in doc["nodes"])
    assert [n["translation"] for n in doc["nodes"][:3]] == [[5.0, 0.06 * i, 0.0] for i in range(3)]
    pos_acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    lo, hi = np.array(pos_acc["min"]), np.array(pos_acc["max"])
    assert np.allclose(lo, [0, 0, 0], atol=1e-6) and np.allclose(hi, [2, 0.05, 0.2], atol=1e-6)   # the plank's own frame
    r = woodbake_subprocess(src, "-o", tmp_path / "out.obj", *TINY, "--instances", "shared")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "OBJ has no instances" in r.stderr
    assert not (tmp_path / "out.obj").exists()


def sanity_instances(src, shared=False):
    from bake.mesh import sanity
    data = src.read_bytes()
    return sanity._instances(json.loads(data[20:20 + struct.unpack("<I", data[12:16])[0]]), shared)
