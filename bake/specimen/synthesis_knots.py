"""Eq. 7 by synthesis, the knots: the specimen's own knots found (`knot_mask`, `source_knots`), their looks
cut out (`knot_patches`), and branches placed in the enlarged log (`place_knots`) that the lookup
(`bake.wood.synthesis`) darkens the wood by where they cross a sample's ring surface."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bake.specimen.synthesis_rings import LUM
from bake.wood.synthesis import (KNOT_COLS, KNOT_FLIP_X, KNOT_FLIP_Z, KNOT_PHI, KNOT_SCALE_X, KNOT_SCALE_Z,
                                 KNOT_SOURCE, KNOT_Z0, knot_row)


class SourceKnot(NamedTuple):
    """One of the specimen's own knots: its centre (col, row) and half sizes across and along the grain, px."""

    col: float
    row: float
    half_w: float
    half_h: float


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
    """The specimen's knots (`SourceKnot`s): compact components of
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
        found.append(SourceKnot(0.5 * (sl[1].start + sl[1].stop), 0.5 * (sl[0].start + sl[0].stop), 0.5 * ww, 0.5 * hh))
    found.sort(key=lambda k: (k.col < centre_u, k.row, k.col))       # the right half's first
    out: list = []
    for c, r, a, b in found:
        twin = 2 * centre_u - c
        if any(abs(twin - c2) < max(6.0, a) and abs(r - r2) < max(6.0, b) for c2, r2, _, _ in out):
            continue
        out.append(SourceKnot(c, r, a, b))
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
    gap = 2.0 * max(k.half_h for k in sources)
    rows: list = []
    for _ in range(n):
        for _try in range(30):
            z0 = float(rng.uniform(z_lo, z_half))
            phi = float(rng.uniform(0.0, 1.0))
            if all(abs(z0 - q[KNOT_Z0]) >= gap or abs(phi - q[KNOT_PHI]) >= 0.15 for q in rows):
                break
        else:
            continue
        slope = float(rng.uniform(s_lo, s_hi))
        for _try in range(30):
            src = int(rng.integers(len(sources)))
            sc = float(np.exp(rng.uniform(np.log(0.7), np.log(1.45))))
            asp = float(np.exp(rng.uniform(np.log(0.8), np.log(1.25)))) * math.sqrt(1 + slope * slope)
            fx, fy = float(rng.choice([-1.0, 1.0])), float(rng.choice([-1.0, 1.0]))
            if all(not (q[KNOT_SOURCE] == src and q[KNOT_FLIP_X] == fx and q[KNOT_FLIP_Z] == fy
                        and abs(math.log(q[KNOT_SCALE_X] / sc)) < 0.15
                        and abs(math.log(q[KNOT_SCALE_Z] / q[KNOT_SCALE_X] / asp)) < 0.15) for q in rows):
                break
        else:
            continue
        a, b = sources[src].half_w, sources[src].half_h
        r_start = 0.0
        top = z0 + slope * r_blk
        if top > -z_blk and z0 < z_blk:           # through the specimen's block: start where it leaves it
            r_start = min(r_blk, (z_blk - z0) / slope) if z0 + slope * r_blk > z_blk else r_blk
        ramp = 6.0 * max(a, b) * sc
        rows.append(knot_row(z0=z0, phi=phi, slope=slope, r_start=r_start, scale_x=sc, scale_z=sc * asp, flip_x=fx,
                             flip_z=fy, source=float(src), ramp=ramp))
    if not rows:
        return np.zeros((0, KNOT_COLS), np.float32)
    arr = np.array(sorted(rows, key=lambda q: q[KNOT_Z0]), np.float64)
    return arr.astype(np.float32)
