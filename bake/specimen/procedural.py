"""Synthetic radial wood specimens (photo-like logs cut through the pith).

A radial specimen is an image of width ``W`` and height ``H`` whose trunk centre line is the
vertical line ``u = centre_u`` (pixels from the left edge); the annual rings appear as vertical
stripes mirrored about that line, at radius ``r = |u - centre_u|`` from the pith, evaluated at
pixel centres ``u = i + 0.5``.  ``v`` (rows) runs along the trunk; row 0 is the TOP of the image.

Everything that makes the picture (ring positions, ring waviness, heartwood boundary, pores,
streaks, knots, ray flecks) is a function of ``(r, v)`` only, so the two halves are exact mirror
images of each other, as the revolving model of Jiang, Zhang and Xue (2006) assumes.

The picture is built like a real piece of wood:

* a growth series: ring widths that are wide near the pith and narrow towards the bark, times a
  climate random walk (an AR(1) process in log width);
* an earlywood -> latewood density profile across each ring: light, slowly darkening earlywood,
  a transition into dark latewood and a sharp boundary where the next year's earlywood starts;
* a heartwood / sapwood colour change at a (slightly wavy) radius;
* ring radii that are a smooth function of ``v`` (waviness; wandering grain for twisted logs);
* fine pores and streaks elongated along the trunk, following the distorted rings;
* optionally knots (dark ellipses with rings deflecting around them) and ray flecks.

All randomness comes from ``numpy.random.default_rng`` seeded with ``(seed, component)``, so the
same seed gives a bit-identical image.  Run ``python -m bake.specimen.procedural --all`` to regenerate the
bundled specimens in ``specimens/`` and ``specimens/catalog.json``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from scipy import ndimage

from bake.files import write_json_atomic
from bake.specimen.catalog import CATALOG_NAME
from bake.specimen.image import to_uint8, write_png
from bake.specimen.styles import PARAMS, STYLES, Style

# the writer is part of the synthesiser's public names (its images are written as 8-bit sRGB PNGs)
__all__ = ["BUNDLED", "PARAMS", "SPECIMENS_DIR", "STYLES", "generate_bundled", "knot_positions", "main",
           "ring_boundaries", "synthesize", "to_uint8", "write_png"]

# sub-stream ids for default_rng((seed, id)): keep stable so images stay reproducible
_RNG_RINGS, _RNG_WAVE, _RNG_HEART, _RNG_NOISE, _RNG_KNOTS, _RNG_RAYS = range(6)


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, stream])


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


# ---------------------------------------------------------------------------------------------
# building blocks


def ring_boundaries(style: str, seed: int, r_max: float, scale: float = 1.0) -> np.ndarray:
    """Radii (px) of the ring boundaries, from the pith (0.0) outward past ``r_max``.

    Widths follow ``rim + (pith - rim) * exp(-k / decay)`` times ``exp(AR(1) climate walk)``.
    """
    p = PARAMS[style]
    rng = _rng(seed, _RNG_RINGS)
    w_pith = p.ring_px_pith * scale
    w_rim = max(p.ring_px_rim * scale, 3.0)
    n = int(np.ceil(r_max / (0.5 * w_rim))) + 8
    k = np.arange(n)
    trend = w_rim + (max(w_pith, w_rim) - w_rim) * np.exp(-k / p.ring_decay)
    innov = rng.normal(0.0, p.climate_sigma, n)
    walk = np.empty(n)
    acc = 0.0
    for i in range(n):
        acc = p.climate_phi * acc + innov[i]
        walk[i] = acc
    widths = trend * np.exp(walk)
    widths = np.maximum(widths, 0.45 * w_rim)
    bounds = np.concatenate([[0.0], np.cumsum(widths)])
    # extend until past r_max (the climate walk can make rings narrow)
    while bounds[-1] < r_max + 4 * w_rim:
        bounds = np.concatenate([bounds, bounds[-1] + w_rim * np.arange(1, 9)])
    return bounds


def _smooth_noise_1d(rng: np.random.Generator, n: int, sigma: float) -> np.ndarray:
    x = rng.normal(0.0, 1.0, n + int(6 * sigma) * 2)
    x = ndimage.gaussian_filter1d(x, sigma, mode="wrap")
    pad = int(6 * sigma)
    x = x[pad : pad + n]
    return x / (x.std() + 1e-12)


def _smooth_noise_2d(rng: np.random.Generator, shape: tuple[int, int], sigma: tuple[float, float]) -> np.ndarray:
    """Unit-variance gaussian-filtered white noise (computed on a coarse grid when sigma is large)."""
    sv, sr = sigma
    # decimate big sigmas to keep the filter cheap, then upsample with cubic interpolation
    fv = max(1, int(sv // 4))
    fr = max(1, int(sr // 4))
    cshape = (shape[0] // fv + 8, shape[1] // fr + 8)
    x = rng.normal(0.0, 1.0, cshape).astype(np.float32)
    x = ndimage.gaussian_filter(x, (sv / fv, sr / fr), mode="reflect")
    x /= x.std() + 1e-12
    if fv == 1 and fr == 1:
        return x[4 : 4 + shape[0], 4 : 4 + shape[1]]
    gv = (np.arange(shape[0], dtype=np.float32) + 0.5) / fv - 0.5 + 4
    gr = (np.arange(shape[1], dtype=np.float32) + 0.5) / fr - 0.5 + 4
    # separable cubic upsampling via map_coordinates on each axis
    x = ndimage.map_coordinates(x, [gv[:, None].repeat(x.shape[1], 1), np.broadcast_to(np.arange(x.shape[1], dtype=np.float32), (shape[0], x.shape[1]))], order=3, mode="reflect")
    x = ndimage.map_coordinates(x, [np.broadcast_to(np.arange(shape[0], dtype=np.float32)[:, None], (shape[0], shape[1])), np.broadcast_to(gr, (shape[0], shape[1]))], order=3, mode="reflect")
    return x.astype(np.float32)


def _lookup_r(field: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``field[row, r]`` along r for every pixel; field is (H, Nr[, C])."""
    h = r.shape[0]
    rr = np.clip(r, 0.0, field.shape[1] - 1.001)
    i0 = rr.astype(np.int32)
    w = (rr - i0).astype(np.float32)
    rows = np.arange(h)[:, None]
    a = field[rows, i0]
    b = field[rows, i0 + 1]
    if field.ndim == 3:
        w = w[..., None]
    return a + (b - a) * w


def _density(t: np.ndarray, late_start: np.ndarray, p: Style) -> np.ndarray:
    """Earlywood -> latewood density across a ring; t in [0, 1) is the position within the ring."""
    early = p.earlywood_slope * t
    late = _smoothstep((t - late_start + p.transition) / (2.0 * p.transition + 1e-6))
    # latewood gets denser toward the ring boundary, then drops sharply at t = 1
    late = late * (0.85 + 0.15 * np.clip((t - late_start) / (1.0 - late_start + 1e-6), 0.0, 1.0))
    return early + (1.0 - early) * late


# ---------------------------------------------------------------------------------------------
# the synthesiser


def synthesize(style: str, seed: int, width: int = 1024, height: int = 2048, centre_u: float | None = None,
               density: bool = False) -> np.ndarray:
    """A radial wood specimen, (height, width, 3) float32 sRGB in [0, 1], row 0 = top.

    ``density``: return (image, latewood density (height, width)) instead: the model's own
    earlywood (0) -> latewood (~1) indicator, the exact companion the PBR tests compare with.

    ``centre_u`` is the pith line in px from the left edge (default ``width / 2``).  Lengths of
    the style are given for a 1024 px wide image and scale with ``width / 1024``.
    """
    if style not in PARAMS:
        raise ValueError(f"unknown style {style!r}; choose one of {', '.join(STYLES)}")
    if width < 8 or height < 8:
        raise ValueError("width and height must be at least 8 px")
    p = PARAMS[style]
    W, H = int(width), int(height)
    c = W / 2.0 if centre_u is None else float(centre_u)
    s = W / 1024.0
    sv = s  # lengths along v scale like lengths along u (square pixels)

    u = np.arange(W, dtype=np.float64) + 0.5
    r_col = np.abs(u - c)  # (W,)
    r_max = float(r_col.max())
    n_r = int(np.ceil(r_max)) + 4
    r_grid = np.arange(n_r, dtype=np.float64)

    # --- ring geometry: r_eff(r, v) = r + distortion(r, v), zero at the pith
    rng = _rng(seed, _RNG_WAVE)
    rim = max(r_max, 1.0)
    wave_v = _smooth_noise_2d(rng, (H, n_r), (p.wave_len_px * sv / 4.0, 120.0 * s))
    wander_v = _smooth_noise_2d(rng, (H, n_r), (p.wander_len_px * sv / 4.0, 400.0 * s))
    pinch = _smooth_noise_2d(rng, (H, n_r), (160.0 * sv, 14.0 * s))
    ramp = (r_grid / rim)[None, :]
    dist = (p.wave_amp_px * s * wave_v * ramp ** 0.8
            + p.wander_amp_px * s * wander_v * np.minimum(ramp * 3.0, 1.0) * ramp ** 0.5
            + p.pinch_amp_px * s * pinch * np.minimum(ramp * 4.0, 1.0))
    # keep r_eff monotonic in r (no folded rings)
    ddr = np.diff(dist, axis=1, prepend=dist[:, :1])
    if np.abs(ddr).max() > 0.6:
        dist *= 0.6 / np.abs(ddr).max()
    dist = dist.astype(np.float32)

    # --- knots: rings deflect around small dark ellipses (in (r, v), hence mirrored)
    knots = knot_positions(style, seed, width, height, centre_u)

    # --- heartwood boundary radius as a function of v
    hrng = _rng(seed, _RNG_HEART)
    heart_r = p.heart_frac * rim + 0.025 * rim * _smooth_noise_1d(hrng, H, 180.0 * sv)

    bounds = ring_boundaries(style, seed, r_max + 64.0 * s, s)
    nring = len(bounds) - 1
    rrng = _rng(seed, _RNG_RINGS + 100)
    late_start_k = 1.0 - (p.latewood_frac + p.latewood_jitter * rrng.standard_normal(nring + 1)).clip(0.1, 0.8)
    late_strength_k = (1.0 + p.latewood_strength_jitter * rrng.standard_normal(nring + 1)).clip(0.6, 1.3)
    ring_idx = np.arange(len(bounds), dtype=np.float64)

    # --- ring density, box-filtered over the pixel footprint (4 sub-samples, symmetric offsets)
    dens = np.zeros((H, W), np.float32)
    offsets = (-0.375, -0.125, 0.125, 0.375)
    for o in offsets:
        r_sub = np.abs(u + o - c)
        r_e = r_sub[None, :] + _lookup_r(dist, np.broadcast_to(r_sub, (H, W)))
        if knots:
            r_e = _deflect(r_e, r_sub, knots)
        phase = np.interp(r_e, bounds, ring_idx)
        k = phase.astype(np.int32)
        t = (phase - k).astype(np.float32)
        d = _density(t, late_start_k[k].astype(np.float32), p) * late_strength_k[k].astype(np.float32)
        dens += d.astype(np.float32)
    dens /= len(offsets)
    r_eff = r_col[None, :] + _lookup_r(dist, np.broadcast_to(r_col, (H, W)))
    if knots:
        r_eff = _deflect(r_eff, r_col, knots)
    r_eff = r_eff.astype(np.float32)

    # --- heartwood fraction
    heart = _smoothstep((heart_r[:, None] - r_eff) / (2.0 * p.heart_soft_px * s) + 0.5).astype(np.float32)

    # --- surface noise fields on the (v, r) grid, sampled along the distorted rings
    nrng = _rng(seed, _RNG_NOISE)
    fields = []
    fields.append(_smooth_noise_2d(nrng, (H, n_r), (p.streak_sigma_v * sv, 0.9 * s)))  # streaks
    fields.append(_smooth_noise_2d(nrng, (H, n_r), (5.0 * sv, 0.5)))  # fine grain
    fields.append(_smooth_noise_2d(nrng, (H, n_r), (1.2, 0.5)))  # fibre-scale texture
    pores = _smooth_noise_2d(nrng, (H, n_r), (p.pore_len_px * sv / 2.0, 0.55))
    fields.append(pores)
    fields.append(_smooth_noise_2d(nrng, (H, n_r), (220.0 * sv, 60.0 * s)))  # stains
    if p.ray_amp > 0:
        rays = _smooth_noise_2d(_rng(seed, _RNG_RAYS), (H, n_r), (2.2 * sv, 20.0 * s))
    else:
        rays = np.zeros((H, n_r), np.float32)
    fields.append(rays)
    F = np.stack(fields, axis=-1).astype(np.float32)
    N = _lookup_r(F, r_eff)
    streak, fine, fibre, pore, stain, ray = (N[..., i] for i in range(6))

    # --- colour
    sap_e = np.array(p.sap_early, np.float32)
    sap_l = np.array(p.sap_late, np.float32)
    hea_e = np.array(p.heart_early, np.float32)
    hea_l = np.array(p.heart_late, np.float32)
    dd = np.clip(dens, 0.0, 1.3)[..., None]
    hh = heart[..., None]
    early = sap_e + (hea_e - sap_e) * hh
    late = sap_l + (hea_l - sap_l) * hh
    img = early + (late - early) * dd

    # pith: a thin darker core
    pith = np.exp(-((r_eff / (3.0 * s + 0.5)) ** 2))
    img *= (1.0 - 0.25 * pith)[..., None]

    bright = 1.0 + p.streak_amp * streak + p.fine_amp * fine + 0.012 * fibre + p.stain_amp * stain
    if p.pore_amp > 0:
        # ring-porous wood: dark pore lines concentrated in the earlywood
        pore_mask = _smoothstep((pore - 1.1) / 0.9)
        early_w = np.clip(1.0 - dens * 1.6, 0.0, 1.0)
        bright -= p.pore_amp * pore_mask * (0.35 + 0.65 * early_w)
    img *= bright[..., None]
    if p.ray_amp > 0:
        # medullary ray flecks: short, slightly lighter and more saturated ribbons across the grain
        fleck = _smoothstep((ray - 1.35) / 0.8)
        img = img * (1.0 - fleck[..., None] * p.ray_amp) + fleck[..., None] * p.ray_amp * np.array([0.93, 0.80, 0.60], np.float32)

    if knots:
        img = _paint_knots(img, r_col, knots, heart, p, s, seed)

    out = np.clip(img, 0.0, 1.0).astype(np.float32)
    return (out, dens) if density else out


def knot_positions(style: str, seed: int, width: int = 1024, height: int = 2048,
                   centre_u: float | None = None) -> list[tuple[float, float, float, float]]:
    """Knots of a specimen as (radius px, v px from the top, half size across, half size along).

    Every knot appears twice, mirrored about the centre line (at ``centre_u -/+ radius``).
    """
    p = PARAMS[style]
    if not p.n_knots:
        return []
    W = int(width)
    c = W / 2.0 if centre_u is None else float(centre_u)
    s = W / 1024.0
    rim = max(c, W - c)
    krng = _rng(seed, _RNG_KNOTS)
    knots = []
    for _ in range(p.n_knots):
        a = krng.uniform(9.0, 18.0) * s  # half size across the trunk
        b = a * krng.uniform(1.4, 2.2)  # half size along the trunk
        kr = krng.uniform(0.25, 0.85) * rim
        kv = krng.uniform(0.08, 0.92) * int(height)
        knots.append((float(kr), float(kv), float(a), float(b)))
    return knots


def _deflect(r_e: np.ndarray, r_col: np.ndarray, knots) -> np.ndarray:
    """Bend rings round each knot: f(r - disp) with disp pushing iso-lines away from the knot."""
    H = r_e.shape[0]
    out = r_e.copy()
    for kr, kv, a, b in knots:
        cols = np.nonzero(np.abs(r_col - kr) < 4.0 * a)[0]
        v0 = int(max(0, np.floor(kv - 4.0 * b)))
        v1 = int(min(H, np.ceil(kv + 4.0 * b)))
        if cols.size == 0 or v1 <= v0:
            continue
        dr = (r_col[cols] - kr)[None, :]
        dv = (np.arange(v0, v1) + 0.5 - kv)[:, None]
        w = 1.15 * a
        amp = 0.95 * w
        g = np.exp(-(dr / (2.2 * a)) ** 2 - (dv / (2.4 * b)) ** 2)
        disp = amp * np.tanh(dr / w) * g
        out[v0:v1, cols] -= disp.astype(out.dtype)
    return out


def _paint_knots(img, r_col, knots, heart, p: Style, s: float, seed: int) -> np.ndarray:
    """Paint each knot: a dark ellipse with its own rings round its own pith. Knots of distinct
    branches look distinct (a synthesis placing them must not show one knot everywhere),
    so each draws its pith offset (up to 0.5 of its half sizes), tilt (+-25 degrees), number of
    inner rings (2-7), their spacing and contrast, the width and strength of its dark rim (bark remnant), a
    one-sided darkening (the branch's compression wood) and its colour."""
    H = img.shape[0]
    rng = _rng(seed, _RNG_KNOTS + 50)
    dark0 = np.array([0.17, 0.095, 0.05], np.float32)
    mid0 = np.array([0.33, 0.20, 0.11], np.float32)
    for kr, kv, a, b in knots:
        nr = rng.uniform(2.0, 7.0)
        expo = rng.uniform(0.6, 1.3)
        ox, oy = rng.uniform(-0.5, 0.5, 2)
        ring_k = rng.uniform(0.55, 0.9)
        tilt = rng.uniform(-0.44, 0.44)
        rim_w = rng.uniform(0.5, 2.2)
        rim_k = rng.uniform(0.15, 0.5)
        asym_dir = rng.uniform(0.0, 2.0 * np.pi)
        asym = rng.uniform(0.2, 0.6)
        tone = rng.uniform(0.8, 1.2)
        dark = dark0 * tone
        mid = mid0 * rng.uniform(0.9, 1.35)
        ext = 1.9
        cols = np.nonzero(np.abs(r_col - kr) < ext * max(a, b))[0]
        v0 = int(max(0, np.floor(kv - ext * b)))
        v1 = int(min(H, np.ceil(kv + ext * b)))
        if cols.size == 0 or v1 <= v0:
            continue
        dr = (r_col[cols] - kr)[None, :]
        dv = (np.arange(v0, v1) + 0.5 - kv)[:, None]
        x = (np.cos(tilt) * dr + np.sin(tilt) * dv) / a
        y = (-np.sin(tilt) * dr + np.cos(tilt) * dv) / b
        q = np.sqrt(x * x + y * y)
        qi = np.sqrt((x - ox) ** 2 + (y - oy) ** 2) / (1.0 + np.hypot(ox, oy))
        inner = 0.5 + 0.5 * np.cos(2 * np.pi * nr * qi ** expo)
        side = np.clip(0.5 + 0.5 * (np.cos(asym_dir) * x + np.sin(asym_dir) * y), 0.0, 1.0)
        shade = ring_k * inner + (1.0 - ring_k) * q.clip(0, 1) ** 1.5
        col = mid + (dark - mid) * shade[..., None]
        col = col * (1.0 - asym * side)[..., None]
        # darker rim (bark remnant) and soft anti-aliased edge
        rim_line = np.exp(-((q - 1.0) / (rim_w * (0.9 / a + 0.06))) ** 2)
        col = col * (1.0 - rim_k * rim_line[..., None])
        alpha = _smoothstep((1.0 - q) * a / 1.5 + 0.5)[..., None]
        halo = (0.18 * np.exp(-((q - 1.0) / 0.35) ** 2) * (q > 1.0))[..., None]
        patch = img[v0:v1][:, cols]
        patch = patch * (1.0 - halo) + (patch * 0.55) * halo
        patch = patch * (1.0 - alpha) + col * alpha
        img[v0:v1, cols] = patch
    return img


# ---------------------------------------------------------------------------------------------
# bundled specimens

# The top-level specimens/ folder of a source checkout (shipped in wheels as bake/specimens).
SPECIMENS_DIR = Path(__file__).resolve().parents[2] / "specimens"

# catalogue order: the first entry is the default specimen
BUNDLED: list[dict] = [
    {"name": "pine_straight", "style": "pine_straight", "seed": 1, "label": "Straight pine"},
    {"name": "oak_twisted", "style": "oak_twisted", "seed": 2, "label": "Twisted oak"},
    {"name": "ash_dense", "style": "ash_dense", "seed": 3, "label": "Dense ash"},
    {"name": "walnut_knotty", "style": "walnut_knotty", "seed": 4, "label": "Knotty walnut"},
]


def generate_bundled(folder: str | os.PathLike = SPECIMENS_DIR, names: list[str] | None = None,
                     width: int = 1024, height: int = 2048) -> list[dict]:
    """(Re)generate the bundled specimens and the catalogue in ``folder``; returns the catalogue."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    catalog = []
    for entry in BUNDLED:
        centre = width / 2.0
        fname = f"{entry['name']}.png"
        if names is None or entry["name"] in names:
            img = synthesize(entry["style"], entry["seed"], width, height, centre)
            write_png(folder / fname, img)
        catalog.append({
            "name": entry["name"], "file": fname, "label": entry["label"], "kind": "radial",
            "centre_u": float(centre), "width_m": PARAMS[entry["style"]].width_m,
            "description": STYLES[entry["style"]],
        })

    write_json_atomic(folder / CATALOG_NAME, catalog)
    return catalog


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bake.specimen.procedural", description="Synthesise radial wood specimens.")
    ap.add_argument("--all", action="store_true", help="regenerate every bundled specimen and catalog.json")
    ap.add_argument("--out", default=str(SPECIMENS_DIR), help="folder for --all (default: specimens/)")
    ap.add_argument("--style", choices=sorted(STYLES), help="synthesise one style to --file")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=2048)
    ap.add_argument("--centre-u", type=float, default=None)
    ap.add_argument("--file", help="output PNG for --style")
    a = ap.parse_args(argv)
    if a.all:
        for e in generate_bundled(a.out, width=a.width, height=a.height):
            print(f"{Path(a.out) / e['file']}")
        return 0
    if a.style and a.file:
        write_png(a.file, synthesize(a.style, a.seed, a.width, a.height, a.centre_u))
        print(a.file)
        return 0
    ap.error("give --all, or --style and --file")
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
