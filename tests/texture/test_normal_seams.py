"""The normal map is exact across UV seams: decoded as a glTF viewer decodes it (tests/normals.py: the
GLB's own bytes, the exported TANGENT, B = cross(N, T) w), the two sides of every smooth seam give the
same object-space normal. The bars at 1024^2/16: 95th percentile <= 1 deg, max <= 4 deg (the
whole relief tilts ~2 deg, so a map that ignored the seams would fail both)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import bake_small, shared_path
from normals import seam_angles


def _mesh(name, folder):
    if name == "torus":                              # smooth, every vertex shared: seams only where charts meet
        path = folder / "torus.obj"
        trimesh.creation.torus(1.0, 0.35, major_sections=96, minor_sections=48).export(path)
        return path
    return shared_path("meshes", {"spot": "spot.obj", "bunny": "stanford-bunny.obj"}[name])


@pytest.mark.parametrize("name", ["torus", "spot", "bunny"])
def test_normal_map_agrees_across_seams(tmp_path, name):
    out, _ = bake_small(tmp_path, _mesh(name, tmp_path), "n.glb", resolution=1024, samples=16)
    angles, tilt = seam_angles(out, points_per_edge=8, seed=1)
    assert len(angles) > 8 * 300                     # hundreds of seam edges measured
    assert tilt.mean() >= 1.0, tilt.mean()           # the relief is there to disagree
    assert np.percentile(angles, 95) <= 1.0, np.percentile(angles, [50, 95, 99])
    # every edge, the bunny scan's folded spikes too (faces turned against their vertex normals: 6.4 deg
    # there before the relief faded on them, pbr.relief_weights)
    assert angles.max() <= 4.0, angles.max()


def test_relief_fades_only_on_faces_turned_against_their_normals():
    """The relief's weight is 0 at the corners of a face whose vertex normals point more than 90 deg
    from its own normal, the same on both copies of a welded vertex, and 1 on a sane mesh."""
    from bake.texture.pbr import relief_weights

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0], [0, 0, 0.0]])
    f = np.array([[0, 1, 2], [1, 3, 2], [1, 4, 3]])
    up = np.tile([0.0, 0.0, 1.0], (6, 1))
    assert (relief_weights(v, f, up) == 1.0).all()
    n = up.copy()
    n[4] = [0.0, 0.0, -1.0]                          # face 2's corner 4 points through the face
    w = relief_weights(v, f, n)
    assert w[[1, 3, 4]].max() == 0.0 and w[[0, 2]].min() == 1.0, w
    # vertex 5 is a seam copy of vertex 0 (same weld id): a turned face at 5 fades 0 as well
    f2 = np.array([[0, 1, 2], [5, 2, 1]])            # face 1 wound backwards against +z normals
    w2 = relief_weights(v, f2, up, weld=np.array([0, 1, 2, 3, 4, 0]))
    assert w2[0] == w2[5] == 0.0
    assert (relief_weights(v, f2, up)[[0]] == 1.0).all()     # without the weld only the copy fades


def test_relief_fades_on_a_few_spikes_of_the_bunny_scan():
    from bake.texture.pbr import relief_weights

    trimesh_bunny = trimesh.load(shared_path("meshes", "stanford-bunny.obj"), process=False)
    wb = relief_weights(trimesh_bunny.vertices, trimesh_bunny.faces, trimesh_bunny.vertex_normals)
    assert 0 < (wb < 1.0).mean() < 0.005, (wb < 1.0).mean()
