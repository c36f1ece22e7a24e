"""Eq. 7 by texture synthesis as an indirection evaluated at lookup time: the tables (`build`).

The specimen enlarged C times is never built. A lookup at ring radius r and height z (specimen px,
z from the specimen's middle) of the enlarged specimen reads the original specimen at a source
radius and a source height given by two small tables, so memory does not grow with the image
(the tables are a few kB; the cell table grows with C^2 but at one int per cell of CELL_R x CELL_V px).

1. **Radius: a synthetic ring sequence.** Ring boundaries of the specimen's stationary rim zone
   (`synthesis_rings.stationary_rim`: outside the heartwood boundary, in the outer half) are found on
   the rim's mean radial profile (upward zero crossings of the high-passed luminance: the latewood to
   earlywood step). Beyond the specimen's last whole ring the extension is a sequence of rings whose
   widths follow an AR(1) process on log width with the rim's own mean, spread and lag-1
   correlation (seeded); each synthetic ring is a source ring of the nearest width (never the same
   ring twice running), copied whole, phase within the ring kept. The table holds, per px of
   extension radius, the shift to the source radius: the map is a translation within each ring.
2. **Along the trunk: randomised cells.** Cells of `cr` x `cv` px over (radius, z), the cells of
   each radial column staggered by a seeded phase; each cell reads the source at its own height
   window (seeded choice among windows whose top joins the cell below it best, as image quilting
   chooses, and which hold no knot in the source radii the cell reads). Cells overlap by half a cell
   and are blended with the variance-preserving blend of Heitz and Neyret 2018 (mean + sum w_i (x_i -
   mean) / sqrt(sum w_i^2), the mean being the specimen's column mean at that radius), so an overlap
   is not a washed-out band and has no visible period. The cells covering the original specimen read
   it where it is (identity), so the middle of the enlarged specimen is the specimen itself.
3. **Knots** are not copied (windows are chosen knot-free): they are placed as branches
   (`synthesis_knots.place_knots`: seeded heights with no period, azimuths, rise outward from the
   pith), each with the look of one of the specimen's own knots, varied in scale, aspect and flips;
   the lookup multiplies the colour by the patches of the branches crossing the sample's ring
   surface there (`bake.wood.synthesis`).

Everything is seeded (`seed`), so the same call gives the same bytes. `SynthesisMap.args()` is what the
bake kernel takes; `bake.wood.synthesis.wood_gather_synthesis` is the lookup (point samples or
prefiltered footprints: each cell is a translation, so a footprint stays what it is); `materialise`
renders the enlarged specimen on a grid C times the specimen (`woodbake specimens prepare`), `lookup`
and `board` read it on any surface cut from the enlarged log (tests, figures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bake.errors import WoodbakeError
from bake.specimen.synthesis_knots import dark_enough, knot_mask, knot_patches, place_knots, source_knots
from bake.specimen.synthesis_rings import (LUM, colour_drift, column_rings, continued, frame_rows, halves,
                                           ring_boundaries, ring_frequency, ring_wander, stationary_rim,
                                           straighten, synthetic_wander, track_rings)
from bake.wood.model import Lookup, prepare_specimen
from bake.wood.prefilter import no_prefilter
from bake.wood.synthesis import (KNOT_R, KNOT_SCALE_Z, KNOT_Z0, LOW, SynthesisArgs, SynthesisParams, no_knots,
                                 render_enlarged, synthesis_points)

CELL_R = 32          # px of radius of a cell (narrow: many independent columns, whose reuses of the
                     # source rows fall at different lags)
CELL_V = 128         # px along the trunk of a cell (short: a reuse of source rows spans little)
REUSE = 8            # cells up a column within which a window read is 20 times less likely to be read again


@dataclass
class SynthesisMap:
    """The tables of one enlargement (`build`) and what they were built from."""

    shift: np.ndarray        # float32 (n,): source radius - extension radius, per px of (straightened) radius
    offsets: np.ndarray      # float32 (na, nb): source row at the start of cell (a, b)
    phase: np.ndarray        # float32 (na,): z lattice phase of radial column a
    low: np.ndarray          # float32 (H/4 + 2, W/4 + 2, 3): the specimen blurred (sigma 6 px) every 4 px (blend mean)
    wander: np.ndarray       # float32 (nbands, H): ring displacement (px of radius) of each source row, per band
    band: np.ndarray         # int32 (na,): the wander band radial column a reads
    ext_wander: np.ndarray   # float32 (nbands, n): the wander the enlarged specimen's rings follow, per px of
                             # height from params.vlo: the specimen's own inside it, synthetic beyond
    params: SynthesisParams
    factor: float
    seed: int
    rim: tuple               # source radii [lo, r_in) the rings come from
    rings: np.ndarray        # source ring boundaries (px of radius) found in the rim zone
    ext_start: int           # extension radius from which the synthetic ring sequence runs
    knot_z: np.ndarray = None     # float64 (nk,): placed branches' heights at the pith, sorted
    knots: np.ndarray = None      # float32 (nk, KNOT_COLS): the placed branches (bake.wood.synthesis.KNOT_*)
    knot_patch: np.ndarray = None  # float32 (nsrc, P, P, 3): windowed log ratio of the source knots
    ring_b: np.ndarray = None      # float64 (nr,): ring boundaries of the straightened mean profile (px)
    ring_track: np.ndarray = None  # float64 (H, nr): where each lies in each source row, less ring_b (px)

    def __post_init__(self):
        if self.knots is None:
            self.knot_z, self.knots, self.knot_patch = no_knots()

    def args(self) -> SynthesisArgs:
        return SynthesisArgs(self.shift, self.offsets, self.phase, self.low, self.wander, self.band, self.ext_wander,
                             self.params, self.knot_z, self.knots, self.knot_patch)


class _Source(NamedTuple):
    """The specimen as the synthesis reads it: frame rows mirrored away, its two half profiles."""

    img: np.ndarray          # (H, W, 3) float32 linear, row 0 bottom
    centre_u: float
    right: np.ndarray        # (H, r_in, 3): right of the centre line
    left: np.ndarray         # ... left of it, mirrored (radius growing to the right in both)
    r_in: int
    frame: tuple             # (rows at the bottom, rows at the top) that are the photo's frame


class _Rim(NamedTuple):
    """The rim zone the extension's rings come from, in the specimen straightened by the rim's wander."""

    period: float            # the ring period (px)
    wander: np.ndarray       # the rim's ring wander d(v) (px of radius per row)
    right: np.ndarray        # the straightened half profiles
    left: np.ndarray
    lo: int                  # the zone: radii [lo, hi)
    hi: int
    zone: np.ndarray         # the straightened zone, both halves' mean (rows, hi - lo, 3)
    rings: np.ndarray        # its ring boundaries (px of radius)


class _Lattice(NamedTuple):
    """The cells over (radius, z)."""

    cr: float                # a cell's extent along the radius
    cv: float                # ... along z
    ov_r: float              # the overlaps
    ov_v: float
    z_half: float            # half the enlarged log's height (plus a cell)
    z0: float                # z of the lattice's first row
    na: int                  # radial columns
    nb: int                  # cells up a column
    phase: np.ndarray        # float32 (na,): each column's z phase
    ext_col: int             # the first column reading the synthetic rings
    band: np.ndarray         # int32 (na,): the wander band each column reads


def build(pixels: np.ndarray, centre_u: float, factor: float, seed: int = 0) -> SynthesisMap:
    """The synthesis map of a radial specimen (H, W, 3 linear, row 0 bottom) enlarged `factor` times."""
    src = _source(pixels, centre_u)
    h, w = src.img.shape[:2]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 17])
    rim = _rim_zone(src)
    r_need = int(math.ceil(factor * max(centre_u, w - centre_u))) + 8
    shift, ext0 = _ring_sequence(src, rim, r_need, rng)
    lat = _lattice(src, factor, r_need, ext0, rng)
    wander, ext_wander, vlo = _wanders(src, rim, lat, r_need, rng)
    knots = knot_mask(src.img)
    offsets, ring_b, track = _windows(src, rim, lat, shift, wander, knots, rng)
    low = _blurred(src.img)
    placed, kpatch, kph = _branches(src, knots, seed, lat, float(r_need), ext0)
    reach = float(kph * placed[:, KNOT_SCALE_Z].max() * 1.0) if placed.shape[0] else 0.0
    drift, cap = colour_drift(rim.zone, rim.lo, rim.hi, rim.rings)
    f0, f1 = src.frame
    params = SynthesisParams(
        cr=float(lat.cr), cv=float(lat.cv), overlap_r=float(lat.ov_r), overlap_v=float(lat.ov_v), z0=float(lat.z0),
        r_in=float(src.r_in), h=float(h), centre_u=float(centre_u), vlo=float(vlo), max_slope=0.5,
        knot_reach=float(reach), knot_half=float(kph), drift_r=float(drift[0]), drift_g=float(drift[1]),
        drift_b=float(drift[2]), ext_start=float(ext0), drift_cap=float(cap), first_row=float(f0 + 0.5),
        end_row=float(h - f1 - 0.5))
    return SynthesisMap(np.ascontiguousarray(shift), offsets, lat.phase, low, np.ascontiguousarray(wander), lat.band,
                        ext_wander, params, float(factor), int(seed), (int(rim.lo), int(rim.hi)), rim.rings, ext0,
                        np.ascontiguousarray(placed[:, KNOT_Z0], np.float64), np.ascontiguousarray(placed),
                        np.ascontiguousarray(kpatch), ring_b, track)


def _source(pixels: np.ndarray, centre_u: float) -> _Source:
    """The specimen as the cells read it (bake.wood.synthesis._cells): its frame rows replaced by the
    rows mirrored into them, so no measure sees them; refused when too small to synthesise from."""
    img = np.asarray(pixels, np.float32)
    h = img.shape[0]
    f0, f1 = frame_rows(img)
    if f0 or f1:
        img = img.copy()
        img[:f0] = img[2 * f0 - np.arange(f0)]
        img[h - f1:] = img[2 * (h - f1 - 1) - np.arange(h - f1, h)]
    right, left, r_in = halves(img, centre_u)
    if r_in < 32 or h < 64:
        raise WoodbakeError(f"the specimen's usable radius ({r_in} px) or height ({h} px) is too small to synthesise "
                            "from: use --enlarge bspline")
    return _Source(img, centre_u, right, left, r_in, (f0, f1))


def _rim_zone(src: _Source) -> _Rim:
    """The rim zone in the straightened specimen: stationary in every band of rows, and inside the
    image at every row once the wander is put back; its ring period, wander and ring boundaries."""
    right, left, r_in = src.right, src.left, src.r_in
    h = src.img.shape[0]
    lo0 = stationary_rim(right, left)
    period = 1.0 / max(ring_frequency((right[:, lo0:] + left[:, lo0:]) * 0.5), 1e-3)
    d_rim = ring_wander((right[:, lo0:], left[:, lo0:]), period)
    straight = straighten(src.img, src.centre_u, d_rim)
    sr, sl, _ = halves(straight, src.centre_u)
    nbd = max(1, h // 256)
    lo = max(stationary_rim(sr[j * h // nbd:(j + 1) * h // nbd], sl[j * h // nbd:(j + 1) * h // nbd])
             for j in range(nbd))
    hi = int(math.floor(r_in - max(0.0, float(d_rim.max())) - 1))
    lo = int(max(0, min(lo, hi - max(24, 4 * period))))
    zone = (sr[:, lo:hi] + sl[:, lo:hi]) * 0.5
    prof = (zone @ LUM).mean(axis=0)
    return _Rim(period, d_rim, sr, sl, lo, hi, zone, ring_boundaries(prof, period) + lo)


def _ring_sequence(src: _Source, rim: _Rim, r_need: int, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """(shift (r_need + 1,) float32, the radius the extension starts at): the ring table of step 1."""
    b, lo, r_in, period = rim.rings, rim.lo, src.r_in, rim.period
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
    return shift, ext0


def _lattice(src: _Source, factor: float, r_need: int, ext0: int, rng: np.random.Generator) -> _Lattice:
    """The cells over (radius, z) of step 2, each column's z phase seeded (the columns reading the
    specimen's own rings keep phase 0, so their cells cover it in place)."""
    r_in, h = src.r_in, src.img.shape[0]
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
    return _Lattice(cr, cv, ov_r, ov_v, z_half, z0, na, nb, phase, ext_col, band)


def _wanders(src: _Source, rim: _Rim, lat: _Lattice, r_need: int, rng: np.random.Generator):
    """(wander (bands, H) of the source rows, ext_wander (bands', rows) the enlarged log's rings follow,
    the height vlo of ext_wander's first row): each inner column's own wander, the rim's for the rest."""
    right, left, period, h = src.right, src.left, rim.period, src.img.shape[0]
    cr, cv, ext_col = lat.cr, lat.cv, lat.ext_col
    wander = np.zeros((ext_col + 1, h), np.float32)
    for a in range(ext_col):
        r0, r1 = int(a * cr), int(min((a + 1) * cr, src.r_in))
        wander[a] = ring_wander((right[:, r0:r1], left[:, r0:r1]), period) if r1 - r0 >= 8 else 0.0
    wander[ext_col] = rim.wander
    # the wander the rings follow: each band's own inside the specimen's height, synthetic beyond, the
    # two cross-faded over 2 cells at either end (the specimen's own continued there with its slope at
    # the end, levelling off over a cell: mirrored, every ring would fold in a V at the specimen's ends)
    vlo = int(math.floor(0.5 * h - lat.z_half - 2 * cv))
    nrow = int(math.ceil(2 * lat.z_half + 4 * cv)) + 2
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
    return wander, ext_wander, vlo


def _windows(src: _Source, rim: _Rim, lat: _Lattice, shift: np.ndarray, wander: np.ndarray, knots: np.ndarray,
             rng: np.random.Generator):
    """(offsets (na, nb): the source row each cell reads, ring_b, ring_track): every ring of the
    specimen's radius tracked row by row, so that the join of two cells is chosen where their rings
    meet (each tap places ring k at its row's position less the column's wander)."""
    img = src.img
    h, w = img.shape[:2]
    lum = img @ LUM
    u = int(round(src.centre_u))
    margin = int(0.5 * lat.ov_v) + 4
    cand = np.arange(margin, int(h - lat.cv - margin) + 1, 4)
    if cand.size == 0:
        raise WoodbakeError(f"the specimen ({h} px high) is too short to synthesise from: use --enlarge bspline")
    offsets = np.zeros((lat.na, lat.nb), np.float32)
    bt = ring_boundaries(((rim.right + rim.left) * 0.5 @ LUM).mean(axis=0), rim.period)
    track = track_rings(((src.right + src.left) * 0.5) @ LUM, bt, rim.wander, rim.period) - bt[None, :]
    for a in range(lat.na):
        rs, rpos = column_rings(a, lat.cr, lat.ov_r, shift, src.r_in, bt, track, wander[lat.band[a]])
        cols = np.unique(np.concatenate([u + rs, u - 1 - rs]))
        cols = cols[(cols >= 0) & (cols < w)]
        krow = knots[:, cols].any(axis=1).astype(np.int32)
        ck = np.concatenate([[0], np.cumsum(krow)])
        # the mean luminance of these source columns round each row (over the join's blend, ov_v):
        # a cell's window starts near the level where the cell below it ends
        misfit = _join_misfit(lum[:, cols].mean(axis=1), rpos, max(1, int(0.5 * lat.ov_v)))
        bad = ck[np.minimum(cand + int(lat.cv) + margin, h)] - ck[cand - margin]
        ok = cand[bad == 0] if (bad == 0).any() else cand[bad <= np.quantile(bad, 0.1)]
        _column_windows(offsets[a], a, lat, h, ok, misfit, rng)
    return offsets, bt, track


def _join_misfit(colmean: np.ndarray, rpos: np.ndarray, half: int):
    """misfit(x, y): the (level, rings) misfit of windows starting (or ending) at rows x against row y,
    each squared over the candidates' lower-quartile misfit (the join's weight is exp(-both)); the
    level is `colmean` (a column's mean luminance per row) over 2 `half` rows, the rings `rpos`."""
    h = colmean.size
    rmean = np.concatenate([[0.0], np.cumsum(colmean)])

    def level(x):
        x = np.clip(np.asarray(x, np.int64), half, h - half)
        return (rmean[x + half] - rmean[x - half]) / (2 * half)

    def misfit(x, y):
        gap = np.abs(level(x) - level(y))
        rg = (np.abs(rpos[np.clip(np.asarray(x, np.int64), 0, h - 1)] - rpos[int(np.clip(y, 0, h - 1))][None, :])
              .mean(axis=1) if rpos.shape[1] else np.zeros(np.size(x)))
        return (gap / (np.quantile(gap, 0.25) + 1e-9)) ** 2, (rg / (np.quantile(rg, 0.25) + 0.05)) ** 2

    return misfit


def _column_windows(row: np.ndarray, a: int, lat: _Lattice, h: int, ok: np.ndarray, misfit, rng) -> None:
    """The source rows of radial column a's cells into `row` (nb,): the specimen itself where a cell of
    an inner column covers it, else a seeded choice among the knot-free windows starting at rows `ok`."""
    used: list = []
    for bi in range(lat.nb):
        zb = lat.z0 + lat.phase[a] + bi * lat.cv
        if a < lat.ext_col and -0.5 * h - 1e-6 <= zb < 0.5 * h - 1e-6:
            row[bi] = zb + 0.5 * h            # the specimen itself
            used.append(row[bi])
            continue
        wgt = np.ones(ok.size)
        if used:
            # windows whose level at the join is near the cell below's are likelier (a row-mean
            # step is a level jump at a join), and those whose rings meet its rings (a ring a px
            # off at a join is, on a face tangent to the rings, an eye that jumps), by soft
            # weights: a hard choice of the best join would follow the source in order (smooth
            # along the grain), and a hard shortlist cycles through a few windows in a short
            # specimen: a repeat at one lag
            lv, rg = misfit(ok, used[-1] + lat.cv)
            wgt = (np.exp(-lv) + 1e-12) * np.exp(-rg)
            for prev in used[-REUSE:]:        # a window read again k cells up repeats at lag k cv
                wgt[np.abs(ok - prev) < 0.5 * lat.cv] *= 0.05
            wgt[np.abs(ok - (used[-1] + lat.cv)) < 0.5 * lat.cv] = 0.0   # reading on in order is tiling
            if wgt.sum() <= 0.0:
                wgt = np.ones(ok.size)
        zn = zb + lat.cv                      # the cell above is the specimen itself: meet it too
        if a < lat.ext_col and -0.5 * h - 1e-6 <= zn < 0.5 * h - 1e-6:
            lv, rg = misfit(ok + lat.cv, zn + 0.5 * h)
            wgt = wgt * np.exp(-rg - lv)
            wgt = wgt if wgt.sum() > 0.0 else np.ones(ok.size)
        s = float(ok[int(rng.choice(ok.size, p=wgt / wgt.sum()))])
        row[bi] = s
        used.append(s)


def _blurred(img: np.ndarray) -> np.ndarray:
    """The blend's local mean: the specimen blurred (sigma 6 px), sampled every LOW px."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    h, w = img.shape[:2]
    blur = ndimage.gaussian_filter(img, (6.0, 6.0, 0.0), mode="nearest")
    return np.ascontiguousarray(blur[np.clip(np.arange(0, h + 8, LOW), 0, h - 1)][:, np.clip(np.arange(0, w + 8, LOW),
                                                                                              0, w - 1)], np.float32)


def _branches(src: _Source, knots: np.ndarray, seed: int, lat: _Lattice, r_need: float, ext0: int):
    """(placed branches (nk, KNOT_COLS), the source knots' patches, their half size): step 3, on its own
    random stream (the cells stay as they were)."""
    img, h = src.img, src.img.shape[0]
    krng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 23])
    sources = source_knots(img, src.centre_u, mask=knots)
    if sources:
        kpatch, kph = knot_patches(img, sources)
        keep = dark_enough(kpatch)
        sources = [k for k, ok in zip(sources, keep) if ok]
        kpatch = np.ascontiguousarray(kpatch[keep]) if sources else no_knots()[2]
    if not sources:
        kpatch, kph = no_knots()[2], 0.0
    placed = place_knots(sources, h, lat.z_half, r_need, ext0 + lat.ov_r, 0.5 * h + lat.ov_v, krng)
    return placed, kpatch, kph


def materialise(pixels: np.ndarray, centre_u: float, smap: SynthesisMap, max_pixels: int | None = None,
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
    spec4 = prepare_specimen(pixels)
    render_enlarged(spec4, smap.args(), no_prefilter().args(spec4), nh, uc_out, out, i0)
    return out, uc_out - i0


def lookup(pixels: np.ndarray, centre_u: float, smap: SynthesisMap, r, z, wt, mode: int = 1) -> np.ndarray:
    """The enlarged log at ring radii r, heights z (px from the specimen's middle) and azimuths wt
    (theta / pi), broadcast together, looked up as a bake looks it up (eq. 1-3, mode 1 = blend):
    float32 (..., 3) linear. Any surface cut from the enlarged log (boards, ring surfaces; tests)."""
    r, z, wt = np.broadcast_arrays(np.asarray(r, np.float64), np.asarray(z, np.float64), np.asarray(wt, np.float32))
    uc = float(centre_u)
    u1 = (uc - r).astype(np.float32).ravel()
    u2 = (uc + r).astype(np.float32).ravel()
    v = (0.5 * pixels.shape[0] + z).astype(np.float32).ravel()
    out = np.empty((u1.size, 3), np.float32)
    spec4 = prepare_specimen(pixels)
    synthesis_points(spec4, smap.args(), no_prefilter().args(spec4), mode,
                     Lookup(u1, u2, v, np.ascontiguousarray(wt.ravel())), 0.0, out)
    return out.reshape(r.shape + (3,))


def board(pixels: np.ndarray, centre_u: float, smap: SynthesisMap, distance: float, half_width: float,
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
