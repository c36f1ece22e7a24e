"""End-grain discs (cross-section photos) turned into a radial specimen plus a measured ring shape.

A disc photo shows the annual rings as closed curves round the pith. The solid-texture model of
the paper revolves a radial profile about the trunk axis and bends the rings with a sine sum
eta(theta); a disc measures both directly:

* the **pith** (x, y) in image px, top-left origin (given, or `detect_pith`: the point that the
  ring normals - the dominant gradient directions of the structure tensor - pass through, found
  by Hough voting of the normal lines and refined by robust least squares, first on a reduced
  image, then at full resolution round the estimate);
* the **ring shape** k(phi): along the ray at angle phi from the pith the rings sit k(phi) times
  farther out than on the mean profile. k is found per angular sector as the radial stretch that
  best aligns the sector's high-passed profile with the mean profile (iterated, coarse to fine,
  smoothed round the circle, normalised to mean 1);
* the **ring profile**: the colour along the aligned rays, i.e. ray(phi) sampled at k(phi) r.

`prepare_disc` returns the equivalent radial specimen image - for each radius the aligned ray
colour, mirrored about the centre line, each row using the rays round a slowly turning angle so
the grain varies slowly along the trunk - and the ring-shape table for the kernel:
``eta[j] = 1 / k(phi_j) - 1`` at ``phi_j = -pi + 2 pi j / N`` (N = `SHAPE_ANGLES`), where
``phi = atan2(y, x)`` is the full angle about the trunk axis in texture space, x to the right of
the photo and y up it (the photo is seen looking down the trunk from +z). A sample at radius r,
angle phi reads the profile at ``r (1 + eta(phi))`` (linear interpolation, periodic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from bake.errors import WoodbakeError
from bake.specimen.centreline import luminance

SHAPE_ANGLES = 360   # entries of the tabulated ring shape
RAYS = 720           # rays sampled round the pith
MIN_WINDOW = 48.0  # half size (px) of the last, innermost pith window
SECTORS = 90         # angular sectors whose profiles are aligned to the mean


@dataclass
class Disc:
    """A disc made ready: equivalent radial specimen (linear RGB, row 0 = TOP) and ring shape."""

    pixels: np.ndarray        # (H, W, 3) float32 linear, row 0 = top, centre line at W / 2
    eta: np.ndarray           # (SHAPE_ANGLES,) float32: 1 / k(phi) - 1
    k: np.ndarray             # (SHAPE_ANGLES,) ring stretch per angle (mean 1)
    pith: tuple[float, float]
    pith_detected: bool
    pith_confidence: float
    radius_px: float          # profile length (px of the photo) = the radial specimen's half width
    rim_px: np.ndarray        # (RAYS,) distance from the pith to the disc's edge per ray (px)


# ----------------------------------------------------------------------------- pith

@njit(cache=True)
def _vote(acc, xs, ys, dx, dy, w, length):
    h, wd = acc.shape
    for i in range(xs.shape[0]):
        for t in range(-length, length + 1):
            x = int(round(xs[i] + t * dx[i]))
            y = int(round(ys[i] + t * dy[i]))
            if 0 <= x < wd and 0 <= y < h:
                acc[y, x] += w[i]


def _normals(lum: np.ndarray, sigma_g: float, sigma_t: float):
    """Per pixel ring-normal direction (unit) and weight (coherence x strength) of the structure tensor."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    gy = ndimage.gaussian_filter(lum, sigma_g, order=(1, 0))
    gx = ndimage.gaussian_filter(lum, sigma_g, order=(0, 1))
    jxx = ndimage.gaussian_filter(gx * gx, sigma_t)
    jyy = ndimage.gaussian_filter(gy * gy, sigma_t)
    jxy = ndimage.gaussian_filter(gx * gy, sigma_t)
    a = 0.5 * np.arctan2(2 * jxy, jxx - jyy)
    tr = jxx + jyy
    diff = np.sqrt((jxx - jyy) ** 2 + 4 * jxy ** 2)
    coh = diff / np.maximum(tr, 1e-12)
    return np.cos(a), np.sin(a), coh * coh * np.sqrt(np.maximum(diff, 0))


def _refine_ls(xs, ys, nx, ny, w, p0, scale, iters=15):
    """Robust (Cauchy) least-squares point nearest to the lines through (xs, ys) along (nx, ny)."""
    p = np.array(p0, float)
    for _ in range(iters):
        # distance of p to each line: |cross(n, p - x)|
        d = nx * (p[1] - ys) - ny * (p[0] - xs)
        ww = w / (1.0 + (d / scale) ** 2)
        # minimise sum ww (I - n n^T)(p - x) projected: normal equations
        a11 = np.sum(ww * (1 - nx * nx))
        a12 = np.sum(ww * (-nx * ny))
        a22 = np.sum(ww * (1 - ny * ny))
        bx = np.sum(ww * ((1 - nx * nx) * xs - nx * ny * ys))
        by = np.sum(ww * (-nx * ny * xs + (1 - ny * ny) * ys))
        det = a11 * a22 - a12 * a12
        if det <= 1e-12:
            break
        p = np.array([(a22 * bx - a12 * by) / det, (a11 * by - a12 * bx) / det])
    d = nx * (p[1] - ys) - ny * (p[0] - xs)
    inl = float(np.sum(w * (np.abs(d) < scale)) / max(np.sum(w), 1e-12))
    return p, inl


def _vote_and_refine(lum, sigma_g, sigma_t, keep, scale):
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    h, w = lum.shape
    nx, ny, wt = _normals(lum, sigma_g, sigma_t)
    m = max(2, int(round(3 * sigma_t)))
    wt[:m], wt[-m:], wt[:, :m], wt[:, -m:] = 0, 0, 0, 0
    thr = np.quantile(wt, 1.0 - keep)
    yy, xx = np.nonzero(wt > thr)
    xs = xx.astype(np.float64) + 0.5
    ys = yy.astype(np.float64) + 0.5
    nxs, nys, ws = nx[yy, xx], ny[yy, xx], wt[yy, xx]
    acc = np.zeros((h, w), np.float64)
    _vote(acc, xs, ys, nxs, nys, ws, int(max(h, w)))
    acc = ndimage.gaussian_filter(acc, max(1.0, scale / 2))
    j, i = np.unravel_index(int(np.argmax(acc)), acc.shape)
    p, inl = _refine_ls(xs, ys, nxs, nys, ws, (i + 0.5, j + 0.5), scale)
    if not (0 <= p[0] < w and 0 <= p[1] < h) or math.hypot(p[0] - i - 0.5, p[1] - j - 0.5) > 4 * scale:
        p = np.array([i + 0.5, j + 0.5])   # the least squares wandered off: keep the vote's peak
    return p, inl


def detect_pith(img: np.ndarray) -> tuple[float, float, float]:
    """Pith of an end-grain disc photo: (x, y) in px, top-left origin, and a confidence in [0, 1].

    `img` is (H, W[, C]), row 0 = top. The confidence is the weighted fraction of ring normals
    passing within a few px of the found point.
    """
    lum = luminance(img)
    h, w = lum.shape
    if min(h, w) < 32:
        raise WoodbakeError(f"the disc image is {w}x{h} px: too small to find the pith; pass --pith X,Y")
    # Rings are rarely concentric: the normals of the outer rings pass through their own centres,
    # not the pith. So zoom in: each window (reduced to <= 384 px) gives an estimate, the next,
    # smaller window is centred on it, down to the innermost rings round the pith.
    cx, cy = w / 2.0, h / 2.0
    half = min(h, w) / 2.0
    inl = 0.0
    first = True
    while True:
        hx = min(half, w / 2.0)
        hy = min(half, h / 2.0)
        x0 = int(np.clip(round(cx - hx), 0, w - int(2 * hx)))
        y0 = int(np.clip(round(cy - hy), 0, h - int(2 * hy)))
        crop = lum[y0:y0 + int(2 * hy), x0:x0 + int(2 * hx)] if not first else lum
        if first:
            x0 = y0 = 0
        f = max(1, int(math.ceil(max(crop.shape) / 384)))
        hb, wb = crop.shape[0] // f, crop.shape[1] // f
        small = crop[: hb * f, : wb * f].reshape(hb, f, wb, f).mean(axis=(1, 3))
        p, inl = _vote_and_refine(small, 1.5, 4.0, 0.25, 3.0)
        cx, cy = p[0] * f + x0, p[1] * f + y0
        first = False
        if half <= MIN_WINDOW:
            break
        half = max(MIN_WINDOW, half * 0.6)
    return float(cx), float(cy), float(np.clip(inl, 0.0, 1.0))


@dataclass
class DiscEvidence:
    """What `recognise_disc` saw: whether the photo is an end-grain disc, and why."""

    is_disc: bool
    anisotropy: float             # |weighted mean of exp(2i angle)| of the ring normals: ~0 disc, ~1 stripes
    closure: float | None = None  # least, over 8 sectors round the pith, ring-normal alignment with the radius
    pith: tuple[float, float] | None = None   # the detected pith (px, top-left origin), when looked for
    pith_confidence: float | None = None
    radius_px: float | None = None            # rings measured out to this radius (rim, or the inscribed circle)
    background: bool = False                  # a uniform background beyond a rim was found

    def describe(self) -> str:
        bg = " and a uniform background beyond its rim" if self.background else ""
        return (f"closed rings round a pith at ({self.pith[0]:.0f}, {self.pith[1]:.0f}) px, "
                f"ring normals along the radius in every direction ({self.closure:.2f}){bg}")


ANISOTROPY_MAX = 0.4  # discs: 0.06 and 0.11 (the two shared disc photos); radial and board photos >= 0.71
CLOSURE_MIN = 0.7     # discs: 0.88 and 0.98 (1.0 generated); radial and board photos <= 0.37


def recognise_disc(lin_top: np.ndarray) -> DiscEvidence:
    """Whether a photo (linear RGB (H, W, 3), row 0 = top) is an end-grain disc rather than a radial cut.

    Two cheap features of the ring normals (structure-tensor directions, on the photo reduced to
    <= 384 px). First the orientation spread: a disc's closed rings face every direction, a radial
    specimen's stripes (and a board's grain) run one way, so the doubled-angle mean of the normals
    is near 0 for a disc and near 1 for stripes; only photos below `ANISOTROPY_MAX` go on. Then,
    seen from the detected pith (`detect_pith`), a disc's normals lie along the radius in *every*
    direction, while open arches cross it in some: the least, over 8 sectors, weighted mean of
    |cos(normal, radius)| inside the disc (its rim by the background mask, else the inscribed
    circle) must reach `CLOSURE_MIN`, with the rings at least 15 % of the photo across.
    """
    h, w = lin_top.shape[:2]
    f = max(1, int(math.ceil(max(h, w) / 384)))
    hb, wb = h // f, w // f
    gamma = np.sqrt(np.clip(lin_top, 0, None))
    lum = luminance(gamma)[: hb * f, : wb * f].reshape(hb, f, wb, f).mean(axis=(1, 3))
    nx, ny, wt = _normals(lum, 1.5, 4.0)
    total = float(wt.sum())
    aniso = float(abs((wt * (nx + 1j * ny) ** 2).sum()) / total) if total > 0 else 1.0
    if aniso >= ANISOTROPY_MAX:
        return DiscEvidence(False, aniso)
    x, y, conf = detect_pith(gamma)
    mask = _disc_mask(lin_top, (x, y))
    phis = -math.pi + 2 * math.pi * (np.arange(72) + 0.5) / 72
    rim = float(np.median(_rim(mask, (x, y), phis, math.hypot(h, w))))
    if mask is None:
        rim = min(rim, x, w - x, y, h - y)
    px, py, rmax = x / f, y / f, rim / f
    yy, xx = np.mgrid[0:hb, 0:wb] + 0.5
    dx, dy = xx - px, yy - py
    r = np.hypot(dx, dy)
    sel = (r > 4) & (r < 0.9 * rmax)
    if mask is not None:
        sel &= mask[: hb * f: f, : wb * f: f]
    align = np.abs(nx * dx + ny * dy) / np.maximum(r, 1e-9)
    sector = ((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * 8).astype(int) % 8
    vals = []
    for k in range(8):
        m = sel & (sector == k)
        ww = wt[m]
        vals.append(float((align[m] * ww).sum() / ww.sum()) if m.any() and ww.sum() > 0 else 0.0)
    closure = min(vals)
    big = rmax >= max(12.0, 0.15 * min(hb, wb))   # rings round a point well inside the photo, not at its edge
    return DiscEvidence(bool(closure >= CLOSURE_MIN and big), aniso, closure, (float(x), float(y)), float(conf),
                        float(rim), mask is not None)


# ----------------------------------------------------------------------------- polar sampling

def _disc_mask(lin: np.ndarray, pith: tuple[float, float]) -> np.ndarray | None:
    """Foreground (disc) mask: pixels unlike the border's background colour, holes filled,
    the component holding the pith. None when no clear background is found."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    h, w = lin.shape[:2]
    f = max(1, int(math.ceil(max(h, w) / 512)))
    hb, wb = h // f, w // f
    small = lin[: hb * f, : wb * f].reshape(hb, f, wb, f, 3).mean(axis=(1, 3))
    b = max(2, min(hb, wb) // 40)
    border = np.concatenate([small[:b].reshape(-1, 3), small[-b:].reshape(-1, 3),
                             small[:, :b].reshape(-1, 3), small[:, -b:].reshape(-1, 3)])
    bg = np.median(border, axis=0)
    spread = np.median(np.abs(border - bg), axis=0).sum() + 1e-3
    dist = np.abs(small - bg).sum(axis=2)
    sm = ndimage.gaussian_filter(dist, 2.0)
    thr = max(4.0 * spread, 0.5 * np.quantile(sm, 0.5))
    fg = ndimage.binary_opening(sm > thr, iterations=2)
    fg = ndimage.binary_fill_holes(ndimage.binary_closing(fg, iterations=3))
    lab, _ = ndimage.label(fg)
    pj = int(np.clip(pith[1] / f, 0, hb - 1))
    pi = int(np.clip(pith[0] / f, 0, wb - 1))
    if lab[pj, pi] == 0:
        return None
    comp = lab == lab[pj, pi]
    if comp.mean() > 0.97:   # no background to speak of
        return None
    full = np.zeros((h, w), bool)
    full[: hb * f, : wb * f] = np.repeat(np.repeat(comp, f, axis=0), f, axis=1)
    full[hb * f:] = full[hb * f - 1:hb * f] if hb * f < h else full[hb * f:]
    full[:, wb * f:] = full[:, wb * f - 1:wb * f] if wb * f < w else full[:, wb * f:]
    return full


def _polar(chan: np.ndarray, pith, phis, radii) -> np.ndarray:
    """Samples (len(phis), len(radii)) of an image channel along rays; phi counter-clockwise, y up."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    xs = pith[0] + np.cos(phis)[:, None] * radii[None, :] - 0.5
    ys = pith[1] - np.sin(phis)[:, None] * radii[None, :] - 0.5
    return ndimage.map_coordinates(chan, [ys, xs], order=1, mode="nearest")


def _rim(mask: np.ndarray | None, pith, phis, rmax: float) -> np.ndarray:
    """Distance from the pith to the first background pixel (or the image border) along each ray."""
    h, w = (mask.shape if mask is not None else (None, None))
    radii = np.arange(0.0, rmax, 1.0)
    xs = pith[0] + np.cos(phis)[:, None] * radii[None, :]
    ys = pith[1] - np.sin(phis)[:, None] * radii[None, :]
    inside = (xs >= 0) & (ys >= 0)
    if mask is not None:
        inside &= (xs < w) & (ys < h)
        xi = np.clip(xs.astype(int), 0, w - 1)
        yi = np.clip(ys.astype(int), 0, h - 1)
        inside &= mask[yi, xi]
    out = np.argmin(inside, axis=1).astype(float)
    out[inside.all(axis=1)] = rmax
    return out


def _hp(p: np.ndarray, sigma: float) -> np.ndarray:
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    q = p - ndimage.gaussian_filter1d(p, sigma, axis=-1, mode="nearest")
    return q / np.maximum(np.sqrt((q * q).mean(axis=-1, keepdims=True)), 1e-9)


def _circ_smooth(k: np.ndarray, sigma: float) -> np.ndarray:
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    return ndimage.gaussian_filter1d(k, sigma, mode="wrap")


def ring_shape(lum_polar: np.ndarray, radius: float, iters: int = 4) -> np.ndarray:
    """Ring stretch k per ray (mean 1): ray a's profile at k[a] r matches the mean profile at r.

    `lum_polar` is (rays, radii) luminance sampled 1 px apart from the pith out to past
    ``radius * max k``. Sectors of rays are averaged, aligned coarse to fine, and k is smoothed
    round the circle.
    """
    n_rays, n_r = lum_polar.shape
    per = max(1, n_rays // SECTORS)
    ns = n_rays // per
    sect = lum_polar[: ns * per].reshape(ns, per, n_r).mean(axis=1)
    rr = np.arange(n_r, dtype=float)
    r_lo, r_hi = 0.08 * radius, radius
    grid_r = np.linspace(r_lo, r_hi, 400)
    k = np.ones(ns)
    span = 0.35
    for it, sig in enumerate(np.geomspace(radius / 12, max(radius / 200, 1.0), iters)):
        hp = _hp(sect, sig)
        aligned = np.stack([np.interp(grid_r * k[a], rr, hp[a]) for a in range(ns)])
        mean = aligned.mean(axis=0)
        mean = (mean - mean.mean()) / max(mean.std(), 1e-9)
        cands = np.linspace(1 - span, 1 + span, 141)
        for a in range(ns):
            prof = np.stack([np.interp(grid_r * k[a] * c, rr, hp[a]) for c in cands])
            prof = prof - prof.mean(axis=1, keepdims=True)
            prof /= np.maximum(prof.std(axis=1, keepdims=True), 1e-9)
            score = prof @ mean
            j = int(np.argmax(score))
            bk = k[a] * cands[j]
            k[a] = bk
        k = _circ_smooth(np.log(k), max(1.0, ns / 90)) if it < iters - 1 else np.log(k)
        k = np.exp(k - k.mean())
        span = max(0.04, span * 0.45)
    k = np.exp(_circ_smooth(np.log(k), max(1.0, ns / 120)))
    k /= k.mean()
    # back to one value per ray (sector centres are at (s + 0.5) per - 0.5)
    centres = (np.arange(ns) + 0.5) * per - 0.5
    ext = np.concatenate([centres - n_rays, centres, centres + n_rays])
    kk = np.interp(np.arange(n_rays), ext, np.tile(k, 3))
    return kk


def prepare_disc(lin_top: np.ndarray, pith: tuple[float, float] | None = None,
                 height_factor: float = 2.0) -> Disc:
    """Turn a disc photo (linear RGB (H, W, 3), row 0 = top) into an equivalent radial specimen
    and a tabulated ring shape. `pith` is (x, y) in px, top-left origin; None = detect it."""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this
    h, w = lin_top.shape[:2]
    detected = pith is None
    conf = 1.0
    if detected:
        px, py, conf = detect_pith(np.sqrt(np.clip(lin_top, 0, None)))
        pith = (px, py)
    px, py = float(pith[0]), float(pith[1])
    if not (0 <= px < w and 0 <= py < h):
        raise WoodbakeError(f"pith ({px:g}, {py:g}) lies outside the {w}x{h} px disc image: "
                            "pass --pith X,Y inside it (px, top-left origin)")
    mask = _disc_mask(lin_top, (px, py))
    rmax = math.hypot(max(px, w - px), max(py, h - py))
    phis = -math.pi + 2 * math.pi * (np.arange(RAYS) + 0.5) / RAYS
    rim = _rim(mask, (px, py), phis, rmax)
    if mask is None:   # no background: the inscribed circle about the pith
        rim = np.minimum(rim, min(px, w - px, py, h - py))
    r_guess = float(np.quantile(rim, 0.1))
    if r_guess < 16:
        raise WoodbakeError(f"the disc round the pith ({px:g}, {py:g}) is only {r_guess:.0f} px across: "
                            "check --pith (px, top-left origin) or use a larger photo")
    lum = luminance(np.sqrt(np.clip(lin_top, 0, None)))
    n_r = int(math.ceil(rmax)) + 2
    radii = np.arange(n_r, dtype=float)
    lp = _polar(lum, (px, py), phis, radii)
    # beyond the rim, hold the last in-disc value (no background edges in the alignment)
    idx = np.minimum(np.arange(n_r)[None, :], np.maximum(rim[:, None].astype(int) - 3, 1))
    lp = np.take_along_axis(lp, idx, axis=1)
    k = ring_shape(lp, 0.92 * r_guess)
    radius = float(np.floor(0.96 * np.quantile(rim / k, 0.05)))
    # the aligned colour rays: ray a at k[a] r, r = 0 .. radius
    r_out = np.arange(int(radius)) + 0.5
    xs = px + np.cos(phis)[:, None] * k[:, None] * r_out[None, :] - 0.5
    ys = py - np.sin(phis)[:, None] * k[:, None] * r_out[None, :] - 0.5
    rays = np.stack([ndimage.map_coordinates(lin_top[..., c], [ys, xs], order=1, mode="nearest")
                     for c in range(3)], axis=-1)          # (RAYS, R, 3)
    inside = (k[:, None] * r_out[None, :]) < (rim[:, None] - 1)
    # each row of the radial specimen averages the rays round a slowly turning angle (computed at
    # `key` angles and interpolated along the trunk)
    nh = int(round(height_factor * 2 * radius))
    key = 180
    key_phi = 2 * math.pi * np.arange(key) / key - math.pi
    sig = math.radians(6.0)
    d = (phis[None, :] - key_phi[:, None] + math.pi) % (2 * math.pi) - math.pi
    wts = np.exp(-0.5 * (d / sig) ** 2)                    # (key, RAYS)
    nr = rays.shape[1]
    num = (wts @ (rays * inside[..., None]).reshape(RAYS, -1)).reshape(key, nr, 3)
    den = (wts @ inside.astype(float))[..., None]
    mean_all = (rays * inside[..., None]).sum(axis=0) / np.maximum(inside.sum(axis=0), 1)[:, None]
    prof = np.where(den > 1e-3, num / np.maximum(den, 1e-12), mean_all[None])
    t = np.arange(nh) * (key / nh)
    j0 = np.floor(t).astype(int)
    fr = (t - j0)[:, None, None]
    half = prof[j0 % key] * (1 - fr) + prof[(j0 + 1) % key] * fr
    img = np.concatenate([half[:, ::-1], half], axis=1).astype(np.float32)   # mirrored about the centre
    eta_rays = 1.0 / k - 1.0
    tab_phi = -math.pi + 2 * math.pi * np.arange(SHAPE_ANGLES) / SHAPE_ANGLES
    ext_phi = np.concatenate([phis - 2 * math.pi, phis, phis + 2 * math.pi])
    eta = np.interp(tab_phi, ext_phi, np.tile(eta_rays, 3)).astype(np.float32)
    ktab = np.interp(tab_phi, ext_phi, np.tile(k, 3)).astype(np.float32)
    return Disc(np.ascontiguousarray(img), eta, ktab, (px, py), detected, float(conf), radius, rim)
