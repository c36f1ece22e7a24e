"""The fast charts' xatlas packing runs in a forked child that never destroys its Atlas (xatlas's
destructor was seen to deadlock): same result as in-process, and a hung child is killed."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh

from bake.atlas import charts

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


def _charted():
    m = trimesh.creation.icosphere(3)
    v, f = np.asarray(m.vertices), np.asarray(m.faces, np.int64)
    chart, planar, nc, _ = charts.make_charts(v, f)
    _, cv = charts.chart_vertices(chart, f, len(v))
    return planar, chart, nc, cv


def test_isolated_packing_equals_in_process():
    args = (*_charted(), 512, 4)
    a = charts.pack_xatlas(*args)
    b = charts.pack_xatlas_isolated(*args)
    assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_a_hung_packing_child_is_killed(monkeypatch):
    monkeypatch.setattr(charts, "pack_xatlas", lambda *a, **k: time.sleep(60))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="did not answer"):
        charts.pack_xatlas_isolated(*_charted(), 512, 4, timeout=0.5)
    assert time.monotonic() - t0 < 10


def test_an_error_in_the_child_is_raised_here(monkeypatch):
    def boom(*a, **k):
        raise ValueError("bad charts")
    monkeypatch.setattr(charts, "pack_xatlas", boom)
    with pytest.raises(RuntimeError, match="ValueError: bad charts"):
        charts.pack_xatlas_isolated(*_charted(), 512, 4)
