"""Separable low-passes of 2-D float32 images, edges replicated: a sampled Gaussian, running-sum boxes
and their cascade. The PBR maps' latewood indicator and relief need them once per bake; compiled here
(one small kernel) rather than taken from scipy.ndimage, whose import alone cost every default bake
~0.3 s. The same weights and modes as scipy's `gaussian_filter` / `uniform_filter1d` (mode="nearest",
truncate 4), accumulated in float64: the results agree with scipy's to a float32 rounding."""

from __future__ import annotations

import numpy as np
from numba import njit

EXACT_SIGMA = 12.0   # gaussian_blur: a sampled Gaussian up to this sigma (px), boxes beyond (the cheaper there)


@njit(cache=True, error_model="numpy")
def _filter(src, weights, width, axis):
    """src (H, W) float32 filtered along `axis` with edges replicated: by `weights` (odd length, a
    correlation) when width == 0, else by a box of odd `width` through running sums (its cost does
    not grow with the width). Float64 sums; the inner loops run over contiguous rows either way."""
    h, w = src.shape
    out = np.empty((h, w), np.float32)
    r = (weights.shape[0] // 2) if width == 0 else width // 2
    if axis == 1:                                        # along each row
        line = np.empty(w + 2 * r, np.float64)
        acc = np.empty(w, np.float64)
        for j in range(h):
            for i in range(w + 2 * r):                   # the row, edges replicated
                line[i] = src[j, min(max(i - r, 0), w - 1)]
            if width == 0:
                acc[:] = 0.0
                for t in range(weights.shape[0]):
                    wt = weights[t]
                    for i in range(w):
                        acc[i] += wt * line[i + t]
            else:
                s = 0.0
                for i in range(width):
                    s += line[i]
                acc[0] = s
                for i in range(1, w):
                    s += line[i + width - 1] - line[i - 1]
                    acc[i] = s
                for i in range(w):
                    acc[i] /= width
            for i in range(w):
                out[j, i] = acc[i]
        return out
    acc = np.zeros(w, np.float64)                         # down the columns, a whole row at a time
    if width == 0:
        for i in range(h):
            acc[:] = 0.0
            for t in range(weights.shape[0]):
                wt = weights[t]
                row = min(max(i + t - r, 0), h - 1)
                for x in range(w):
                    acc[x] += wt * src[row, x]
            for x in range(w):
                out[i, x] = acc[x]
        return out
    for t in range(-r, r + 1):                            # the running sum's first window
        row = min(max(t, 0), h - 1)
        for x in range(w):
            acc[x] += src[row, x]
    for i in range(h):
        if i > 0:
            add = min(i + r, h - 1)
            sub = min(max(i - r - 1, 0), h - 1)
            for x in range(w):
                acc[x] += np.float64(src[add, x]) - np.float64(src[sub, x])
        for x in range(w):
            out[i, x] = acc[x] / width
    return out


_NO_WEIGHTS = np.zeros(1, np.float64)


def box1d(img: np.ndarray, width: int, axis: int) -> np.ndarray:
    """scipy.ndimage.uniform_filter1d(img, width, axis, mode="nearest") for odd `width`, float32."""
    return _filter(np.ascontiguousarray(img, np.float32), _NO_WEIGHTS, int(width) | 1, int(axis))


def gaussian_weights(sigma: float) -> np.ndarray:
    """The sampled Gaussian scipy's gaussian_filter uses: radius int(4 sigma + 0.5), normalised."""
    r = int(4.0 * float(sigma) + 0.5)
    x = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-0.5 * x * x / (float(sigma) ** 2))
    return w / w.sum()


def box_widths(sigma: float, n: int = 4) -> list[int]:
    """Odd widths of `n` successive box filters whose cascade has variance sigma^2 (Kovesi's rule: boxes
    of width wl and wl + 2; a box of width w has variance (w^2 - 1) / 12)."""
    wl = int(np.floor(np.sqrt(12.0 * sigma * sigma / n + 1.0)))
    wl -= 1 - wl % 2
    m = int(round((12.0 * sigma * sigma - n * wl * wl - 4 * n * wl - 3 * n) / (-4.0 * wl - 4.0)))
    return [wl] * m + [wl + 2] * (n - m)


def gaussian_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian low-pass of a 2-D image, edges replicated. Up to EXACT_SIGMA px the sampled Gaussian;
    beyond, four box filters per axis of the same variance (running sums, so the cost does not grow
    with sigma: the sampled kernel's 8 sigma taps took 2.3 s on a 32^2 bake's 2-Mpx specimen, the boxes
    0.2 s). The cascade is a smooth bell with a continuous gradient (the normal map is that gradient),
    its impulse response within 4-9 % of the Gaussian's peak."""
    out = np.ascontiguousarray(img, np.float32)
    if sigma <= EXACT_SIGMA:
        wts = gaussian_weights(sigma)
        for axis in (0, 1):
            out = _filter(out, wts, 0, axis)
        return out
    for axis in (0, 1):
        for width in box_widths(sigma):
            out = _filter(out, _NO_WEIGHTS, width, axis)
    return out
