"""How the fast charts are laid out for packing: a chart turned to its smallest box (a square is not
packed as a diamond), charts turned a quarter where xatlas would swap u and v (true rotations, no
mirror), and long charts split, so the packing fills the square."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from test_charts import _mesh

from bake.atlas import charts as charts_mod
from bake.atlas import pack
from bake.atlas import unwrap as unwrap_mod
from bake.atlas.stretch import uv_areas
from bake.mesh import load as mesh_mod


def _signed(uv):
    """Twice the signed area of each UV triangle (F, 3, 2)."""
    return ((uv[:, 1, 0] - uv[:, 0, 0]) * (uv[:, 2, 1] - uv[:, 0, 1])
            - (uv[:, 2, 0] - uv[:, 0, 0]) * (uv[:, 1, 1] - uv[:, 0, 1]))


def _pair_distances(uv):
    """All corner-to-corner distances of one chart's corners (F, 3, 2)."""
    p = uv.reshape(-1, 2)
    return np.linalg.norm(p[:, None] - p[None], axis=-1)


def test_square_chart_turns_to_its_box():
    """A two-triangle square seen along its diagonal (its principal axis) fills half its box; turned to
    its smallest box it fills all of it, with the same triangles (no mirror, no scale)."""
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) @ np.array([[c, s], [-s, c]])
    uv = sq[np.array([[0, 1, 2], [0, 2, 3]])]
    chart = np.zeros(2, np.int64)
    assert np.prod(charts_mod.chart_boxes(uv, chart, 1)[0]) == pytest.approx(2.0)
    out = charts_mod.orient_boxes(uv, chart, 1)
    assert np.prod(charts_mod.chart_boxes(out, chart, 1)[0]) == pytest.approx(1.0)
    assert np.allclose(_signed(out), _signed(uv))
    assert np.allclose(_pair_distances(out), _pair_distances(uv))


def _strips(n=24, length=10.0, width=0.6):
    """n separate flat strips, each length x width, two triangles: n equal long charts."""
    v, f = [], []
    for i in range(n):
        y = 2.0 * i
        v += [(0, y, 0), (length, y, 0), (length, y + width, 0), (0, y + width, 0)]
        f += [(4 * i, 4 * i + 1, 4 * i + 2), (4 * i, 4 * i + 2, 4 * i + 3)]
    return np.array(v, float), np.array(f, np.int64)


def test_turned_packing_fills_more_and_mirrors_nothing():
    """Without turning, xatlas stacks equal long charts into one column (a strip of the square); with
    the quarter turns it lays them both ways. Every chart stays rigid and unmirrored."""
    v, f = _strips()
    chart, planar, nc, _ = charts_mod.make_charts(v, f)
    assert nc == 24
    _, cv = pack.chart_vertices(chart, f, len(v))
    flat = pack.pack_xatlas(planar, chart, nc, cv, 512, 2, rotate=False)[0]
    turned = pack.pack_xatlas(planar, chart, nc, cv, 512, 2, rotate=True)[0]
    assert uv_areas(turned).sum() > 1.5 * uv_areas(flat).sum()
    assert np.all(_signed(turned) > 0)
    for c in range(nc):
        sel = chart == c
        d0, d1 = _pair_distances(planar[sel]), _pair_distances(turned[sel])
        k = d1.max() / d0.max()
        assert np.allclose(d1, d0 * k, atol=1e-6 * d1.max())


def _pole(sections=48, rings=60, height=30.0):
    """An open tube of radius 1, `height` long, in `rings` rows of quads: its wall charts are long."""
    t = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    z = np.linspace(0, height, rings + 1)
    v = np.array([(np.cos(a), np.sin(a), h) for h in z for a in t])
    f = []
    for r in range(rings):
        for i in range(sections):
            a, b = r * sections + i, r * sections + (i + 1) % sections
            f += [(a, b, b + sections), (a, b + sections, a + sections)]
    return trimesh.Trimesh(v, np.array(f), process=False)


def test_long_charts_are_split_to_the_side():
    """split_long leaves no chart longer than the side asked for, and the split charts are still
    verified (positive triangles, each chart its own projection)."""
    v, f = unwrap_mod._welded(_mesh(_pole(), "pole"))
    cg = charts_mod.charting_of(v, f)
    chart, planar, nc, _ = charts_mod.make_charts(v, f, cg=cg)
    side = 5.0
    assert charts_mod.chart_boxes(planar, chart, nc)[:, 0].max() > side
    c2, p2, n2, splits = charts_mod.split_long(cg, chart, planar, nc, side)
    long = charts_mod.chart_boxes(p2, c2, n2)[:, 0] > side
    assert n2 > nc and splits > 0
    assert not long.any()
    assert np.all(uv_areas(p2) > 0)


def test_long_pole_covers_the_square():
    """A long tube (its wall charts longer than the square's side at the packing's fill) unwraps to UV
    area >= 0.45 with stretch p95 <= 1.35: its wall charts are split and turned."""
    m = mesh_mod.check(_mesh(_pole(), "pole"))
    a = unwrap_mod.unwrap(m, 512, 2, charts="fast")
    assert a.charting == "fast" and a.notes == ()
    assert a.uv_area >= 0.45, a.uv_area
    assert a.stretch_p95 <= 1.35, a.stretch_p95


def test_long_share_is_the_long_charts_share_of_the_area():
    """long_share: a 10 x 1 strip (area 10) beside a 5 x 5 square (area 25): longer than 6 is the
    strip alone, 10 / 35 of the area; longer than 4 both; longer than 11 neither."""
    def rect(x0, y0, w, h):
        a, b, c, d = (x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)
        return [(a, b, c), (a, c, d)]
    planar = np.array(rect(0, 0, 10, 1) + rect(0, 3, 5, 5), float)
    chart = np.array([0, 0, 1, 1])
    assert unwrap_mod.long_share(chart, planar, 2, 6.0) == pytest.approx(10 / 35)
    assert unwrap_mod.long_share(chart, planar, 2, 4.0) == pytest.approx(1.0)
    assert unwrap_mod.long_share(chart, planar, 2, 11.0) == 0.0
