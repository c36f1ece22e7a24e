"""Several atlases in a real viewer: three.js (GLTFLoader, headless Chromium) shows a slab baked on
pages of 256² (one material per page) as it shows the same slab baked in one atlas: the same wood
at every pixel, so the pages join without a seam."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

import external as ext
from helpers import object_mask, psnr, woodbake_subprocess

pytestmark = pytest.mark.browser


def test_pages_render_as_one_atlas_does(tmp_path):
    src = tmp_path / "slab.glb"
    slab = trimesh.creation.box((2.0, 0.1, 1.2))
    slab.export(src)
    outs = {}
    for name, cap in (("paged", 256), ("one", 2048)):
        outs[name] = tmp_path / f"{name}.glb"
        r = woodbake_subprocess(src, "-o", outs[name], "--texel-density", 128, "--max-resolution", cap,
                                "--samples", "4", "--json", "-q")
        assert r.returncode == 0, r.stderr
        pages = json.loads(r.stdout)["texture"]["pages"]
        assert (pages >= 2) if name == "paged" else (pages == 1), pages
    cam = ext.Camera.framing(slab.bounds, direction=(0.35, 1.0, 0.55), orthographic=True)
    paged, one = (ext.render_in_browser(outs[k], size=256, camera=cam, filter="linear") for k in ("paged", "one"))
    mask = object_mask(one) & object_mask(paged)
    assert mask.mean() > 0.2
    assert psnr(paged / 255.0, one / 255.0, mask) >= 32.0
