"""Eq. 6 placement written out directly, the axis choice, and the seeded per-asset draw."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bake.wood.placement import Placement, auto_axis, draw_placement


def test_placement_is_eq6_rotate_then_translate_then_scale():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(50, 3))
    c, off, tilt, spin, s = (0.3, -0.2, 0.5), (0.1, -0.4), 17.0, -35.0, 123.0
    got = Placement(c, "z", off, tilt, spin, s).apply(p)
    t, a = math.radians(tilt), math.radians(spin)
    rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    want = s * ((p - c) @ (rz @ rx).T + [off[0], off[1], 0.0])
    assert np.allclose(got, want)


@pytest.mark.parametrize("axis,perm", [("z", (0, 1, 2)), ("x", (1, 2, 0)), ("y", (2, 0, 1))])
def test_the_chosen_axis_becomes_texture_z(axis, perm):
    p = np.array([[1.0, 2.0, 3.0]])
    got = Placement((0, 0, 0), axis).apply(p)[0]
    assert np.allclose(got, p[0, list(perm)])
    assert got[2] == p[0, "xyz".index(axis)]


def test_auto_axis_is_the_longest_extent():
    assert auto_axis(np.array([[0, 0, 0], [1, 5, 2]])) == "y"
    assert auto_axis(np.array([[-4, 0, 0], [4, 1, 2]])) == "x"


def test_drawn_placement_is_seeded_bounded_and_differs_by_asset():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(200, 3))
    a = draw_placement(7, "chair.obj", v, (0, 0, 0), "z", max_offset=0.25, max_tilt=10)
    assert a == draw_placement(7, "chair.obj", v, (0, 0, 0), "z", max_offset=0.25, max_tilt=10)
    b = draw_placement(7, "table.obj", v, (0, 0, 0), "z", max_offset=0.25, max_tilt=10)
    c = draw_placement(8, "chair.obj", v, (0, 0, 0), "z", max_offset=0.25, max_tilt=10)
    assert a != b and a != c
    for d in (a, b, c):
        assert abs(d["drawn"]["tilt"]) <= 10 and -180 <= d["drawn"]["spin"] < 180
        assert math.hypot(*d["drawn"]["offset"]) <= 0.25 * d["bounding_radius"] + 1e-12
    base = draw_placement(7, "chair.obj", v, (0, 0, 0), "z", offset=(1.0, 2.0), tilt=5.0, spin=3.0)
    assert base["tilt"] == pytest.approx(5.0 + base["drawn"]["tilt"])
    assert base["offset"][0] == pytest.approx(1.0 + base["drawn"]["offset"][0])
