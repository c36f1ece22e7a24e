"""Eq. 7 by texture synthesis: extend a radial specimen to the size an object needs, ring scale kept.

The paper enlarges a too-small specimen by interpolation (rings grow with it: `specimen.enlarge_bspline`).
This is the other way: image quilting (Efros and Freeman 2001) along the grain, so the rings keep
their width in pixels and the object simply sees more of the log.

1. **Radius.** The half profiles right of the centre line and left of it (mirrored, so the radius
   grows to the right in both) are grown outward by strips as tall as the specimen: each new strip
   is cut from the stationary rim zone of either half profile (`stationary_rim`: outside the
   heartwood/sapwood boundary and within the outer half, so the extension has the rim's colour
   and ring spacing and repeats no boundary as a band),
   chosen among the candidates whose overlap with *both* current halves is within 10 % of the
   least squared error (seeded choice), and joined to each half along its own minimum-error
   vertical cut through the overlap. Both halves get the same strip, so the rings of the extension
   stay mirrored about the centre line (eq. 1 needs tex(u_c - r) and tex(u_c + r) to show the same
   ring); the original specimen is kept unchanged in the middle (but for the
   first overlap, where the first strip is cut in).
2. **Trunk.** The widened image is grown along v, alternately at the top and the bottom, by strips
   as wide as the image taken from other heights, chosen the same way and joined along
   minimum-error horizontal cuts.

Radial cuts are feathered over 3 px, cuts across the trunk (along the grain) over half the overlap. `synthesize_enlarge` returns the new image, its centre line
and the seam paths (for the seam test: gradient across seam lines against the interior).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bake.errors import WoodbakeError

TOLERANCE = 0.10   # candidates within (1 + TOLERANCE) x the least overlap error are eligible


@dataclass
class Quilt:
    pixels: np.ndarray                  # (H', W', 3) float32, same row order as the input
    centre_u: float                     # centre line of the output, px
    radius_in: int                      # usable radius of the input (kept in the middle)
    radius_out: int
    vseams: list = field(default_factory=list)   # radial growth: (side, column offset of the overlap, cut (H,) int)
    hseams: list = field(default_factory=list)   # trunk growth: (row offset of the overlap in the output, cut (W,) int)
    source: tuple = (0, 0)              # radii [lo, hi) of the input the radial strips are cut from


STATIONARY = 0.25  # the rim zone ends inwards where the radial mean departs from the rim's by this x its range


def stationary_rim(right: np.ndarray, left: np.ndarray, min_zone: int = 24) -> int:
    """Inner radius of the rim zone of two half profiles (rows, radii, 3), radius growing to the right:
    the outermost radius past which the row-mean luminance (smoothed over r/32, wider than rings)
    stays within STATIONARY x its range (and at least 5 %) of the rim's value in both halves. Rings out there have the rim's
    spacing and no heartwood/sapwood boundary runs through them, so strips cut from it can be
    repeated outwards. The zone lies within the outer half and keeps at least `min_zone` px."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    r = right.shape[1]
    lo = r // 2
    w = np.array([0.2126, 0.7152, 0.0722], np.float32)
    for half in (right, left):
        prof = ndimage.gaussian_filter1d((half @ w).mean(axis=0).astype(np.float64), max(2.0, r / 32), mode="nearest")
        rim = prof[-max(4, r // 32):].mean()
        thr = max(STATIONARY * (prof.max() - prof.min()), 0.05 * abs(rim))   # changes under 5 % are no boundary
        off = np.nonzero(np.abs(prof - rim) > thr)[0]
        if off.size:
            lo = max(lo, int(off.max()) + 1)
    return int(min(lo, r - min_zone))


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
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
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


def synthesize_enlarge(pixels: np.ndarray, centre_u: float, factor: float, seed: int = 0,
                       max_pixels: int | None = None) -> Quilt:
    """Extend a radial specimen (H, W, 3) with centre line `centre_u` by `factor` in radius and height."""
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


# ----------------------------------------------------------------------------- measurements

def dominant_ring_period(half: np.ndarray) -> float:
    """Dominant ring period (px) of a half profile (rows, radii) or (rows, radii, 3): the peak of the
    row-averaged power spectrum of the high-passed luminance across radius."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    a = np.asarray(half, np.float64)
    if a.ndim == 3:
        a = a @ np.array([0.2126, 0.7152, 0.0722])
    a = ndimage.gaussian_filter1d(a, 1.5, axis=1, mode="nearest")       # pores and fibres are not rings
    a = a - ndimage.gaussian_filter1d(a, max(4.0, a.shape[1] / 8), axis=1, mode="nearest")
    a = a * np.hanning(a.shape[1])[None, :]
    n = 1 << int(math.ceil(math.log2(a.shape[1] * 4)))
    p = (np.abs(np.fft.rfft(a, n, axis=1)) ** 2).mean(axis=0)
    p = ndimage.gaussian_filter1d(p, n / a.shape[1])       # one natural frequency bin: a growth series is broad
    f = np.fft.rfftfreq(n)
    ok = (f > 6.0 / a.shape[1]) & (f < 1.0 / 3.0)           # periods from 3 px to a sixth of the band
    k = int(np.nonzero(ok)[0][np.argmax(p[ok])])
    y0, y1, y2 = np.log(p[k - 1:k + 2] + 1e-30)
    den = y0 - 2 * y1 + y2
    d = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(1.0 / (f[k] + d * (f[1] - f[0])))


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


def ring_frequency(half: np.ndarray, smooth_px: float = 1.5, highpass_px: float | None = None) -> float:
    """Mean ring frequency (rings per px) of a half profile (rows, radii[, 3]): the rate of upward
    zero crossings of the row-wise high-passed luminance (smoothed below pore scale), averaged over rows.
    Robust where a growth series gives a broad spectrum with no single peak. Compare two profiles
    with the same `highpass_px` (default: an eighth of the width, at least 8 px)."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    a = np.asarray(half, np.float64)
    if a.ndim == 3:
        a = a @ np.array([0.2126, 0.7152, 0.0722])
    a = ndimage.gaussian_filter(a, (4.0, smooth_px), mode="nearest")
    hp = highpass_px if highpass_px is not None else max(8.0, a.shape[1] / 8)
    a = a - ndimage.gaussian_filter1d(a, hp, axis=1, mode="nearest")
    up = (a[:, :-1] < 0) & (a[:, 1:] >= 0)
    return float(up.sum(axis=1).mean() / (a.shape[1] - 1))
