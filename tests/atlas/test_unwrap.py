"""The unwrap as a stage: every face keeps its 3D corners, UVs in the square, no overlap at the target
size, chart gaps of at least the padding, on both charters; kept UVs are taken as they are."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bake.atlas.unwrap import keep_uvs, unwrap
from bake.atlas.uvcheck import uv_decision
from bake.mesh.load import from_trimesh
from bake.texel.raster import uv_overlaps


@pytest.fixture(scope="module")
def capsule():
    return from_trimesh(trimesh.creation.capsule(height=1.0, radius=0.4, count=[24, 24]), name="capsule")


@pytest.mark.parametrize("charts", ["fast", "xatlas"])
def test_atlas_is_the_mesh_cut_along_seams(capsule, charts):
    res, pad = 256, 4
    atlas = unwrap(capsule, res, pad, charts=charts)
    assert len(atlas.faces) == len(capsule.faces)
    # same face order, same 3D corners: the atlas only splits vertices along seams
    assert np.allclose(atlas.vertices[atlas.faces], capsule.vertices[capsule.faces])
    assert np.array_equal(atlas.vertices, capsule.vertices[atlas.source_vertex])
    assert atlas.uv.min() >= 0 and atlas.uv.max() <= 1
    assert uv_overlaps(atlas.uv, atlas.faces, res) == 0
    e1 = atlas.uv[atlas.faces[:, 1]] - atlas.uv[atlas.faces[:, 0]]
    e2 = atlas.uv[atlas.faces[:, 2]] - atlas.uv[atlas.faces[:, 0]]
    assert (np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 0).all()     # no face collapsed in UV
    assert atlas.charts >= 2 and 0 < atlas.utilization <= 1
    # the packer's gutters: charts at least ~the padding apart (measured by the kept-UV checker)
    keep, note, kept = uv_decision(from_trimesh(trimesh.Trimesh(atlas.vertices, atlas.faces, process=False,
                                                                 visual=trimesh.visual.TextureVisuals(uv=atlas.uv))),
                                   "auto", res)
    assert keep, note
    assert kept["gap_px"] >= pad - 1, kept


def test_kept_uvs_are_not_touched(capsule):
    uv = np.random.default_rng(0).random((len(capsule.vertices), 2))
    mesh = from_trimesh(trimesh.Trimesh(capsule.vertices, capsule.faces, process=False,
                                        visual=trimesh.visual.TextureVisuals(uv=uv)))
    atlas = keep_uvs(mesh, charts=1, gap_px=3.0)
    assert atlas.method == "kept" and np.array_equal(atlas.uv, mesh.uv) and np.array_equal(atlas.faces, mesh.faces)


def test_overlapping_own_uvs_are_refused(capsule):
    uv = np.zeros((len(capsule.vertices), 2)) + 0.5
    uv[:, 0] += 0.3 * np.cos(np.arange(len(uv)))        # everything piled on one strip: overlaps
    uv[:, 1] += 0.3 * np.sin(np.arange(len(uv)) * 1.7)
    mesh = from_trimesh(trimesh.Trimesh(capsule.vertices, capsule.faces, process=False,
                                        visual=trimesh.visual.TextureVisuals(uv=uv)))
    keep, note, _ = uv_decision(mesh, "auto", 256)
    assert not keep and note.startswith("unwrapped:") and ("overlap" in note or "degenerate" in note), note
