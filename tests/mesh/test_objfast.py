"""The trimesh-free OBJ reader (bake.mesh.objfast) against trimesh itself: for the plain triangle files it
takes, the loaded MeshData is equal bit for bit; everything else is left to trimesh (None)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bake.mesh.load import from_trimesh, load
from bake.mesh.objfast import read_obj

ROOT = Path(__file__).resolve().parents[2]


def _by_trimesh(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return from_trimesh(trimesh.load(str(path), process=False), name=path.stem)   # as bake.mesh.load reads OBJ


def _same(a, b):
    for k in ("vertices", "faces", "normals"):
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), k
    assert (a.computed_normals is None) == (b.computed_normals is None)
    if a.computed_normals is not None:
        assert np.array_equal(a.computed_normals, b.computed_normals)
    assert a.uv is None and b.uv is None
    assert [(p.name, p.face_start, p.face_stop, p.node) for p in a.parts] == \
        [(p.name, p.face_start, p.face_stop, p.node) for p in b.parts]
    assert a.parts_without_uv == b.parts_without_uv and a.scene is None and b.scene is None


def _meshes():
    yield "ico", trimesh.creation.icosphere(subdivisions=3)          # exported plain: normals computed
    yield "capsule", trimesh.creation.capsule(height=0.7, radius=0.3)
    yield "cylinder", trimesh.creation.cylinder(0.3, 1.0, sections=17)
    yield "box", trimesh.creation.box((0.3, 0.2, 0.1))
    rng = np.random.default_rng(3)                                    # a lumpy sphere, uneven corner angles
    s = trimesh.creation.icosphere(subdivisions=2)
    yield "lumpy", trimesh.Trimesh(s.vertices * rng.uniform(0.7, 1.3, (len(s.vertices), 1)), s.faces, process=False)
    v = np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [1, 0, 0]], float)                # a zero-length edge
    yield "sliver", trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


@pytest.mark.parametrize("name,mesh", list(_meshes()), ids=lambda x: x if isinstance(x, str) else "")
@pytest.mark.parametrize("normals", [False, True])
def test_plain_obj_equals_trimesh(tmp_path, name, mesh, normals):
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=normals, include_texture=False)
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("o "))   # no object line: plain
    path = tmp_path / f"{name}.obj"
    path.write_text(text)
    fast = read_obj(path)
    assert fast is not None
    _same(from_trimesh(fast, name=path.stem), _by_trimesh(path))
    _same(load(path), _by_trimesh(path))


@pytest.mark.parametrize("stem", ["box", "sphere", "torus", "vase"])
def test_examples_take_the_fast_path_and_equal_trimesh(stem):
    path = ROOT / "examples" / f"{stem}.obj"
    fast = read_obj(path)
    assert fast is not None
    _same(from_trimesh(fast, name=path.stem), _by_trimesh(path))


@pytest.mark.parametrize("body", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\n",                       # a quad
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",     # texture coordinates
    "o part\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",                           # an object line
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",                                # relative indices
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nf 1//1 2//2 3//3\n",  # a skipped vertex
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nf 1//3 2//2 3//1\n",   # normal index != vertex index
    "v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nf 1 2 3\n",                 # vertex colours
])
def test_anything_else_is_left_to_trimesh(tmp_path, body):
    path = tmp_path / "odd.obj"
    path.write_text(body)
    assert read_obj(path) is None


@pytest.mark.parametrize("numbers", [
    ["0.1", "-0.0", "1e5", ".5", "5.", "+1", "1E-3", "-2.5e+2"],
    ["0.30000000000000004", "1.2345678901234567", "123456789012345678", "1e-300", "4.9e-324", "1.7976931348623157e308",
     "0.1", "2"],                                           # past the exact fast path: parsed the sure way
    ["0.000123456789012345", "98765.4321", "-1.000001", "3.14159265358979", "0", "7", "-7", "1e22"],
])
def test_compiled_scan_equals_the_regular_expressions(tmp_path, numbers, monkeypatch):
    """bake.mesh.objscan reads numbers bit for bit as numpy's strtod does (or hands the file back)."""
    import bake.mesh.objfast as objfast
    from bake.mesh.objscan import FALLBACK

    xs = numbers * 3
    rows = [xs[3 * i: 3 * i + 3] for i in range(len(xs) // 3)]
    body = "".join(f"v {a} {b} {c}\n" for a, b, c in rows) + "v 0 0 1\nv 0 1 0\nv 1 0 0\n" + \
        "".join(f"f {len(rows) + 1} {len(rows) + 2} {len(rows) + 3}\n" for _ in range(1)) + \
        "".join(f"f {i + 1} {len(rows) + 2} {len(rows) + 3}\n" for i in range(len(rows)))
    path = tmp_path / "n.obj"
    path.write_text(body)
    fast = read_obj(path)
    monkeypatch.setattr(objfast, "scan_file", lambda p: (Path(p).read_bytes(), FALLBACK))
    slow = read_obj(path)
    assert fast is not None and slow is not None
    assert fast.vertices.tobytes() == slow.vertices.tobytes()
    assert fast.faces.tobytes() == slow.faces.tobytes()
    expect = np.array([[float(t) for t in r] for r in rows])      # Python's own float() as the third reader
    assert np.array_equal(fast.vertices[:len(rows)], expect)
