"""Centre line (pith line) detection for radial wood specimens, whether a photo has stripes to find
it by, and lighting flattening.

A radial specimen is mirrored about the vertical line ``u = centre_u``: pixel column ``i``
(centre ``i + 0.5``) matches column ``j`` when ``i + j + 1 = 2 * centre_u``.  The detector
high-passes every band of rows, computes the mirror correlation of each band with itself for
every candidate axis at once (a self-*convolution*, done by FFT: ``sum_i f[i] f[n - i]`` peaks at
``n = 2 * centre_u - 1``), normalises it by the energy of the overlapping part so that it is a
correlation coefficient in [-1, 1], and takes the best axis in the middle 80 % of the width,
refined to sub-pixel with a parabola through the peak.
"""

from __future__ import annotations

import numpy as np

_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float64)


def luminance(img: np.ndarray) -> np.ndarray:
    """(H, W) luminance of an (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) image (values as given)."""
    a = np.asarray(img, dtype=np.float64)
    if a.ndim == 2:
        return a
    if a.ndim != 3:
        raise ValueError(f"expected an (H, W) or (H, W, C) image, got shape {a.shape}")
    if a.shape[2] >= 3:
        return a[..., :3] @ _LUMA
    return a[..., 0]


def _low_pass(y: np.ndarray, sigma_px: float) -> np.ndarray:
    """Large-sigma gaussian blur that reproduces linear ramps exactly, also at the borders.

    The image is block-averaged (cheap for large sigma), padded with an odd (point) reflection,
    which continues a linear function linearly, blurred, and brought back to full size with
    bilinear interpolation.
    """
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    h, w = y.shape
    f = int(max(1, min(sigma_px / 6.0, h / 8.0, w / 8.0)))
    hb, wb = h // f, w // f
    small = y[: hb * f, : wb * f].reshape(hb, f, wb, f).mean(axis=(1, 3))
    s = sigma_px / f
    pad = int(np.ceil(3.0 * s)) + 1
    padded = np.pad(small, pad, mode="reflect", reflect_type="odd")
    blurred = ndimage.gaussian_filter(padded, s, mode="nearest", truncate=3.0)[pad:-pad, pad:-pad]
    # block k has its centre at pixel coordinate k * f + f / 2; one odd-reflected layer lets the
    # bilinear interpolation extrapolate linearly over the border half-blocks and leftover pixels
    p1 = np.pad(blurred, 2, mode="reflect", reflect_type="odd")
    iy = (np.arange(h) + 0.5 - f / 2.0) / f + 2.0
    ix = (np.arange(w) + 0.5 - f / 2.0) / f + 2.0
    gy, gx = np.meshgrid(iy, ix, indexing="ij")
    return ndimage.map_coordinates(p1, [gy, gx], order=1, mode="nearest")


def flatten_lighting(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Divide out low-frequency uneven lighting.

    The luminance is blurred with a gaussian of ``sigma_px`` (large, e.g. a quarter of the image
    width); the image is divided by it and rescaled so that its mean luminance stays the same.
    Returns an image of the same shape and dtype class (float).
    """
    a = np.asarray(img, dtype=np.float64)
    y = luminance(a)
    low = _low_pass(y, float(sigma_px))
    mean = float(y.mean())
    low = np.maximum(low, 1e-3 * max(mean, 1e-6))
    gain = 1.0 / low
    gain *= mean / max(float((y * gain).mean()), 1e-12)  # keep the mean luminance
    out = a * (gain[..., None] if a.ndim == 3 else gain)
    return out.astype(np.float32) if np.asarray(img).dtype == np.float32 else out


def _mirror_ncc(rows: np.ndarray) -> np.ndarray:
    """Normalised mirror correlation for every axis n = i + j (i, j column indices), summed over rows.

    Returns ncc[n] for n in 0 .. 2W-2, where ncc[n] = sum_rows sum_i f[i] f[n-i] / sum_rows E(n)
    and E(n) is the energy of the columns that have a mirror partner inside the image.
    """
    h, w = rows.shape
    nfft = 1 << int(np.ceil(np.log2(2 * w)))
    spec = np.fft.rfft(rows, nfft, axis=1)
    conv = np.fft.irfft((spec * spec).sum(axis=0), nfft)[: 2 * w - 1]
    e_col = (rows * rows).sum(axis=0)
    cum = np.concatenate([[0.0], np.cumsum(e_col)])
    n = np.arange(2 * w - 1)
    lo = np.maximum(0, n - (w - 1))
    hi = np.minimum(w - 1, n)
    energy = cum[hi + 1] - cum[lo]
    return conv / np.maximum(energy, 1e-12 * max(cum[-1], 1e-300))


def detect_centre_u(img: np.ndarray, band_rows: int = 8, search: float = 0.8) -> tuple[float, float]:
    """Centre line of a radial specimen: (centre_u in px from the left, confidence in [0, 1]).

    ``img`` is (H, W) or (H, W, C), any value range, row 0 = top.  The axis is searched for in the
    middle ``search`` fraction of the width.  The confidence is the mirror correlation coefficient
    of the high-passed image about the found axis (1 = perfectly mirrored, 0 = no symmetry).
    """
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    a = np.asarray(img)
    if a.ndim not in (2, 3) or a.shape[0] < 2 or a.shape[1] < 8:
        raise ValueError(f"expected an (H, W[, C]) image at least 8 px wide, got shape {a.shape}")
    y = luminance(a)
    h, w = y.shape
    if not np.isfinite(y).all():
        y = np.nan_to_num(y)
    y = luminance(flatten_lighting(y, max(8.0, w / 6.0)))
    # bands of rows: averaging a few rows lowers the noise and the cost (rings barely move in 8 rows)
    b = max(1, min(int(band_rows), h))
    nb = h // b
    bands = y[: nb * b].reshape(nb, b, w).mean(axis=1)
    # high-pass each band: keep rings and pores, drop heartwood/sapwood and the like
    hp_sigma = max(2.0, w / 48.0)
    bands = bands - ndimage.gaussian_filter1d(bands, hp_sigma, axis=1, mode="reflect")
    # taper the outer 3 % so the image border does not act as a feature
    taper = np.ones(w)
    m = max(1, int(0.03 * w))
    ramp = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 0.5) / m)
    taper[:m] = ramp
    taper[-m:] = ramp[::-1]
    bands = bands * taper
    if not np.any(bands):
        return w / 2.0, 0.0
    ncc = _mirror_ncc(bands)
    lo_c = 0.5 * (1.0 - search) * w
    hi_c = w - lo_c
    n = np.arange(ncc.size)
    centres = (n + 1) / 2.0
    ok = (centres >= lo_c) & (centres <= hi_c)
    idx = np.nonzero(ok)[0]
    k = int(idx[np.argmax(ncc[idx])])
    delta = 0.0
    if 0 < k < ncc.size - 1:
        y0, y1, y2 = ncc[k - 1], ncc[k], ncc[k + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0:
            delta = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5))
    centre = (k + delta + 1) / 2.0
    conf = float(np.clip(ncc[k], 0.0, 1.0))
    return float(centre), conf


def has_ring_texture(img: np.ndarray, min_crossings: int = 8) -> bool:
    """Whether an image shows enough stripes across its width for a centre line to be detected:
    the median row of the high-passed luminance changes sign at least `min_crossings` times.
    (A plain or two-tone image has no mirror axis to find; it keeps the paper's w_s / 2.)"""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this

    step = max(1, img.shape[0] // 64)
    rows = luminance(img[::step])
    hp = rows - ndimage.gaussian_filter1d(rows, max(2.0, rows.shape[1] / 48.0), axis=1, mode="reflect")
    tol = 1e-3 * max(float(np.abs(rows).max()), 1e-6)
    sg = np.where(hp > tol, 1, np.where(hp < -tol, -1, 0))
    counts = [int(np.sum(np.diff(r[r != 0]) != 0)) for r in sg]
    return bool(np.median(counts) >= min_crossings)
