"""The fast charts' xatlas packing runs in a forked child that never destroys its Atlas (xatlas's
destructor was seen to deadlock): same result as in-process, and a hung child is killed."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh

from bake.atlas import charts, pack

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


def _charted():
    m = trimesh.creation.icosphere(3)
    v, f = np.asarray(m.vertices), np.asarray(m.faces, np.int64)
    chart, planar, nc, _ = charts.make_charts(v, f)
    _, cv = pack.chart_vertices(chart, f, len(v))
    return planar, chart, nc, cv


def test_isolated_packing_equals_in_process():
    args = (*_charted(), 512, 4)
    a = pack.pack_xatlas(*args)
    b = pack.pack_xatlas_isolated(*args)
    assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_a_hung_packing_child_is_killed(monkeypatch):
    monkeypatch.setattr(pack, "pack_xatlas", lambda *a, **k: time.sleep(60))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="did not answer"):
        pack.pack_xatlas_isolated(*_charted(), 512, 4, timeout=0.5)
    assert time.monotonic() - t0 < 10


def test_an_error_in_the_child_is_raised_here(monkeypatch):
    def boom(*a, **k):
        raise ValueError("bad charts")
    monkeypatch.setattr(pack, "pack_xatlas", boom)
    with pytest.raises(RuntimeError, match="ValueError: bad charts"):
        pack.pack_xatlas_isolated(*_charted(), 512, 4)


@pytest.fixture(params=["one child", "a child per fill"])
def children(request, monkeypatch):
    """pack_xatlas_best both ways: a small mesh's packings in one child, or one child per packing."""
    monkeypatch.setattr(pack, "ONE_CHILD_FACES", 1 << 30 if request.param == "one child" else 0)
    return request.param


def test_best_of_parallel_packings_is_the_largest_uv_area(children):
    """pack_xatlas_best = the in-process packing (per fill) with the largest UV area, first on ties."""
    args = (*_charted(), 512, 4)
    fills = (0.35, 0.45, 0.55)
    single = [pack.pack_xatlas(*args, fill=f) for f in fills]
    areas = [pack._uv_area(s[0]) for s in single]
    best = pack.pack_xatlas_best(*args, fills=fills)
    want = single[int(np.argmax(areas))]
    assert np.array_equal(best[0], want[0]) and best[1:] == want[1:]


def test_best_packing_survives_a_failing_or_hung_child(monkeypatch, children):
    real = pack.pack_xatlas
    args = (*_charted(), 512, 4)

    def flaky(*a, fill=0.45, **k):
        if fill == 0.5:
            raise ValueError("boom")
        if fill == 0.55:
            time.sleep(60)
        return real(*a, fill=fill, **k)
    monkeypatch.setattr(pack, "pack_xatlas", flaky)
    t0 = time.monotonic()
    got = pack.pack_xatlas_best(*args, fills=(0.5, 0.45, 0.55), timeout=3)
    assert time.monotonic() - t0 < 20   # one child: its timeout, then a child per fill and their timeout
    want = real(*args, fill=0.45)
    assert np.array_equal(got[0], want[0])


def test_run_forked_order_and_errors():
    from bake.atlas.forked import run_forked

    def fail():
        raise KeyError("x")
    out = run_forked([(pow, (2, 10), {}), (fail, (), {}), (sorted, ([3, 1, 2],), {})], timeout=20)
    assert out[0] == ("ok", 1024) and out[1][0] == "error" and "KeyError" in out[1][1] and out[2] == ("ok", [1, 2, 3])
