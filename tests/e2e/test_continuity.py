"""Continuity across UV seams and across touching parts, and determinism of a full-size bake.

Each continuity bound sits between what the correct bake measures and what the wrong variant the
bound exists to refuse measures (both stated beside it); the wrong variants are baked here too, so a
bound that stops deciding fails the test instead of passing silently.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import seam_rms, texture_lookup, torus, two_part_scene

from bake.pipeline import bake_file

from bake.options import BakeOptions


def _shape(tmp_path, shape):
    if shape == "box":
        m = trimesh.creation.box(extents=(1.0, 0.7, 0.5))
        m.unmerge_vertices()
    else:
        m = torus()
    path = tmp_path / f"{shape}.obj"
    m.export(path)
    return path


# seam RMS at 512², 4 samples, the rich specimen (texels ~0.7 specimen px, so the seams measure the
# bake, not aliasing; the default pine specimen gave 0.029 here, which is what made the old 0.03 bound
# trip on noise), default filter: correct (padding 4) and without gutters (padding 0), measured
# 2026-12-15: box 0.0013 vs 0.0163, torus 0.0011 vs 0.0106.
SEAM_BOUND = {"box": 0.004, "torus": 0.004}


@pytest.mark.parametrize("shape", ["box", "torus"])
def test_seams_continuous_and_bound_refuses_no_gutters(tmp_path, rich_specimen, shape):
    spec, uc = rich_specimen
    path = _shape(tmp_path, shape)
    values = {}
    for padding in (4, 0):
        out = tmp_path / f"{shape}_{padding}.glb"
        bake_file(path, out, BakeOptions(specimen=str(spec), centre_u=uc, resolution=512, samples=4,
                                         padding=padding, uv="unwrap"))
        values[padding] = seam_rms(out)
    print(f"seam rms {shape}: gutters {values[4]:.4f}, none {values[0]:.4f}")
    assert values[4] < SEAM_BOUND[shape], values
    assert values[0] > SEAM_BOUND[shape], values   # the bound still decides: a bake without gutters fails it


def part_step(out):
    """Mean |linear difference| of the two parts' lookups at 400 points of their shared face x = 0.5."""
    scene = trimesh.load(str(out), process=False)
    parts = {}
    for node in scene.graph.nodes_geometry:
        tf, gname = scene.graph[node]
        parts[node] = scene.geometry[gname].copy().apply_transform(tf)
    tex = np.asarray(next(iter(scene.geometry.values())).visual.material.baseColorTexture.convert("RGB"))
    rng = np.random.default_rng(3)
    pts = np.column_stack([np.full(400, 0.5), 2.0 + rng.uniform(-0.45, 0.45, 400), rng.uniform(-0.45, 0.45, 400)])
    cols = []
    for name in ("left", "right"):
        m = parts[name]
        tris = m.triangles
        uv = np.full((len(pts), 2), np.nan)
        for t in np.nonzero(np.all(np.abs(tris[:, :, 0] - 0.5) < 1e-6, axis=1))[0]:
            a, b, c = tris[t][:, 1:]
            d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
            p = pts[:, 1:]
            l1 = ((b[1] - c[1]) * (p[:, 0] - c[0]) + (c[0] - b[0]) * (p[:, 1] - c[1])) / d
            l2 = ((c[1] - a[1]) * (p[:, 0] - c[0]) + (a[0] - c[0]) * (p[:, 1] - c[1])) / d
            inside = (l1 >= 0) & (l2 >= 0) & (1 - l1 - l2 >= 0)
            uv[inside] = np.column_stack([l1, l2, 1 - l1 - l2])[inside] @ m.visual.uv[m.faces[t]]
        assert not np.isnan(uv).any(), name
        cols.append(texture_lookup(tex, uv))
    return float(np.abs(cols[0] - cols[1]).mean())


# mean step across the shared face at 256², 4 samples, rich specimen, measured 2026-12-15: one world
# placement (correct) 0.0013, --per-part (each part its own wood: the variant this bound refuses) 0.0215.
# (With the default pine specimen: 0.0214 vs 0.0414, aliasing noise, hence the rich specimen.)
PART_BOUND = 0.005


def test_touching_parts_continuous_and_bound_refuses_per_part(tmp_path, rich_specimen):
    spec, uc = rich_specimen
    src = two_part_scene(tmp_path / "two.glb")
    values = {}
    for per_part in (False, True):   # one log through both (--grain whole), or one per part
        out = tmp_path / f"out_{per_part}.glb"
        bake_file(src, out, BakeOptions(specimen=str(spec), centre_u=uc, resolution=256, samples=4, padding=4,
                                         grain="part" if per_part else "whole"))
        values[per_part] = part_step(out)
    print(f"part step: world {values[False]:.4f}, per-part {values[True]:.4f}")
    assert values[False] < PART_BOUND, values
    assert values[True] > PART_BOUND, values
