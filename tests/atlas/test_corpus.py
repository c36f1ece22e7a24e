"""The unwrap's corpus bars on a subset of ../shared/data/corpus, at a small resolution: every mesh is
charted by the fast charts (no fallback, no note), overlap-free, stretch p95 <= 1.35, UV area >= 0.45
(at 512^2 with padding 2: the gap-to-square ratio of 2048^2 with the default padding 8). Meshes that
are known to miss the UV-area bar are xfails naming why (they pass once they meet it). Skips without
../shared. The subset keeps the test to under a minute: CAD (STL), scans, soups, glTF scenes,
low-poly, a plate of two big faces, a cube of many small ones, a round part of long wall strips; the
whole corpus is benchmarks/corpus.py's."""

from __future__ import annotations

import pytest

from helpers import SHARED

from bake.atlas import unwrap as unwrap_mod
from bake.mesh import load as mesh_mod
from bake.mesh import repair as repair_mod
from bake.texel.raster import uv_overlaps

CORPUS = SHARED / "corpus"
SUBSET = ["box.STL", "cylinder.stl", "bunny.ply", "boolean.glb", "fandisk.obj", "featuretype.STL", "Duck.glb",
          "target.obj", "monkey.glb", "7_8ths_cube.stl", "plate_holes.STL", "angle_block.STL", "cube.glb",
          "pins.glb", "negative_indices.obj", "soup.stl", "idler_riser.STL", "quadknot.obj", "fixed_top.ply",
          "testplate.glb", "20mm-xyz-cube.stl", "round.stl"]
LOW_AREA = {"chair_model.obj": "hundreds of curved rail strips under a texel wide at the packing's scale, cut by "
                               "hard edges: gutters take most of the square"}
RES, PAD = 512, 2


def _atlas(name):
    p = CORPUS / name
    if not p.exists():
        pytest.skip(f"{p} not available (no shared data folder beside the checkout)")
    m, _ = repair_mod.repair(mesh_mod.check(mesh_mod.load(p)))
    m = mesh_mod.check(m)
    return unwrap_mod.unwrap(m, RES, PAD, timeout=60, charts="fast")


def _bars(a):
    assert a.charting == "fast" and a.notes == (), a.charting
    assert uv_overlaps(a.uv, a.faces, RES) == 0
    assert a.stretch_p95 <= 1.35, a.stretch_p95
    assert a.uv_area >= 0.45, a.uv_area


@pytest.mark.parametrize("name", SUBSET)
def test_corpus_mesh_meets_the_bars(name):
    _bars(_atlas(name))


@pytest.mark.parametrize("name", sorted(LOW_AREA))
def test_corpus_mesh_known_below_the_area_bar(name):
    a = _atlas(name)
    assert a.charting == "fast" and uv_overlaps(a.uv, a.faces, RES) == 0 and a.stretch_p95 <= 1.35
    if a.uv_area < 0.45:
        pytest.xfail(f"UV area {a.uv_area:.3f} < 0.45: {LOW_AREA[name]}")
