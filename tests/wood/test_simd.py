"""The bake's vector taps (bake.wood.simd through wood.model.gather_points) against the scalar taps they
replace, bit for bit, and against the contract's lookup tex(u, v) (tests/contract.py)."""

from __future__ import annotations

import numpy as np
import pytest

from contract import tex

from numba import njit

from bake.wood.model import (MODE_BLEND, MODE_REVOLVE, batch_buffers, gather_points, latewood_sample,
                             prepare_specimen, wood_gather_one)
from bake.wood.simd import sum4


@njit
def _sum4(col, s0, s1):
    return sum4(col, s0, s1)


def _lookups(rng, n, w, h):
    """u1, u2, v, wt over and beyond the specimen (the clamps), on pixel centres and edges, and NaN."""
    u1 = rng.uniform(-3, w + 3, n).astype(np.float32)
    u2 = rng.uniform(-3, w + 3, n).astype(np.float32)
    v = rng.uniform(-3, h + 3, n).astype(np.float32)
    wt = rng.uniform(0, 1, n).astype(np.float32)
    u1[:50] = np.arange(50, dtype=np.float32) * 0.5     # on centres and edges
    v[50:100] = np.float32(h) + 0.5                      # the top row's clamp
    u2[100:110] = np.nan
    v[110:120] = np.nan
    return u1, u2, v, wt


@pytest.mark.parametrize("mode", [MODE_REVOLVE, MODE_BLEND])
def test_vector_taps_equal_scalar_taps_bit_for_bit(mode):
    """gather_points' four lanes are wood_gather_one's rgb and latewood_sample's L (channel 3), exactly."""
    rng = np.random.default_rng(3)
    h, w = 61, 47
    spec4 = prepare_specimen(rng.uniform(0, 1, (h, w, 3)).astype(np.float32))
    spec4[..., 3] = rng.uniform(0, 1, spec4.shape[:2])   # channel 3 as the PBR pass fills it (L)
    n = 20000
    b = batch_buffers(n)
    b.u1[:], b.u2[:], b.v[:], b.wt[:] = _lookups(rng, n, w, h)
    col = np.full((n, 4), -1.0, np.float32)
    gather_points(spec4, mode, b, 7, n, col)
    assert (col[:7] == -1.0).all()                       # only the range asked for is written
    for s in range(7, n):
        want = wood_gather_one(spec4, mode, b.u1[s], b.u2[s], b.v[s], b.wt[s])
        lw = latewood_sample(spec4, mode, b.u1[s], b.u2[s], b.v[s], b.wt[s])[0]
        assert np.array_equal(col[s], np.array([*want, lw], np.float32), equal_nan=True), s


def test_vector_taps_are_the_contract_bilinear_lookup():
    """eq. 3 from the contract's own bilinear lookup of the specimen (float64), within float32 rounding."""
    rng = np.random.default_rng(4)
    h, w = 40, 33
    spec = rng.uniform(0, 1, (h, w, 3)).astype(np.float32)
    n = 5000
    b = batch_buffers(n)
    u1, u2, v, wt = _lookups(rng, n, w, h)
    u1, u2, v = u1[200:], u2[200:], v[200:]              # no NaN here: the contract does not define it
    wt = wt[200:]
    m = len(u1)
    b.u1[:m], b.u2[:m], b.v[:m], b.wt[:m] = u1, u2, v, wt
    col = np.empty((n, 4), np.float32)
    gather_points(prepare_specimen(spec), MODE_BLEND, b, 0, m, col)
    s64 = spec.astype(np.float64)
    want = (tex(s64, u1.astype(np.float64), v.astype(np.float64)) * wt[:, None]
            + tex(s64, u2.astype(np.float64), v.astype(np.float64)) * (1 - wt[:, None]))
    assert np.abs(col[:m, :3] - want).max() < 2e-6
    assert (col[:m, 3] == 0).all()                       # colour alone: channel 3 of the specimen is 0


def test_lane_sums_add_in_order():
    """sum4 is each column's float32 sum taken in row order (the scalar loop's): values of very different
    sizes make another order give other bits."""
    rng = np.random.default_rng(6)
    col = (rng.uniform(-1, 1, (200, 4)) * 10.0 ** rng.integers(-6, 6, (200, 4))).astype(np.float32)
    for s0, s1 in [(0, 200), (3, 19), (50, 51), (7, 7)]:
        want = [np.float32(0.0)] * 4
        for s in range(s0, s1):
            want = [np.float32(w + c) for w, c in zip(want, col[s])]
        assert np.array_equal(np.array(_sum4(col, s0, s1), np.float32), np.array(want, np.float32)), (s0, s1)
    assert not np.array_equal(np.array(_sum4(col, 0, 200), np.float32),
                              col[::-1].sum(axis=0, dtype=np.float32))   # the order is what is tested
