"""A full-size bake (2048², 16 samples: 256 tiles, so threads and tile order do vary) gives the same
texture whatever `--jobs` and numba's thread count."""

from __future__ import annotations

import shutil

import numba
import numpy as np
import trimesh

from helpers import load_baked

from bake import bake_batch
from bake.pipeline import bake_file
from bake.options import BakeOptions

OPTS = dict(resolution=2048, samples=16, tilt=7.0, spin=20.0, offset=(0.05, -0.03))


def test_2048_16_identical_across_jobs_and_threads(tmp_path):
    src = tmp_path / "a.obj"
    trimesh.creation.icosphere(3).export(src)
    shutil.copy(src, tmp_path / "b.obj")
    opts = BakeOptions(**OPTS)
    textures = {}
    most = min(2, numba.config.NUMBA_NUM_THREADS)
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, most}):
            numba.set_num_threads(threads)
            out = tmp_path / f"t{threads}.glb"
            summary = bake_file(src, out, opts)
            textures[f"in-process, {threads} thread(s)"] = load_baked(out)[1]
    finally:
        numba.set_num_threads(before)
    # --jobs 2 over two assets: two spawn workers, each with max(1, cores // 2) threads
    report = bake_batch([src, tmp_path / "b.obj"], tmp_path / "jobs2", opts, jobs=2)
    assert report["totals"]["ok"], report
    for rec in report["assets"]:
        textures[f"--jobs 2 ({rec['input']}, {report['threads_per_job']} thread(s))"] = load_baked(rec["outputs"][0])[1]
    report1 = bake_batch([src], tmp_path / "jobs1", opts, jobs=1)
    textures["--jobs 1"] = load_baked(report1["assets"][0]["outputs"][0])[1]
    assert summary["texture"]["covered_texels"] > 1_000_000          # many of the 256 tiles hold wood
    first_key, first = next(iter(textures.items()))
    assert first.shape == (2048, 2048, 3) and first.std() > 5
    for key, tex in textures.items():
        assert np.array_equal(tex, first), (key, first_key, int((tex != first).any(axis=2).sum()))
