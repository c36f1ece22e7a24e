"""Measures of an enlarged specimen against the specimen itself (eq. 7 by synthesis).

All take linear RGB (rows, cols, 3) float arrays with row 0 at the bottom (the order of
`Specimen.pixels` and of `bake.specimen.synthesis.materialise`), the grain running along the rows' axis (v).

- `repetition_rerise`: luminance high-passed at sigma = 8 px, autocorrelation along v summed over the
  columns, at lags 64 px ... h/2: the largest rise above the running minimum. A texture that repeats
  along the trunk rises again at its period; a stationary, non-repeating one only decays.
- `row_mean_step`: the largest step of the row-mean luminance (blurred sigma = 2 px) over its median
  step: a block structure along the trunk gives one big step per block join.
- `ring_frequency` (bake.specimen.synthesis_rings): rings per px across the radius; `ring_frequency_in_strips`
  reads a wide image in strips of a given width, so that two profiles compare at the same width.
- `knots` / `knot_similarity`: dark blobs against the rings (bake.specimen.synthesis_knots.knot_mask, knot-sized) and
  the largest normalised correlation between any two of their luminance patches (a copied knot
  correlates near 1 with its original).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from bake.specimen.synthesis_knots import knot_mask
from bake.specimen.synthesis_rings import ring_frequency

LUM = np.array([0.2126, 0.7152, 0.0722])


def luminance(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img, np.float64)
    return a @ LUM if a.ndim == 3 else a


def repetition_rerise(img: np.ndarray, sigma: float = 8.0, min_lag: int = 64) -> float:
    """Largest re-rise of the v-autocorrelation (summed over columns, 1 at lag 0) above its running
    minimum, over lags min_lag .. h/2 (0 for a texture that never comes back)."""
    y = luminance(img)
    y = y - ndimage.gaussian_filter(y, sigma, mode="reflect")
    h = y.shape[0]
    n = 1 << int(np.ceil(np.log2(2 * h)))
    f = np.fft.rfft(y, n, axis=0)
    ac = np.fft.irfft((f * np.conj(f)).real, n, axis=0)[:h].sum(axis=1)
    ac = ac / (np.arange(h, 0, -1) / h)           # unbiased: each lag over the rows it has
    ac = ac / max(ac[0], 1e-30)
    seg = ac[min_lag:h // 2 + 1]
    if seg.size < 2:
        return 0.0
    run = np.minimum.accumulate(seg)
    return float((seg - run).max())


def ring_frequency_in_strips(img: np.ndarray, width: int, highpass_px: float) -> float:
    """`ring_frequency` of img read in strips `width` px wide across the radius (their mean): a strip's
    ends add crossings of the high-pass (~5 % on a 59 px rim), so a wide extension compares with a
    narrow rim only at the rim's width."""
    width = max(2, min(int(width), img.shape[1]))
    return float(np.mean([ring_frequency(img[:, i:i + width], highpass_px=highpass_px)
                          for i in range(0, img.shape[1] - width + 1, width)]))


def row_mean_step(img: np.ndarray, sigma: float = 2.0) -> float:
    """max / median of |step| of the row-mean luminance after a sigma px blur along v."""
    m = ndimage.gaussian_filter1d(luminance(img).mean(axis=1), sigma, mode="nearest")
    d = np.abs(np.diff(m))
    return float(d.max() / max(np.median(d), 1e-12))


def knots(img: np.ndarray, min_area: int = 20, k: float = 7.0, max_aspect: float = 1.6) -> list[tuple[int, int]]:
    """Centres (row, col) of knot-sized dark blobs: components of the synthesis's `knot_mask` of at least
    `min_area` half-resolution px whose bounding box is compact (neither side over `max_aspect` x the
    other: a knot is a round patch; a heartwood boundary bending is long along the grain)."""
    m = knot_mask(np.asarray(img, np.float32), k=k, min_area=min_area)
    lab, n = ndimage.label(m)
    out = []
    for i, sl in enumerate(ndimage.find_objects(lab)):
        hh, ww = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if max(hh, ww) <= max_aspect * min(hh, ww):
            r, c = ndimage.center_of_mass(lab[sl] == i + 1)
            out.append((int(round(sl[0].start + r)), int(round(sl[1].start + c))))
    return out


def knot_similarity(img: np.ndarray, centres, half: int = 24) -> float:
    """Largest normalised cross-correlation between the (2 half + 1)^2 luminance patches round any two
    knot centres (best over shifts of up to 4 px); 0 with fewer than two knots."""
    y = luminance(img)
    h, w = y.shape
    pad = half + 4
    pts = [(r, c) for r, c in centres if pad <= r < h - pad and pad <= c < w - pad]
    if len(pts) < 2:
        return 0.0

    def norm(p):
        p = p - p.mean()
        return p / max(np.sqrt((p * p).sum()), 1e-12)

    base = [norm(y[r - half:r + half + 1, c - half:c + half + 1]) for r, c in pts]
    best = 0.0
    for i, (r, c) in enumerate(pts):
        for j in range(len(pts)):
            if j <= i:
                continue
            for dr in range(-4, 5, 2):
                for dc in range(-4, 5, 2):
                    rr, cc = pts[j][0] + dr, pts[j][1] + dc
                    q = norm(y[rr - half:rr + half + 1, cc - half:cc + half + 1])
                    best = max(best, float((base[i] * q).sum()))
    return best
