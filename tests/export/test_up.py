"""`--up z` writes a Z-up mesh Y up in glTF, with the same wood."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bake.mesh.gltf import read_doc
from bake.pipeline import bake_file
from bake.options import BakeOptions

import external as ext

FAST = dict(resolution=128, samples=1, padding=2, filter="none")


@pytest.fixture
def zup(tmp_path):
    """A Z-up figure: a tall box standing on z = 0 with a bump towards +x at the top."""
    body = trimesh.creation.box(extents=[0.6, 0.4, 2.0])
    body.apply_translation([0.0, 0.0, 1.0])
    bump = trimesh.creation.box(extents=[0.4, 0.2, 0.2])
    bump.apply_translation([0.5, 0.0, 1.8])
    path = tmp_path / "figure.obj"
    trimesh.util.concatenate([body, bump]).export(path)
    return path


def _image_bytes(path) -> bytes:
    doc, binary = read_doc(path)
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    return binary[view.get("byteOffset", 0): view.get("byteOffset", 0) + view["byteLength"]]


def _world_vertices(path) -> np.ndarray:
    scene = trimesh.load(str(path), process=False)
    return np.concatenate([scene.geometry[g].vertices @ tf[:3, :3].T + tf[:3, 3]
                           for tf, g in (scene.graph[n] for n in scene.graph.nodes_geometry)])


def test_up_z_turns_z_to_y_with_the_same_texture(tmp_path, zup):
    plain, turned = tmp_path / "plain.glb", tmp_path / "turned.glb"
    bake_file(zup, plain, BakeOptions(**FAST))
    summary = bake_file(zup, turned, BakeOptions(**FAST, up="z"))
    assert summary["options"]["up"] == "z"
    assert _image_bytes(turned) == _image_bytes(plain)
    src = trimesh.load(str(zup), process=False, force="mesh").vertices
    got, ref = _world_vertices(turned), _world_vertices(plain)
    assert np.allclose(ref.min(axis=0), src.min(axis=0), atol=1e-6)        # y: the input's frame
    # +Y of the GLB is the mesh's +Z, and (x, y, z) -> (x, z, -y) throughout
    assert np.allclose(got.min(axis=0), [src[:, 0].min(), src[:, 2].min(), -src[:, 1].max()], atol=1e-6)
    assert np.allclose(got.max(axis=0), [src[:, 0].max(), src[:, 2].max(), -src[:, 1].min()], atol=1e-6)
    assert np.allclose(np.sort(got[:, 1]), np.sort(ref[:, 2]), atol=1e-6)
    # normals turn with the vertices
    n_plain = np.asarray(trimesh.load(str(plain), process=False, force="mesh").vertex_normals)
    n_turned = np.asarray(trimesh.load(str(turned), process=False, force="mesh").vertex_normals)
    assert np.allclose(n_turned, np.column_stack([n_plain[:, 0], n_plain[:, 2], -n_plain[:, 1]]), atol=1e-6)
    ext.assert_valid_gltf(turned)


def test_up_z_keeps_obj_in_the_input_frame(tmp_path, zup):
    out = tmp_path / "turned.obj"
    bake_file(zup, out, BakeOptions(**FAST, up="z"))
    got = trimesh.load(str(out), process=False, force="mesh").vertices
    src = trimesh.load(str(zup), process=False, force="mesh").vertices
    assert np.allclose(got.min(axis=0), src.min(axis=0)) and np.allclose(got.max(axis=0), src.max(axis=0))


def test_up_z_on_a_scene_conjugates_node_transforms(tmp_path):
    from test_scene import scene_gltf, _world_triangles

    src = tmp_path / "scene.glb"
    src.write_bytes(scene_gltf(True))
    plain, turned = tmp_path / "plain.glb", tmp_path / "turned.glb"
    bake_file(src, plain, BakeOptions(**FAST))
    bake_file(src, turned, BakeOptions(**FAST, up="z"))
    assert _image_bytes(turned) == _image_bytes(plain)
    a = _world_triangles(plain).reshape(-1, 3)
    b = _world_triangles(turned).reshape(-1, 3)
    key = lambda x: sorted(map(tuple, np.round(x, 4) + 0.0))   # noqa: E731
    assert key(np.column_stack([a[:, 0], a[:, 2], -a[:, 1]])) == key(b)
    dout, _ = read_doc(turned)
    assert [n.get("name") for n in dout["nodes"]] == [None, "chair", None, None, "empty"]
    ext.assert_valid_gltf(turned)


def test_up_is_checked(tmp_path, zup, capsys):
    from bake.app.cli import main

    with pytest.raises(SystemExit) as exc:
        main([str(zup), "-o", str(tmp_path / "x.glb"), "--up", "x"])
    assert exc.value.code == 2
    assert not (tmp_path / "x.glb").exists()
