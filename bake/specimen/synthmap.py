"""Eq. 7 by texture synthesis as an indirection evaluated at lookup time (issue 17).

The specimen enlarged C times is never built. A lookup at ring radius r and height z (specimen px,
z from the specimen's middle) of the enlarged specimen reads the original specimen at a source
radius and a source height given by two small tables, so memory does not grow with the image
(the tables are a few kB; the cell table grows with C^2 but at one int per cell of 128 x 512 px).

1. **Radius: a synthetic ring sequence.** Ring boundaries of the specimen's stationary rim zone
   (`synthesis.stationary_rim`: outside the heartwood boundary, in the outer half) are found on the
   rim's mean radial profile (upward zero crossings of the high-passed luminance: the latewood to
   earlywood step). Beyond the specimen's last whole ring the extension is a sequence of rings whose
   widths follow an AR(1) process on log width with the rim's own mean, spread and lag-1
   correlation (seeded); each synthetic ring is a source ring of the nearest width (never the same
   ring twice running), copied whole, phase within the ring kept. The table holds, per px of
   extension radius, the shift to the source radius: the map is a translation within each ring.
2. **Along the trunk: randomised cells.** Cells of `cr` x `cv` px over (radius, z), the cells of
   each radial column staggered by a seeded phase; each cell reads the source at its own height
   window (seeded choice among windows whose top joins the cell below it best, as quilting chooses,
   and which hold no knot in the source radii the cell reads). Cells overlap by half a cell and are
   blended with the variance-preserving blend of Heitz and Neyret 2018 (mean + sum w_i (x_i - mean)
   / sqrt(sum w_i^2), the mean being the specimen's column mean at that radius), so an overlap is not
   a washed-out band and has no visible period. The cells covering the original specimen read it
   where it is (identity), so the middle of the enlarged specimen is the specimen itself.
3. **Knots** are not copied (windows are chosen knot-free): they are placed as branches
   (`place_knots`: seeded heights with no period, azimuths, rise outward from the pith), each with
   the look of one of the specimen's own knots (`source_knots`, `knot_patches`), varied in scale,
   aspect and flips; the lookup multiplies the colour by the patches of the branches crossing the
   sample's ring surface there (`bake.wood.synthesis._knots`).

Everything is seeded (`seed`), so the same call gives the same bytes. `SynthMap.args()` is what the
bake kernel takes; `synth_gather` is the lookup (point samples or prefiltered footprints: each cell
is a translation, so a footprint stays what it is); `materialise` renders the enlarged specimen on
a grid C times the specimen (`woodbake specimens prepare`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bake.errors import WoodbakeError
from bake.specimen.quilt import ring_frequency, stationary_rim
from bake.wood.model import prepare_specimen
from bake.wood.prefilter import no_prefilter
from bake.wood.synthesis import KNOT_COLS, KNOT_R, LOW, _render, gather_points, no_knots

LUM = np.array([0.2126, 0.7152, 0.0722], np.float32)
CELL_R = 32          # px of radius of a cell (narrow: many independent columns, whose reuses of the
                     # source rows fall at different lags)
CELL_V = 128         # px along the trunk of a cell (short: a reuse of source rows spans little)
REUSE = 8            # cells up a column within which a window read is 20 times less likely to be read again


@dataclass
class SynthMap:
    shift: np.ndarray        # float32 (n,): source radius - extension radius, per px of (straightened) radius
    offsets: np.ndarray      # float32 (na, nb): source row at the start of cell (a, b)
    phase: np.ndarray        # float32 (na,): z lattice phase of radial column a
    low: np.ndarray          # float32 (H/4 + 2, W/4 + 2, 3): the specimen blurred (sigma 6 px) every 4 px (blend mean)
    wander: np.ndarray       # float32 (nbands, H): ring displacement (px of radius) of each source row, per band
    band: np.ndarray         # int32 (na,): the wander band radial column a reads
    ext_wander: np.ndarray   # float32 (nbands, n): the wander the enlarged specimen's rings follow, per px of
                             # height from params[8]: the specimen's own inside it, synthetic beyond
    params: np.ndarray       # float64 (NPARAMS,): see bake.wood.synthesis.NPARAMS
    factor: float
    seed: int
    rim: tuple               # source radii [lo, r_in) the rings come from
    rings: np.ndarray        # source ring boundaries (px of radius) found in the rim zone
    ext_start: int           # extension radius from which the synthetic ring sequence runs
    knot_z: np.ndarray = None     # float64 (nk,): placed branches' heights at the pith, sorted
    knots: np.ndarray = None      # float32 (nk, KNOT_COLS): the placed branches (see place_knots)
    knot_patch: np.ndarray = None  # float32 (nsrc, P, P, 3): windowed log ratio of the source knots
    ring_b: np.ndarray = None      # float64 (nr,): ring boundaries of the straightened mean profile (px)
    ring_track: np.ndarray = None  # float64 (H, nr): where each lies in each source row, less ring_b (px)

    def __post_init__(self):
        if self.knots is None:
            self.knot_z, self.knots, self.knot_patch = no_knots()

    def args(self):
        return (self.shift, self.offsets, self.phase, self.low, self.wander, self.band, self.ext_wander, self.params,
                self.knot_z, self.knots, self.knot_patch)


def ring_wander(halves, period: float) -> np.ndarray:
    """Ring displacement d(v) (px of radius, mean 0) of each row of half-profile bands (rows, radii[, 3]),
    radius growing outwards in each: rings at row v sit d(v) further out than on average. The rows'
    optical flow along radius (d'(v) = -sum P_v P_r / sum P_r^2 of the ring-band-passed luminance,
    both halves pooled), integrated along v."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    num = 0.0
    den = 0.0
    for half in halves:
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


def _halves(pixels: np.ndarray, uc: float):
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


def knot_mask(pixels: np.ndarray, k: float = 6.0, min_area: int = 12) -> np.ndarray:
    """Where the specimen has knots (H, W) bool: dark blobs against the rings. Rings run along v, so
    the median along v over ~120 px is the wood without its knots; a knot is where the luminance
    (at half resolution, blurred 1.5 px) is below it by more than k robust standard deviations, in a
    component of at least `min_area` half-resolution px; the mask is dilated by 6 px."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    y = np.asarray(pixels, np.float32) @ LUM
    h, w = y.shape
    y2 = y[:h // 2 * 2, :w // 2 * 2].reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
    bg = ndimage.median_filter(y2, size=(61, 1), mode="reflect")
    res = ndimage.gaussian_filter(y2 - bg, 1.5)
    mad = ndimage.uniform_filter1d(np.median(np.abs(res - np.median(res, axis=0)), axis=0), 9) * 1.4826 + 1e-6
    m = res < -k * mad[None, :]            # the column's own spread: fibres of the sapwood are no knots
    lab, n = ndimage.label(m)
    if n:
        area = ndimage.sum(m, lab, np.arange(1, n + 1))
        m = np.isin(lab, 1 + np.nonzero(area >= min_area)[0])
    m = ndimage.binary_dilation(m, iterations=3)
    full = np.zeros((h, w), bool)
    full[:h // 2 * 2, :w // 2 * 2] = m.repeat(2, axis=0).repeat(2, axis=1)
    return full


def source_knots(pixels: np.ndarray, centre_u: float, max_aspect: float = 1.8, mask=None) -> list:
    """The specimen's knots as (col, row, half width, half height) px: compact components of
    `knot_mask` (a round dark patch, not a long heartwood bend), each knot once (the mirror image of
    one already found across the centre line is the same branch, eq. 1 reads both halves)."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    m = knot_mask(pixels) if mask is None else mask
    lab, _ = ndimage.label(m)
    found = []
    for sl in ndimage.find_objects(lab):
        if sl is None:
            continue
        hh, ww = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if max(hh, ww) > max_aspect * min(hh, ww) or min(hh, ww) < 8:
            continue
        found.append((0.5 * (sl[1].start + sl[1].stop), 0.5 * (sl[0].start + sl[0].stop), 0.5 * ww, 0.5 * hh))
    found.sort(key=lambda k: (k[0] < centre_u, k[1], k[0]))       # the right half's first
    out: list = []
    for c, r, a, b in found:
        twin = 2 * centre_u - c
        if any(abs(twin - c2) < max(6.0, a) and abs(r - r2) < max(6.0, b) for c2, r2, _, _ in out):
            continue
        out.append((c, r, a, b))
    return out


def knot_patches(pixels: np.ndarray, sources: list) -> tuple[np.ndarray, float]:
    """(patches (n, P, P, 3) float32, half size px): per source knot the log ratio of the specimen to
    its knot-free background (the median along the grain over 121 px, as `knot_mask` takes) round
    the knot, windowed to 0 outside 1.5 x its half sizes: multiplied into any wood it darkens it as
    the knot darkens its own (and bends its rings' shading as the knot bends them)."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    img = np.asarray(pixels, np.float32)
    h, w = img.shape[:2]
    ph = int(min(48, max(8, math.ceil(1.6 * max(max(a, b) for _, _, a, b in sources)))))
    n = 2 * ph + 1
    out = np.zeros((len(sources), n, n, 3), np.float32)
    yy, xx = np.mgrid[-ph:ph + 1, -ph:ph + 1].astype(np.float64)
    for k, (c, r, a, b) in enumerate(sources):
        rows = np.clip(np.arange(int(r) - ph - 64, int(r) + ph + 65), 0, h - 1)
        cols = np.clip(np.arange(int(c) - ph, int(c) + ph + 1), 0, w - 1)
        crop = img[rows][:, cols].astype(np.float64)
        bg = ndimage.median_filter(crop, size=(121, 1, 1), mode="nearest")
        lr = np.log(np.maximum(crop, 1e-4) / np.maximum(bg, 1e-4))[64:64 + n]
        rho = np.sqrt((xx / max(a, 2.0)) ** 2 + (yy / max(b, 2.0)) ** 2)
        t = np.clip((1.5 - rho) / 0.5, 0.0, 1.0)
        win = t * t * (3 - 2 * t)
        edge = np.clip((ph - np.maximum(np.abs(xx), np.abs(yy))) / 3.0, 0.0, 1.0)
        out[k] = (lr * (win * edge)[..., None]).astype(np.float32)
    return out, float(ph)


def dark_enough(patches: np.ndarray, ratio: float = 0.5) -> np.ndarray:
    """Which source knot patches darken their core below `ratio` (a knot; a faint blob is none)."""
    ph = patches.shape[1] // 2
    core = patches[:, ph - 3:ph + 4, ph - 3:ph + 4] @ LUM
    return core.min(axis=(1, 2)) < math.log(ratio)


def place_knots(sources: list, h: int, z_half: float, r_need: float, r_blk: float, z_blk: float,
                rng: np.random.Generator, per_px: float | None = None) -> np.ndarray:
    """Branches in the enlarged log (KNOT_COLS floats each, sorted by z): a branch leaves the pith at
    height z0 and azimuth phi (theta / pi, 0..1; eq. 3's fold makes it a mirrored pair, as the
    specimen's halves are) and rises outward, z = z0 + slope r, so on the ring surface of radius r it
    shows as the patch of a source knot centred at (r phi pi, z0 + slope r): a flat-sawn face cuts it
    in an oval knot, a face through the pith in a spike. Heights are a Poisson process with a hard
    core (no grid, no period) at the specimen's own knot rate along the trunk (twice: the section
    sees a branch only near its azimuth); each takes a random source knot, scale, aspect and flips,
    no two alike (same source and flips within 15 % in scale and aspect are redrawn). Branches that
    would run through the specimen's own block (radius < r_blk, |z| < z_blk) start where they leave
    it, growing from a bud there, so the middle stays the specimen itself."""
    if not sources:
        return np.zeros((0, KNOT_COLS), np.float32)
    rate = per_px if per_px is not None else 2.0 * len(sources) / h
    s_lo, s_hi = 0.1, 0.5
    z_lo = -z_half - s_hi * r_need
    n = int(rng.poisson(rate * (z_half - z_lo)))
    gap = 2.0 * max(b for _, _, _, b in sources)
    rows: list = []
    for _ in range(n):
        for _try in range(30):
            z0 = float(rng.uniform(z_lo, z_half))
            phi = float(rng.uniform(0.0, 1.0))
            if all(abs(z0 - q[0]) >= gap or abs(phi - q[1]) >= 0.15 for q in rows):
                break
        else:
            continue
        slope = float(rng.uniform(s_lo, s_hi))
        for _try in range(30):
            src = int(rng.integers(len(sources)))
            sc = float(np.exp(rng.uniform(np.log(0.7), np.log(1.45))))
            asp = float(np.exp(rng.uniform(np.log(0.8), np.log(1.25)))) * math.sqrt(1 + slope * slope)
            fx, fy = float(rng.choice([-1.0, 1.0])), float(rng.choice([-1.0, 1.0]))
            if all(not (q[8] == src and q[6] == fx and q[7] == fy and abs(math.log(q[4] / sc)) < 0.15
                        and abs(math.log(q[5] / q[4] / asp)) < 0.15) for q in rows):
                break
        else:
            continue
        a, b = sources[src][2], sources[src][3]
        r_start = 0.0
        top = z0 + slope * r_blk
        if top > -z_blk and z0 < z_blk:           # through the specimen's block: start where it leaves it
            r_start = min(r_blk, (z_blk - z0) / slope) if z0 + slope * r_blk > z_blk else r_blk
        ramp = 6.0 * max(a, b) * sc
        rows.append([z0, phi, slope, r_start, sc, sc * asp, fx, fy, float(src), ramp])
    if not rows:
        return np.zeros((0, KNOT_COLS), np.float32)
    arr = np.array(sorted(rows, key=lambda q: q[0]), np.float64)
    return arr.astype(np.float32)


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


def _column_rings(a: int, cr: float, ov_r: float, shift: np.ndarray, r_in: int, ring_b: np.ndarray,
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


def _straighten(img: np.ndarray, uc: float, d: np.ndarray) -> np.ndarray:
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


def build(pixels: np.ndarray, centre_u: float, factor: float, seed: int = 0) -> SynthMap:
    """The synthesis map of a radial specimen (H, W, 3 linear, row 0 bottom) enlarged `factor` times."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    img = np.asarray(pixels, np.float32)
    h, w = img.shape[:2]
    f0, f1 = frame_rows(img)
    if f0 or f1:              # the specimen as the cells read it (bake.wood.synthesis._cells): its frame
        img = img.copy()      # rows replaced by the rows mirrored into them, so no measure sees them
        img[:f0] = img[2 * f0 - np.arange(f0)]
        img[h - f1:] = img[2 * (h - f1 - 1) - np.arange(h - f1, h)]
    right, left, r_in = _halves(img, centre_u)
    if r_in < 32 or h < 64:
        raise WoodbakeError(f"the specimen's usable radius ({r_in} px) or height ({h} px) is too small to synthesise "
                            "from: use --enlarge bspline")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 17])
    lo0 = stationary_rim(right, left)
    period = 1.0 / max(ring_frequency((right[:, lo0:] + left[:, lo0:]) * 0.5), 1e-3)
    d_rim = ring_wander((right[:, lo0:], left[:, lo0:]), period)
    straight = _straighten(img, centre_u, d_rim)
    sr, sl, _ = _halves(straight, centre_u)
    # the rim zone in the straightened specimen: stationary in every band of rows, and inside the
    # image at every row once the wander is put back
    nbd = max(1, h // 256)
    lo = max(stationary_rim(sr[j * h // nbd:(j + 1) * h // nbd], sl[j * h // nbd:(j + 1) * h // nbd])
             for j in range(nbd))
    hi = int(math.floor(r_in - max(0.0, float(d_rim.max())) - 1))
    lo = int(max(0, min(lo, hi - max(24, 4 * period))))
    zone = (sr[:, lo:hi] + sl[:, lo:hi]) * 0.5
    prof = (zone @ LUM).mean(axis=0)
    b = ring_boundaries(prof, period) + lo
    r_need = int(math.ceil(factor * max(centre_u, w - centre_u))) + 8
    shift = np.zeros(r_need + 1, np.float32)
    if b.size >= 3:
        starts, widths = b[:-1], np.diff(b)
        ext0 = int(math.floor(b[-1]))          # the extension starts at the specimen's last whole ring
    else:                                      # no rings found: whole-zone pieces
        starts, widths = np.array([float(lo)]), np.array([float(r_in - lo)])
        ext0 = r_in
    # a piece about k ring periods wide is k rings whose boundaries were too faint to find (a short
    # rim has few): its rings' width is what the sequence's statistics and choice go by (it is
    # still copied whole)
    lw = np.log(widths / np.maximum(1.0, np.round(widths / period)))
    mu, sd = float(lw.mean()), float(lw.std())
    phi = float(np.clip(np.corrcoef(lw[:-1], lw[1:])[0, 1], 0.0, 0.8)) if lw.size >= 4 else 0.0
    if not math.isfinite(phi):
        phi = 0.0
    x, prev, prev2 = mu, -1, -1
    pos = ext0
    while pos < r_need + 1:
        x = mu + phi * (x - mu) + sd * math.sqrt(1 - phi * phi) * rng.standard_normal()
        wgt = np.exp(-0.5 * ((lw - x) / max(0.5 * sd, 0.05)) ** 2) + 1e-12
        if starts.size >= 3:
            wgt[[k for k in (prev, prev2) if k >= 0]] = 0.0
        k = int(rng.choice(starts.size, p=wgt / wgt.sum()))
        n = max(1, int(round(starts[k] + widths[k])) - int(round(starts[k])))
        shift[pos:min(pos + n, shift.size)] = np.float32(round(starts[k]) - pos)   # integer-px translation
        pos += n
        prev2, prev = prev, k

    # trunk: cells over (radius, z)
    n_r = max(2, int(round(r_in / CELL_R)))
    cr = r_in / n_r
    n_v = max(4, int(round(h / CELL_V)))
    cv = h / n_v
    ov_r, ov_v = 0.5 * cr, 0.5 * cv
    z_half = 0.5 * factor * h + cv
    kb = int(math.ceil((z_half - 0.5 * h) / cv)) + 1
    z0 = -0.5 * h - kb * cv
    na = int(math.ceil((r_need + cr) / cr)) + 1
    nb = int(math.ceil((z_half + cv - z0) / cv)) + 1
    phase = np.zeros(na, np.float32)
    ext_col = int(math.floor(ext0 / cr))       # columns from here on read the synthetic rings
    phase[ext_col:] = rng.uniform(0, cv, na - ext_col).astype(np.float32)
    band = np.minimum(np.arange(na), ext_col).astype(np.int32)
    wander = np.zeros((ext_col + 1, h), np.float32)
    for a in range(ext_col):
        r0, r1 = int(a * cr), int(min((a + 1) * cr, r_in))
        wander[a] = ring_wander((right[:, r0:r1], left[:, r0:r1]), period) if r1 - r0 >= 8 else 0.0
    wander[ext_col] = d_rim
    # the wander the rings follow: each band's own inside the specimen's height, synthetic beyond, the
    # two cross-faded over 2 cells at either end (the specimen's own continued there with its slope at
    # the end, levelling off over a cell: mirrored, every ring would fold in a V at the specimen's ends)
    vlo = int(math.floor(0.5 * h - z_half - 2 * cv))
    nrow = int(math.ceil(2 * z_half + 4 * cv)) + 2
    ve = vlo + np.arange(nrow) + 0.5
    outside = np.maximum(np.maximum(-ve, ve - h), 0.0)
    t = np.clip(outside / (2 * cv), 0.0, 1.0)
    t = t * t * (3 - 2 * t)
    # beyond the specimen's last ring, independent realisations every KNOT_R px of radius (the
    # first one the specimen's own), interpolated across radius (wavy grain is coherent over a few
    # rings, not across the log)
    nk = int(math.ceil((r_need + cr - ext_col * cr) / KNOT_R)) + 2
    ext_wander = np.empty((ext_col + nk, nrow), np.float32)
    for row in range(ext_col + nk):
        bd = min(row, ext_col)
        syn = synthetic_wander(wander[bd], nrow, rng)
        if row <= ext_col:     # the specimen's own radii (and the first knot, where the extension
            syn = (1 - t) * continued(wander[bd], ve, cv) + t * syn          # joins them): its own wander
        ext_wander[row] = syn
    knots = knot_mask(img)
    lum = img @ LUM
    u = int(round(centre_u))
    margin = int(0.5 * ov_v) + 4
    cand = np.arange(margin, int(h - cv - margin) + 1, 4)
    if cand.size == 0:
        raise WoodbakeError(f"the specimen ({h} px high) is too short to synthesise from: use --enlarge bspline")
    offsets = np.zeros((na, nb), np.float32)
    # every ring of the specimen's radius, tracked row by row: the join of two cells is chosen where their
    # rings meet (each tap places ring k at its row's position less the column's wander)
    bt = ring_boundaries(((sr + sl) * 0.5 @ LUM).mean(axis=0), period)
    track = track_rings(((right + left) * 0.5) @ LUM, bt, d_rim, period) - bt[None, :]
    for a in range(na):
        rs, rpos = _column_rings(a, cr, ov_r, shift, r_in, bt, track, wander[band[a]])

        cols = np.unique(np.concatenate([u + rs, u - 1 - rs]))
        cols = cols[(cols >= 0) & (cols < w)]
        krow = knots[:, cols].any(axis=1).astype(np.int32)
        ck = np.concatenate([[0], np.cumsum(krow)])
        # the mean luminance of these source columns round each row (over the join's blend, ov_v):
        # a cell's window starts near the level where the cell below it ends
        rmean = np.concatenate([[0.0], np.cumsum(lum[:, cols].mean(axis=1))])
        half = max(1, int(0.5 * ov_v))

        def level(x):
            x = np.clip(np.asarray(x, np.int64), half, h - half)
            return (rmean[x + half] - rmean[x - half]) / (2 * half)

        def misfit(x, y):
            """(level, rings) misfit of windows starting (or ending) at rows x against row y, each
            squared over the candidates' lower-quartile misfit: the join's weight is exp(-both)"""
            gap = np.abs(level(x) - level(y))
            rg = (np.abs(rpos[np.clip(np.asarray(x, np.int64), 0, h - 1)] - rpos[int(np.clip(y, 0, h - 1))][None, :])
                  .mean(axis=1) if rpos.shape[1] else np.zeros(np.size(x)))
            return (gap / (np.quantile(gap, 0.25) + 1e-9)) ** 2, (rg / (np.quantile(rg, 0.25) + 0.05)) ** 2

        bad = ck[np.minimum(cand + int(cv) + margin, h)] - ck[cand - margin]
        ok = cand[bad == 0] if (bad == 0).any() else cand[bad <= np.quantile(bad, 0.1)]
        used: list = []
        for bi in range(nb):
            zb = z0 + phase[a] + bi * cv
            if a < ext_col and -0.5 * h - 1e-6 <= zb < 0.5 * h - 1e-6:
                offsets[a, bi] = zb + 0.5 * h            # the specimen itself
                used.append(offsets[a, bi])
                continue
            wgt = np.ones(ok.size)
            if used:
                # windows whose level at the join is near the cell below's are likelier (a row-mean
                # step is a level jump at a join), and those whose rings meet its rings (a ring a px
                # off at a join is, on a face tangent to the rings, an eye that jumps), by soft
                # weights: a hard choice of the best join would follow the source in order (smooth
                # along the grain), and a hard shortlist cycles through a few windows in a short
                # specimen: a repeat at one lag
                lv, rg = misfit(ok, used[-1] + cv)
                wgt = (np.exp(-lv) + 1e-12) * np.exp(-rg)
                for prev in used[-REUSE:]:        # a window read again k cells up repeats at lag k cv
                    wgt[np.abs(ok - prev) < 0.5 * cv] *= 0.05
                wgt[np.abs(ok - (used[-1] + cv)) < 0.5 * cv] = 0.0   # reading on in order is tiling
                if wgt.sum() <= 0.0:
                    wgt = np.ones(ok.size)
            zn = zb + cv                          # the cell above is the specimen itself: meet it too
            if a < ext_col and -0.5 * h - 1e-6 <= zn < 0.5 * h - 1e-6:
                lv, rg = misfit(ok + cv, zn + 0.5 * h)
                wgt = wgt * np.exp(-rg - lv)
                wgt = wgt if wgt.sum() > 0.0 else np.ones(ok.size)
            s = float(ok[int(rng.choice(ok.size, p=wgt / wgt.sum()))])
            offsets[a, bi] = s
            used.append(s)
    blur = ndimage.gaussian_filter(img, (6.0, 6.0, 0.0), mode="nearest")
    low = np.ascontiguousarray(blur[np.clip(np.arange(0, h + 8, LOW) , 0, h - 1)][:, np.clip(np.arange(0, w + 8, LOW), 0, w - 1)],
                               np.float32)
    # knots: branches placed in the enlarged log, their looks from the specimen's own knots
    krng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 23])   # its own stream: the cells stay as they were
    sources = source_knots(img, centre_u, mask=knots)
    if sources:
        kpatch, kph = knot_patches(img, sources)
        keep = dark_enough(kpatch)
        sources = [k for k, ok in zip(sources, keep) if ok]
        kpatch = np.ascontiguousarray(kpatch[keep]) if sources else no_knots()[2]
    if not sources:
        kpatch, kph = no_knots()[2], 0.0
    placed = place_knots(sources, h, z_half, float(r_need), ext0 + ov_r, 0.5 * h + ov_v, krng)
    reach = float(kph * placed[:, 5].max() * 1.0) if placed.shape[0] else 0.0
    drift, cap = colour_drift(zone, lo, hi, b)
    params = np.array([cr, cv, ov_r, ov_v, z0, r_in, h, centre_u, vlo, 0.5, reach, kph,
                       drift[0], drift[1], drift[2], ext0, cap, f0 + 0.5, h - f1 - 0.5], np.float64)
    return SynthMap(np.ascontiguousarray(shift), offsets, phase, low, np.ascontiguousarray(wander), band,
                    ext_wander, params, float(factor), int(seed), (int(lo), int(hi)), b, ext0,
                    np.ascontiguousarray(placed[:, 0], np.float64), np.ascontiguousarray(placed),
                    np.ascontiguousarray(kpatch), bt, track)


def join_mismatch(smap: SynthMap) -> tuple[float, float]:
    """(median inside the specimen's radius, median beyond it) px: how far apart the two taps of each
    cell join along the trunk place the rings of the cell's radii (mean over them; each tap places
    ring k at its source row's tracked position less the column's wander). The specimen's own rows
    read on are no join."""
    cr, cv = smap.params[0], smap.params[1]
    h = smap.ring_track.shape[0]
    r_in = int(smap.params[5])
    inner, outer = [], []
    for a in range(smap.offsets.shape[0]):
        _, rp = _column_rings(a, cr, smap.params[2], smap.shift, r_in, smap.ring_b, smap.ring_track,
                              smap.wander[smap.band[a]])
        if rp.shape[1] == 0:
            continue
        va = np.clip(smap.offsets[a, :-1] + cv, 0, h - 1).astype(int)
        vb = np.clip(smap.offsets[a, 1:], 0, h - 1).astype(int)
        joins = np.abs(va - vb) >= 2
        m = np.abs(rp[va[joins]] - rp[vb[joins]]).mean(axis=1)
        (outer if a >= smap.band[-1] else inner).extend(m.tolist())
    return float(np.median(inner)) if inner else 0.0, float(np.median(outer)) if outer else 0.0


def materialise(pixels: np.ndarray, centre_u: float, smap: SynthMap, max_pixels: int | None = None,
                columns: tuple[int, int] | None = None):
    """(image (H', W', 3) float32 linear, row 0 bottom; its centre line) of the specimen enlarged
    smap.factor times by synthesis, on a grid C times the specimen's size; `columns` (c0, c1) renders
    only those columns of it (the centre line is then counted from c0)."""
    h, w = pixels.shape[:2]
    c = smap.factor
    nw, nh = int(round(w * c)), int(round(h * c))
    if max_pixels and nw * nh > max_pixels:
        raise WoodbakeError(f"the specimen synthesised {c:.1f}x is {nw}x{nh} px, more than memory allows "
                            f"({max_pixels} px): use a smaller --enlarge")
    uc_out = float(centre_u) * c
    i0, i1 = (0, nw) if columns is None else (max(0, int(columns[0])), min(nw, int(columns[1])))
    out = np.empty((nh, max(0, i1 - i0), 3), np.float32)
    _render(prepare_specimen(pixels), smap.args(), no_prefilter().args(), nw, nh, uc_out, out, i0)
    return out, uc_out - i0


def lookup(pixels: np.ndarray, centre_u: float, smap: SynthMap, r, z, wt, mode: int = 1) -> np.ndarray:
    """The enlarged log at ring radii r, heights z (px from the specimen's middle) and azimuths wt
    (theta / pi), broadcast together, looked up as a bake looks it up (eq. 1-3, mode 1 = blend):
    float32 (..., 3) linear. Any surface cut from the enlarged log (boards, ring surfaces; tests)."""
    r, z, wt = np.broadcast_arrays(np.asarray(r, np.float64), np.asarray(z, np.float64), np.asarray(wt, np.float32))
    uc = float(centre_u)
    u1 = (uc - r).astype(np.float32).ravel()
    u2 = (uc + r).astype(np.float32).ravel()
    v = (0.5 * pixels.shape[0] + z).astype(np.float32).ravel()
    out = np.empty((u1.size, 3), np.float32)
    gather_points(prepare_specimen(pixels), mode, u1, u2, v, np.ascontiguousarray(wt.ravel()), smap.args(),
                  no_prefilter().args(), 0.0, out)
    return out.reshape(r.shape + (3,))


def board(pixels: np.ndarray, centre_u: float, smap: SynthMap, distance: float, half_width: float,
          z_range: tuple[float, float], mode: int = 1, angle: float = 0.0) -> np.ndarray:
    """A flat-sawn board cut from the enlarged log (float32 (rows, cols, 3) linear, row 0 lowest):
    the plane at `distance` px from the pith whose normal has azimuth `angle` (radians; 0 = x),
    px t across it from -half_width to +half_width (at (d cos a - t sin a, d sin a + t cos a)),
    heights z_range (px from the specimen's middle), every sample looked up as a bake looks it up."""
    z = np.arange(int(z_range[0]), int(z_range[1])) + 0.5
    t = np.arange(-int(half_width), int(half_width)) + 0.5
    tt, zz = np.meshgrid(t, z)
    x = distance * math.cos(angle) - tt * math.sin(angle)
    y = distance * math.sin(angle) + tt * math.cos(angle)
    return lookup(pixels, centre_u, smap, np.sqrt(x * x + y * y), zz, np.arctan2(np.abs(y), x) / math.pi, mode)
