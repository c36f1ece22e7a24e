"""Eq. 7 both ways: C = 2 for an object twice the specimen cylinder; the rim zone the synthesis repeats.

Also image quilting along the grain (Efros and Freeman 2001), the enlargement the synthesis of
bake.specimen.synthesis replaced, kept here with its measures: it keeps the ring scale and hides its seams,
so the measures (ring frequency of the rim zone, seam steps) can tell a good extension from a bad one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from helpers import synthetic_specimen

from bake.specimen import library as sp
from bake.specimen.synthesis_rings import ring_frequency, stationary_rim
from bake.errors import WoodbakeError
from bake.specimen.scale import choose_scale, enlargement


# ----------------------------------------------------------------------------- image quilting

TOLERANCE = 0.10   # candidates within (1 + TOLERANCE) x the least overlap error are eligible


@dataclass
class Quilt:
    """An enlargement by quilting: the image and where its seams run (for `seam_ratio`)."""

    pixels: np.ndarray                  # (H', W', 3) float32, same row order as the input
    centre_u: float                     # centre line of the output, px
    radius_in: int                      # usable radius of the input (kept in the middle)
    radius_out: int
    vseams: list = field(default_factory=list)   # radial growth: (side, column offset of the overlap, cut (H,) int)
    hseams: list = field(default_factory=list)   # trunk growth: (row offset of the overlap in the output, cut (W,) int)
    source: tuple = (0, 0)              # radii [lo, hi) of the input the radial strips are cut from


def _min_cut(err: np.ndarray) -> np.ndarray:
    """Minimum-error path through err (L, ov) from the first to the last row, one column per row
    moving at most one column per step: returns the cut column (L,) int."""
    n, ov = err.shape
    cost = err.copy()
    back = np.zeros((n, ov), np.int8)
    for i in range(1, n):
        prev = cost[i - 1]
        left = np.concatenate([[np.inf], prev[:-1]])
        right = np.concatenate([prev[1:], [np.inf]])
        stack = np.stack([left, prev, right])
        k = np.argmin(stack, axis=0)
        cost[i] += stack[k, np.arange(ov)]
        back[i] = k - 1
    cut = np.empty(n, np.int64)
    cut[-1] = int(np.argmin(cost[-1]))
    for i in range(n - 1, 0, -1):
        cut[i - 1] = cut[i] + back[i, cut[i]]
    return cut


def _cut_mask(cut: np.ndarray, ov: int, feather: int = 3) -> np.ndarray:
    """Weight (L, ov) of the new strip: 0 left of the cut, 1 right of it, feathered over `feather` px."""
    from scipy import ndimage

    j = np.arange(ov)[None, :]
    m = (j >= cut[:, None]).astype(np.float32)
    m = ndimage.uniform_filter1d(m, feather, axis=1, mode="nearest")
    m[:, 0] = 0.0
    m[:, -1] = 1.0
    return m


def _choose(errors: np.ndarray, rng: np.random.Generator) -> int:
    best = errors.min()
    ok = np.nonzero(errors <= best * (1.0 + TOLERANCE) + 1e-12)[0]
    return int(rng.choice(ok))


def quilt_enlarge(pixels: np.ndarray, centre_u: float, factor: float, seed: int = 0,
                       max_pixels: int | None = None) -> Quilt:
    """Extend a radial specimen (H, W, 3) with centre line `centre_u` by `factor` in radius and height by
    image quilting. Radius: the half profiles right of the centre line and left of it (mirrored) grow
    outward by strips as tall as the specimen cut from the rim zone of either half (`stationary_rim`),
    chosen among the candidates whose overlap with *both* halves is within TOLERANCE of the least
    squared error (seeded) and joined to each along its own minimum-error cut (both halves get the
    same strip, so the extension stays mirrored about the centre line, as eq. 1 needs). Trunk: the
    widened image grows along v, alternately at the top and the bottom, by strips as wide as the
    image from other heights, chosen the same way. Radial cuts are feathered over 3 px, cuts across
    the trunk over half the overlap; the original stays in the middle."""
    img = np.asarray(pixels, np.float32)
    h, w = img.shape[:2]
    uc = int(round(centre_u))
    r_in = min(uc, w - uc)
    if r_in < 16 or h < 16:
        raise WoodbakeError(f"the specimen's usable radius ({r_in} px) or height ({h} px) is too small to synthesise "
                            "from: use --enlarge bspline")
    r_out = int(math.ceil(factor * r_in))
    h_out = int(math.ceil(factor * h))
    if max_pixels and 2 * r_out * h_out > max_pixels:
        raise WoodbakeError(f"the object needs the specimen synthesised {factor:.1f}x to {2 * r_out}x{h_out} px, more "
                            "than memory allows: pass --specimen-width W large enough, or a bigger specimen")
    rng = np.random.default_rng(seed)
    right = img[:, uc:uc + r_in]
    left = img[:, uc - r_in:uc][:, ::-1]
    lo = stationary_rim(right, left)
    zone = r_in - lo
    bw = int(np.clip(min(r_in // 4, zone // 2), 8, 96))
    q = Quilt(np.empty(0), 0.0, r_in, r_out)
    q.source = (lo, r_in)

    # 1. radius: full-height strips from the stationary rim zone of either half profile
    ov = max(4, bw // 2)
    starts = np.arange(lo, r_in - bw - ov + 1, 1)
    if starts.size == 0:
        starts = np.array([max(0, r_in - bw - ov)])
    sources = (right, left)
    lum = lambda a: a @ np.array([0.2126, 0.7152, 0.0722], np.float32)   # noqa: E731
    src_l = [lum(s) for s in sources]
    last = -10 ** 9
    while right.shape[1] < r_out:
        n = right.shape[1]
        tgt = [lum(right[:, n - ov:]), lum(left[:, n - ov:])]
        errs = []
        for sl in src_l:
            for a in starts:
                patch = sl[:, a:a + ov]
                errs.append(float(((tgt[0] - patch) ** 2).sum() + ((tgt[1] - patch) ** 2).sum()))
        errs = np.array(errs)
        near = np.abs(np.tile(starts, 2) - last) < bw // 2      # no verbatim copying of the last strip
        if not near.all():
            errs[near] = np.inf
        k = _choose(errs, rng)
        last = int(starts[k % starts.size])
        src = sources[k // starts.size]
        a = int(starts[k % starts.size])
        strip = src[:, a:a + ov + bw]
        grown = []
        for side, canvas in enumerate((right, left)):
            e = ((canvas[:, n - ov:] - strip[:, :ov]) ** 2).sum(axis=2)
            cut = _min_cut(e)
            m = _cut_mask(cut, ov)[..., None]
            blend = canvas[:, n - ov:] * (1 - m) + strip[:, :ov] * m
            grown.append(np.concatenate([canvas[:, :n - ov], blend, strip[:, ov:]], axis=1))
            q.vseams.append((side, n - ov, cut))
        right, left = grown
    right = right[:, :r_out]
    left = left[:, :r_out]
    wide = np.concatenate([left[:, ::-1], right], axis=1)     # centre line at r_out; the original middle

    # 2. trunk: full-width strips from other heights, alternately on top and at the bottom
    bh = int(np.clip(h // 4, 8, 128))
    ovh = max(6, bh // 2)
    fv = max(3, ovh // 2) | 1          # along the grain a wide feather is invisible
    w2 = wide.shape[1]
    rows = np.arange(0, h - bh - ovh + 1, max(1, h // 256))
    canvas = wide
    lw = lum(wide)
    top = True
    while canvas.shape[0] < h_out:
        n = canvas.shape[0]
        cl = lum(canvas)
        if top:   # new strip above the last rows
            tgt = cl[n - ovh:]
            errs = np.array([float(((tgt - lw[b:b + ovh]) ** 2).sum()) for b in rows])
            b = int(rows[_choose(errs, rng)])
            strip = wide[b:b + ovh + bh]
            e = ((canvas[n - ovh:] - strip[:ovh]) ** 2).sum(axis=2)
            cut = _min_cut(e.T)
            m = _cut_mask(cut, ovh, fv).T[..., None]
            blend = canvas[n - ovh:] * (1 - m) + strip[:ovh] * m
            canvas = np.concatenate([canvas[:n - ovh], blend, strip[ovh:]], axis=0)
            q.hseams.append((n - ovh, cut, "top"))
        else:     # new strip below the first rows
            tgt = cl[:ovh]
            errs = np.array([float(((tgt - lw[b + bh:b + bh + ovh]) ** 2).sum()) for b in rows])
            b = int(rows[_choose(errs, rng)])
            strip = wide[b:b + bh + ovh]
            e = ((canvas[:ovh] - strip[bh:]) ** 2).sum(axis=2)
            cut = _min_cut(e.T)
            m = _cut_mask(cut, ovh, fv).T[..., None]       # weight of the existing canvas above the cut
            blend = strip[bh:] * (1 - m) + canvas[:ovh] * m
            canvas = np.concatenate([strip[:bh], blend, canvas[ovh:]], axis=0)
            q.hseams = [(r + bh, c, s) for r, c, s in q.hseams]
            q.hseams.append((bh, cut, "bottom"))
        top = not top
    extra = canvas.shape[0] - h_out
    cb = extra // 2
    canvas = canvas[cb:cb + h_out]
    q.hseams = [(r - cb, c, s) for r, c, s in q.hseams if 0 <= r - cb and r - cb + ovh <= h_out]
    q.pixels = np.ascontiguousarray(canvas, np.float32)
    q.centre_u = float(r_out)
    assert w2 == 2 * r_out
    return q


def seam_ratio(q: Quilt, near: tuple[int, int] = (3, 8)) -> tuple[float, float]:
    """(vertical seams, horizontal seams): mean |luminance step| across the seam lines divided by the
    mean step across the same direction in the interior beside them (the same rows / columns, 3-8 px
    either side of the cut: the same wood), 1 = invisible, a hard seam >> 1."""
    lum = np.asarray(q.pixels, np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    dx = np.abs(np.diff(lum, axis=1))
    dy = np.abs(np.diff(lum, axis=0))
    r_out = int(q.centre_u)
    offs = np.array([o for o in range(near[0], near[1] + 1)] + [-o for o in range(near[0], near[1] + 1)])

    def ratio(d, idx, line):      # d: steps along the seam's normal; line (L,) positions; idx (L,) along
        at = d[idx, np.clip(line, 0, d.shape[1] - 1)].mean()
        beside = np.mean([d[idx, np.clip(line + o, 0, d.shape[1] - 1)].mean() for o in offs])
        return at / max(beside, 1e-12)

    vals = []
    for side, off, cut in q.vseams:
        rows = np.arange(min(lum.shape[0], len(cut)))
        # right half: radius off + cut is the first new pixel, at column r_out + off + cut; left half
        # mirrored: radius ri at column r_out - 1 - ri
        col = (r_out + off + cut - 1) if side == 0 else (r_out - 1 - (off + cut))
        vals.append(ratio(dx, rows, col[: rows.size]))
    hv = []
    for off, cut, _ in q.hseams:
        cols = np.arange(min(len(cut), dy.shape[1]))
        hv.append(ratio(dy.T, cols, off + cut[cols] - 1))
    return (float(np.mean(vals)) if vals else 1.0), (float(np.mean(hv)) if hv else 1.0)


# ----------------------------------------------------------------------------- tests


def test_twice_as_wide_gets_c_2():
    spec = synthetic_specimen(w=256, h=512)
    ang = np.linspace(0, 2 * np.pi, 64)
    # a cylinder of radius 2 units, height 1, at 128 px per unit: 256 px, twice the 128 px specimen radius
    pts = np.column_stack([2 * np.cos(ang), 2 * np.sin(ang), np.linspace(-0.5, 0.5, 64)])
    s, src, radius, half_h = choose_scale(pts, spec, specimen_width=2.0)
    assert src == "specimen-width" and s == pytest.approx(128.0)
    c = enlargement(spec, s, radius, half_h)
    assert c == pytest.approx(2.0, rel=0.01)
    for method in ("bspline", "synthesize"):
        e = sp.enlarge_bspline(spec, c) if method == "bspline" else sp.enlarge_synthesize(spec, c)
        assert e.enlarge_method == method and e.enlarge == pytest.approx(2.0, rel=0.01)
        assert e.usable_radius >= radius * s - 1 and e.height >= 2 * half_h * s - 1


@pytest.mark.parametrize("style", ["pine_straight", "ash_dense", "oak_twisted", "walnut_knotty"])
def test_synthesis_keeps_ring_frequency_and_hides_seams(style):
    """A bundled specimen enlarged 2x: the extension (radius r..2r) has the rim's rings (the ring
    frequency of the specimen's rim zone, outside its heartwood boundary, within 10 %), seam lines
    no steeper than the wood beside them, and stays mirrored about the centre line."""
    spec = sp.load(style)           # the bundled specimen itself (1024 x 2048)
    q = quilt_enlarge(spec.pixels, spec.uc, 2.0, seed=1)
    r, cu = q.radius_in, int(q.centre_u)
    assert q.pixels.shape[1] == 2 * q.radius_out and q.radius_out >= 2 * r
    lo, hi = q.source
    assert r // 2 <= lo <= r - 24 and hi == r
    src = spec.pixels[:, int(spec.uc) + lo:int(spec.uc) + hi]            # the specimen's rim zone
    ext = q.pixels[:, cu + r:cu + 2 * r]                                  # the synthesised extension
    hp = max(8.0, src.shape[1] / 8)                                        # the same band for both
    f_src = ring_frequency(src, highpass_px=hp)
    f_ext = ring_frequency(ext, highpass_px=hp)
    assert abs(f_ext - f_src) / f_src < 0.10, (f_src, f_ext)
    v, h = seam_ratio(q)
    assert v < 1.35 and h < 1.35, (v, h)
    # the extension stays mirrored about the centre line
    ext_l = q.pixels[:, cu - 2 * r:cu - r][:, ::-1]
    assert np.abs(ext_l - ext).mean() < 0.05 * ext.mean()


def test_same_seed_same_synthesis():
    spec = synthetic_specimen(w=256, h=256)
    a = quilt_enlarge(spec.pixels, spec.uc, 1.5, seed=4).pixels
    b = quilt_enlarge(spec.pixels, spec.uc, 1.5, seed=4).pixels
    assert np.array_equal(a, b)


def test_rim_zone_stops_at_the_heartwood_boundary():
    """stationary_rim: with a sharp colour change at 0.8 r the strips' source starts outside it."""
    rng = np.random.default_rng(0)
    h, r = 64, 200
    radius = np.arange(r)[None, :, None]
    rings = 0.05 * np.sin(2 * np.pi * radius / 9.0)
    base = np.where(radius < 160, 0.1, 0.5)
    half = (base + rings + 0.01 * rng.standard_normal((h, r, 1))).repeat(3, axis=2).astype(np.float32)
    lo = stationary_rim(half, half)
    assert 160 <= lo <= 170, lo
    flat = (0.3 + rings + 0.01 * rng.standard_normal((h, r, 1))).repeat(3, axis=2).astype(np.float32)
    assert stationary_rim(flat, flat) == r // 2       # no boundary: the outer half
