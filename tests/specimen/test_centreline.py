"""Tests of centre line detection and lighting flattening (bake.specimen.centreline)."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import synthesized

from bake.specimen import procedural as synth
from bake.specimen.centreline import detect_centre_u, flatten_lighting, luminance

STYLES = sorted(synth.STYLES)
W, H = 256, 512


def _gradient(h: int, w: int) -> np.ndarray:
    v, u = np.mgrid[0:h, 0:w] + 0.5
    return (0.55 + 0.7 * u / w + 0.25 * v / h).astype(np.float32)


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("seed", [1, 2])
def test_detect_shifted_centre(style, seed):
    c = 0.4 * W
    cu, conf = detect_centre_u(synthesized(style, seed, W, H, c))
    assert abs(cu - c) < 2.0, cu
    assert conf > 0.8


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("c", [0.6 * W + 0.25, 0.5 * W, 0.33 * W])
def test_detect_other_centres(style, c):
    cu, _ = detect_centre_u(synthesized(style, 4, W, H, c))
    assert abs(cu - c) < 2.0, cu


@pytest.mark.parametrize("style", STYLES)
def test_detect_under_uneven_lighting(style):
    c = 0.4 * W
    lit = np.clip(synthesized(style, 1, W, H, c) * _gradient(H, W)[..., None], 0, 1)
    cu, conf = detect_centre_u(lit)
    assert abs(cu - c) < 2.0, cu
    assert conf > 0.6


def test_detect_uint8_and_grey():
    c = 0.42 * W
    img = synthesized("oak_twisted", 2, W, H, c)
    u8 = synth.to_uint8(img)
    assert abs(detect_centre_u(u8)[0] - c) < 2.0
    assert abs(detect_centre_u(luminance(img))[0] - c) < 2.0


def test_confidence_low_without_symmetry():
    rng = np.random.default_rng(0)
    noise = rng.random((H, W, 3)).astype(np.float32)
    _, conf = detect_centre_u(noise)
    assert conf < 0.3
    # a specimen with one half replaced by another specimen's half: much less symmetric
    a = np.array(synthesized("pine_straight", 1, W, H))
    b = synthesized("pine_straight", 2, W, H)
    a[:, W // 2 :] = b[:, W // 2 :]
    _, conf_mixed = detect_centre_u(a)
    _, conf_true = detect_centre_u(synthesized("pine_straight", 1, W, H))
    assert conf_mixed < conf_true - 0.2


def test_detect_rejects_bad_shape():
    with pytest.raises(ValueError):
        detect_centre_u(np.zeros((4,)))


@pytest.mark.parametrize("style,tol", [("pine_straight", 0.01), ("walnut_knotty", 0.04)])
def test_flatten_removes_linear_gradient(style, tol):
    img = synthesized(style, 1, W, H)
    g = _gradient(H, W)
    lit = img * g[..., None]
    sigma = W / 4
    flat_lit = flatten_lighting(lit, sigma)
    flat = flatten_lighting(img, sigma)
    assert flat_lit.shape == img.shape
    # the multiplicative gradient is divided out: the two results differ by a constant factor only
    ratio = luminance(flat_lit) / np.maximum(luminance(flat), 1e-6)
    # (walnut's strong dark-heart/pale-sap contrast biases a blurred estimate a little more)
    assert np.std(ratio) / np.mean(ratio) < tol
    # while the lit image itself was far from a constant multiple of the specimen
    raw = luminance(lit) / np.maximum(luminance(img), 1e-6)
    assert np.std(raw) / np.mean(raw) > 0.15
    # left/right quarters and top/bottom quarters come out equally bright (the specimen is symmetric)
    y = luminance(flat_lit)
    assert abs(y[:, : W // 4].mean() / y[:, -W // 4 :].mean() - 1) < 3 * tol
    ylit = luminance(lit)
    assert abs(ylit[:, : W // 4].mean() / ylit[:, -W // 4 :].mean() - 1) > 0.3


def test_flatten_keeps_detail_and_brightness():
    img = synthesized("ash_dense", 1, W, H)
    flat = flatten_lighting(img, W / 4)
    y0, y1 = luminance(img), luminance(flat)
    assert abs(y1.mean() - y0.mean()) < 0.01 * y0.mean()
    d0 = np.diff(y0, axis=1).ravel()
    d1 = np.diff(y1, axis=1).ravel()
    assert np.corrcoef(d0, d1)[0, 1] > 0.97


def test_flatten_exact_on_pure_gradient():
    g = _gradient(H, W)
    flat = flatten_lighting(g, 40.0)
    assert np.allclose(flat, g.mean(), rtol=1e-3)
