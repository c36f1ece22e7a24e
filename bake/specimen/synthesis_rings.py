"""Eq. 7 by synthesis, the rings of a radial specimen (`bake.specimen.synthesis` builds its tables from
these): the rim zone whose rings are repeated outward, the ring boundaries and their widths, the rings'
wander along the trunk (measured and synthetic), the rim's colour drift, a photo's frame rows."""

from __future__ import annotations

import numpy as np

LUM = np.array([0.2126, 0.7152, 0.0722], np.float32)
STATIONARY = 0.25  # the rim zone ends inwards where the radial mean departs from the rim's by this x its range


def stationary_rim(right: np.ndarray, left: np.ndarray, min_zone: int = 24) -> int:
    """Inner radius of the rim zone of two half profiles (rows, radii, 3), radius growing to the right:
    the outermost radius past which the row-mean luminance (smoothed over r/32, wider than rings)
    stays within STATIONARY x its range (and at least 5 %) of the rim's value in both halves. Rings out there have the rim's
    spacing and no heartwood/sapwood boundary runs through them, so they can be repeated
    outwards. The zone lies within the outer half and keeps at least `min_zone` px."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    r = right.shape[1]
    lo = r // 2
    for half in (right, left):
        prof = ndimage.gaussian_filter1d((half @ LUM).mean(axis=0).astype(np.float64), max(2.0, r / 32), mode="nearest")
        rim = prof[-max(4, r // 32):].mean()
        thr = max(STATIONARY * (prof.max() - prof.min()), 0.05 * abs(rim))   # changes under 5 % are no boundary
        off = np.nonzero(np.abs(prof - rim) > thr)[0]
        if off.size:
            lo = max(lo, int(off.max()) + 1)
    return int(min(lo, r - min_zone))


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


def halves(pixels: np.ndarray, uc: float):
    """(right half profile, left half profile mirrored, radius r_in): the columns right of the centre line
    and left of it as far as both reach, radius growing to the right in both."""
    u = int(round(uc))
    w = pixels.shape[1]
    r_in = min(u, w - u)
    right = pixels[:, u:u + r_in]
    left = pixels[:, u - r_in:u][:, ::-1]
    return right, left, r_in


def ring_boundaries(profile: np.ndarray, period: float) -> np.ndarray:
    """Ring boundaries (px, fractional) of a mean radial luminance profile: upward zero crossings of
    the profile high-passed at twice the ring period (smoothed over 1.5 px: pores are not rings)."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    p = ndimage.gaussian_filter1d(profile.astype(np.float64), 1.5, mode="nearest")
    p = p - ndimage.gaussian_filter1d(p, max(4.0, 2.0 * period), mode="nearest")
    i = np.nonzero((p[:-1] < 0) & (p[1:] >= 0))[0]
    frac = -p[i] / (p[i + 1] - p[i])
    b = i + frac
    keep = [b[0]] if b.size else []
    for x in b[1:]:                       # crossings closer than a third of a ring are noise
        if x - keep[-1] >= period / 3.0:
            keep.append(x)
    return np.array(keep, np.float64)


def ring_wander(parts, period: float) -> np.ndarray:
    """Ring displacement d(v) (px of radius, mean 0) of each row of half-profile bands (rows, radii[, 3]),
    radius growing outwards in each: rings at row v sit d(v) further out than on average. The rows'
    optical flow along radius (d'(v) = -sum P_v P_r / sum P_r^2 of the ring-band-passed luminance,
    both halves pooled), integrated along v."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    num = 0.0
    den = 0.0
    for half in parts:
        a = np.asarray(half, np.float32)
        if a.ndim == 3:
            a = a @ LUM
        a = ndimage.gaussian_filter1d(a.astype(np.float64), 1.0, axis=1, mode="nearest")
        a = a - ndimage.gaussian_filter1d(a, max(4.0, 2.0 * period), axis=1, mode="nearest")
        a = ndimage.gaussian_filter1d(a, 3.0, axis=0, mode="nearest")
        pr = np.gradient(a, axis=1)
        pv = np.gradient(a, axis=0)
        num = num + (pv * pr).sum(axis=1)
        den = den + (pr * pr).sum(axis=1)
    dd = np.clip(-num / np.maximum(den, 1e-12), -1.0, 1.0)
    d = np.concatenate([[0.0], np.cumsum(0.5 * (dd[1:] + dd[:-1]))])
    return (d - d.mean()).astype(np.float32)


def straighten(img: np.ndarray, uc: float, d: np.ndarray) -> np.ndarray:
    """The specimen with each row v moved by -d(v) in radius (both halves): rings straight along v."""
    h, w = img.shape[:2]
    u = np.arange(w) + 0.5
    out = np.empty_like(img)
    side = np.where(u >= uc, 1.0, -1.0)
    for j in range(h):
        src = u + side * d[j]
        for ch in range(3):
            out[j, :, ch] = np.interp(src - 0.5, np.arange(w), img[j, :, ch])
    return out


def track_rings(lum: np.ndarray, b: np.ndarray, d: np.ndarray, period: float) -> np.ndarray:
    """(rows, len(b)) px: where each ring boundary b_k (of the straightened mean profile) lies in each
    row of the half-profile luminance `lum` (rows, radii), found as the upward zero crossing of the
    ring-band-passed row (smoothed over 2 rows) nearest b_k + d(v) within a third of a ring; rows
    where none is found are interpolated along v. The ring wander d is one displacement for all
    rings of a row; what each ring does beyond it (sd ~1 px on the bundled specimens) is what makes
    two windows' rings meet a little apart at a cell join."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    p = ndimage.gaussian_filter(np.asarray(lum, np.float64), (2.0, 1.5), mode="nearest")
    p = p - ndimage.gaussian_filter1d(p, max(4.0, 2.0 * period), axis=1, mode="nearest")
    h, n = p.shape
    rows = np.arange(h)
    half = max(2, int(period / 3))
    out = np.empty((h, len(b)), np.float64)
    for k, bk in enumerate(b):
        c = bk + d
        i0 = np.clip(np.floor(c).astype(int) - half, 0, n - 2)
        idx = np.clip(i0[:, None] + np.arange(2 * half + 1)[None, :], 0, n - 2)
        a0, a1 = p[rows[:, None], idx], p[rows[:, None], idx + 1]
        up = (a0 < 0) & (a1 >= 0)
        pos = np.where(up, idx + 0.5 - a0 / np.where(up, a1 - a0, 1.0), np.nan)
        dist = np.where(up, np.abs(pos - c[:, None]), np.inf)
        j = np.argmin(dist, axis=1)
        t = pos[rows, j]
        found = np.isfinite(dist[rows, j])
        out[:, k] = np.interp(rows, rows[found], t[found]) if found.sum() >= 2 else c
    return out


def column_rings(a: int, cr: float, ov_r: float, shift: np.ndarray, r_in: int, ring_b: np.ndarray,
                  ring_track: np.ndarray, wander_band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(source radii (int px) radial column a reads, positions (rows, rings) of the rings among them in
    each source row, in the frame the lookup reads it: tracked less the column's wander, smoothed
    over 4 rows)."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    ra = np.arange(max(0.0, a * cr - ov_r / 2), (a + 1) * cr + ov_r / 2)
    rs = np.clip((ra + shift[np.clip(ra.astype(int), 0, shift.size - 1)]).astype(int), 0, r_in - 1)
    k = np.nonzero((ring_b >= rs.min()) & (ring_b <= rs.max()))[0]
    pos = ndimage.gaussian_filter1d(ring_track[:, k] - wander_band[:, None], 4.0, axis=0, mode="nearest")
    return rs, pos


def synthetic_wander(d: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """A random wander of n px like d: Gaussian-smoothed white noise with d's standard deviation and
    correlation length (the lag where d's autocorrelation falls to 1/2). Smooth as the specimen's own
    and, unlike a sum of its dominant sines, periodic at no lag."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    x = np.asarray(d, np.float64) - float(np.mean(d))
    h = x.size
    sd = float(x.std())
    if sd < 1e-6:
        return np.zeros(n, np.float32)
    ac = np.correlate(x, x, "full")[h - 1:] / (np.arange(h, 0, -1))
    ac = ac / max(ac[0], 1e-30)
    below = np.nonzero(ac[:h // 2] < 0.5)[0]
    ell = float(np.clip(below[0] if below.size else h / 2, 32, h / 2))
    sigma = ell / 1.67                     # Gaussian-filtered noise: autocorrelation 1/2 at 1.67 sigma
    pad = int(4 * sigma)
    w = ndimage.gaussian_filter1d(rng.standard_normal(n + 2 * pad), sigma)[pad:pad + n]
    return (w * sd / max(float(w.std()), 1e-12)).astype(np.float32)


def continued(d: np.ndarray, v: np.ndarray, ell: float) -> np.ndarray:
    """A row function d (one value per row centre) at heights v, continued past its ends with its
    least-squares slope over the last `ell` rows there, levelling off over `ell` (d(end) + s ell
    (1 - exp(-x / ell)) at x past the end): value and slope continuous, bounded."""
    h = d.size
    n = int(max(2, min(ell, h // 2)))
    x = np.arange(n) + 0.5
    s0 = float(np.polyfit(x, d[:n], 1)[0])
    s1 = float(np.polyfit(x, d[h - n:], 1)[0])
    out = np.interp(v - 0.5, np.arange(h), d)
    below, above = v < 0.5, v > h - 0.5
    out[below] = d[0] - s0 * ell * (1.0 - np.exp(-(0.5 - v[below]) / ell))
    out[above] = d[-1] + s1 * ell * (1.0 - np.exp(-(v[above] - (h - 0.5)) / ell))
    return out


def colour_drift(zone: np.ndarray, lo: int, hi: int, rings: np.ndarray, bound: float = 0.25) -> tuple[np.ndarray, float]:
    """(slope (3,) of log colour per px of radius, cap radius) of the rim zone (rows, radii lo..hi, 3)
    with ring boundaries `rings` (px of radius): the least-squares line through the log mean colour
    of each whole ring against its centre (a line through the raw profile would follow the phase of
    the rim's last ring), per channel; 0 with fewer than three rings. The extension continues it
    outward (bake.wood.synthesis: each copied ring is moved from its source ring's place on the line
    to the extension's, so the copies carry the trend and not their source radii's), for at most the
    rim's width beyond the rim (constant from `cap` = hi + (hi - lo)); the slope is bounded so that
    the drift over the rim's width stays within `bound` in log (the rim zone is stationary by
    construction: a steeper fit is noise)."""
    prof = np.asarray(zone, np.float64).mean(axis=0)                          # (radii, 3)
    width = max(1, hi - lo)
    b = np.asarray(rings, np.float64)
    b = b[(b >= lo) & (b <= hi)]
    if b.size < 4:
        return np.zeros(3), float(hi + width)
    x = np.arange(prof.shape[0]) + lo + 0.5
    cen, val, wgt = [], [], []
    for b0, b1 in zip(b[:-1], b[1:]):
        m = (x >= b0) & (x < b1)
        if m.any():
            cen.append(0.5 * (b0 + b1))
            val.append(np.log(np.maximum(prof[m].mean(axis=0), 1e-6)))
            wgt.append(b1 - b0)
    cen, val, wgt = np.array(cen), np.array(val), np.array(wgt)
    xc = cen - (wgt * cen).sum() / wgt.sum()
    vc = val - (wgt[:, None] * val).sum(axis=0) / wgt.sum()
    slope = (wgt[:, None] * xc[:, None] * vc).sum(axis=0) / max(float((wgt * xc * xc).sum()), 1e-12)
    slope = np.clip(slope, -bound / width, bound / width)
    return slope.astype(np.float64), float(hi + width)


def frame_rows(pixels: np.ndarray, most: int = 4, k: float = 8.0) -> tuple[int, int]:
    """(rows at the bottom, rows at the top) that are the photo's frame, not wood: up to `most` end rows
    whose mean luminance stands off the line through the next 8 rows' by more than k robust
    deviations of the row means' second differences (a dark or light line from cropping or
    scanning; a smooth gradient toward the end is wood). The synthesis never reads them: the
    enlarged log would show them as a line across the wood wherever a cell reads the specimen's end."""
    m = (np.asarray(pixels, np.float32) @ LUM).mean(axis=1).astype(np.float64)
    if m.size < 4 * most + 32:
        return 0, 0
    d2 = np.diff(m[most:-most], 2)
    s = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) + 1e-9
    x = np.arange(1, 9, dtype=np.float64)
    out = []
    for seq in (m, m[::-1]):
        n = 0
        while n < most:
            slope, icpt = np.polyfit(x, seq[n + 1:n + 9], 1)
            if abs(seq[n] - icpt) <= k * s:
                break
            n += 1
        out.append(n)
    return out[0], out[1]
