"""Push-pull padding of empty texels: covered texels untouched, empty ones a convex mix of the covered
colours taken in linear light, a lone colour spread everywhere."""

from __future__ import annotations

import numpy as np

from bake.colour import linear_to_srgb8, srgb_to_linear
from bake.texture.pad import fill_empty


def test_one_covered_colour_fills_everything_and_covered_texels_stay():
    rgb = np.zeros((64, 64, 3), np.uint8)
    mask = np.zeros((64, 64), np.uint8)
    rgb[10:14, 40:45] = (200, 90, 30)
    mask[10:14, 40:45] = 1
    out = fill_empty(rgb, mask)
    assert (out == np.array([200, 90, 30], np.uint8)).all()
    assert (rgb[mask == 0] == 0).all()          # not in place: the input is unchanged


def test_empty_texels_are_convex_mixes_in_linear_light():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (128, 128, 3), dtype=np.uint8)
    mask = (rng.random((128, 128)) < 0.05).astype(np.uint8)
    out = fill_empty(rgb, mask)
    covered = mask == 1
    assert (out[covered] == rgb[covered]).all()
    lo, hi = rgb[covered].min(axis=0), rgb[covered].max(axis=0)
    assert (out[~covered] >= lo).all() and (out[~covered] <= hi).all()


def test_between_black_and_white_the_mix_is_linear_not_srgb():
    """Two covered texels, black and white, the same distance from an empty one: the fill is the
    sRGB encoding of linear 0.5 (188), not sRGB 128 (what averaging the codes would give)."""
    rgb = np.zeros((2, 4, 3), np.uint8)
    mask = np.zeros((2, 4), np.uint8)
    mask[:, 0] = mask[:, 3] = 1            # black covered at x = 0, white at x = 3, x = 1, 2 empty
    rgb[:, 3] = 255
    out = fill_empty(rgb, mask)
    want = int(linear_to_srgb8(np.float32(0.5)))
    mid = out[:, 1:3].astype(int)
    assert abs(mid.mean() - want) < abs(mid.mean() - 128), (mid, want)
    lin = srgb_to_linear(out[:, 1:3] / 255.0)
    assert 0.2 < lin.mean() < 0.8


def test_the_fill_does_not_depend_on_the_thread_count(monkeypatch):
    """Small levels run on one thread (bake.texture.pad.SERIAL_TEXELS), big ones on numba's threads:
    the same bytes either way."""
    import bake.texture.pad as pad

    rng = np.random.default_rng(7)
    rgb = rng.integers(0, 256, (300, 300, 3), dtype=np.uint8)
    mask = (rng.random((300, 300)) < 0.2).astype(np.uint8)
    monkeypatch.setattr(pad, "SERIAL_TEXELS", 1 << 40)
    serial = pad.fill_empty(rgb, mask)
    monkeypatch.setattr(pad, "SERIAL_TEXELS", -1)
    parallel = pad.fill_empty(rgb, mask)
    assert np.array_equal(serial, parallel) and not np.array_equal(serial, rgb)
