"""End-grain discs: pith detection, measured ring shape, the tabulated-shape kernel, disc bakes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bake.specimen import disc
from bake.specimen import library as sp
from bake.pipeline import bake_file
from bake.options import BakeOptions
from bake.wood import model as wood
from bake.wood.model import WoodParams, evaluate
from helpers import ROOT, shared_path

PITHS = {"douglasfir_C08d_crosssection.jpeg": (974, 846),               # estimated (+-10 px) in SOURCES.md
         "urudendro_F02c_pinus_taeda_crosssection.jpg": (1204, 1264)}   # given by the data authors


def synthetic_disc(size=320, pith=(171.0, 150.0), stretch=lambda phi: 1 + 0.15 * np.cos(phi - 0.6)):
    """Rings at radius k(phi) * r_ring round `pith` (top-left px), with phi counter-clockwise (y up)."""
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    dx, dy = xx - pith[0], pith[1] - yy
    r, phi = np.hypot(dx, dy), np.arctan2(dy, dx)
    rm = r / stretch(phi)
    period = 9.0 + 0.02 * rm
    t = (rm / period) % 1.0
    lum = 0.55 + 0.3 * np.where(t < 0.75, t / 0.75 * 0.3, 1.0)
    lum = lum * (rm < 0.42 * size) + 0.95 * (rm >= 0.42 * size)
    img = np.stack([lum, lum * 0.8, lum * 0.6], axis=-1).astype(np.float32)
    return img


def test_synthetic_disc_pith_and_shape():
    pith = (171.0, 150.0)
    k_true = lambda phi: 1 + 0.15 * np.cos(phi - 0.6)   # noqa: E731
    img = synthetic_disc(pith=pith, stretch=k_true)
    x, y, _ = disc.detect_pith(img)
    assert math.hypot(x - pith[0], y - pith[1]) < 8.0   # strongly eccentric rings: normals miss the pith a little
    d = disc.prepare_disc(img, pith)
    phi = -np.pi + 2 * np.pi * np.arange(disc.SHAPE_ANGLES) / disc.SHAPE_ANGLES
    kt = k_true(phi)
    kt /= kt.mean()
    assert np.abs(d.k - kt).max() < 0.03, np.abs(d.k - kt).max()
    assert np.allclose(d.eta, 1 / d.k - 1, atol=1e-6)
    # the radial specimen is mirrored about its centre line
    assert np.allclose(d.pixels, d.pixels[:, ::-1])


def test_tabulated_shape_kernel_matches_reference():
    rng = np.random.default_rng(0)
    spec = rng.random((64, 96, 3)).astype(np.float32)
    eta = (0.1 * np.sin(np.linspace(-np.pi, np.pi, 360, endpoint=False) * 2 + 0.3)).astype(np.float32)
    pts = (rng.random((500, 3)) - 0.5) * np.array([80, 80, 60])
    ref = evaluate(pts, spec, 48.0, WoodParams("perturbed", ()), shape=eta)
    # the baker's compiled kernel (pass 1 + gather) on the same points
    got = wood.wood_points(pts.astype(np.float32), wood.prepare_specimen(spec), np.float32(48.0), 2, eta,
                           np.zeros(0, np.float32))
    assert np.abs(got - ref).max() < 1e-4
    # an asymmetric shape: the full angle is used (y and -y differ)
    a = evaluate(np.array([[20.0, 15.0, 0.0]]), spec, 48.0, WoodParams("perturbed", ()), shape=eta)
    b = evaluate(np.array([[20.0, -15.0, 0.0]]), spec, 48.0, WoodParams("perturbed", ()), shape=eta)
    assert not np.allclose(a, b)


@pytest.mark.parametrize("name", list(PITHS))
def test_pith_detected_on_disc_photos(name):
    px, _ = sp.read_image(shared_path("specimens", name))
    x, y, _ = disc.detect_pith(px)
    gx, gy = PITHS[name]
    assert math.hypot(x - gx, y - gy) < 15.0, (x, y)


def test_disc_photo_bakes(tmp_path):
    p = shared_path("specimens", "douglasfir_C08d_crosssection.jpeg")
    s = bake_file(ROOT / "examples" / "torus.obj", tmp_path / "d.obj",
                  BakeOptions(specimen=str(p), specimen_kind="disc", pith=(974.0, 846.0), resolution=32, samples=1))
    sd = s["specimen"]
    assert sd["kind"] == "disc" and sd["pith"] == [974.0, 846.0] and not sd["pith_detected"]
    assert sd["ring_shape"] == "measured" and sd["ring_stretch_range"][0] < 0.95 < 1.05 < sd["ring_stretch_range"][1]
    assert s["texture"]["covered_texels"] > 0
