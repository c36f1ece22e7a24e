"""The wood solid texture: the mapping contract of eq. 1-6, in numpy and compiled form.

Texture space has the trunk axis as z and is measured in specimen pixels. A mesh point p
is placed by `Placement` (bounding-box centre, axis permutation, eq. 6 rotate-then-translate,
scale s), and its colour is looked up in the specimen by revolving the specimen's half
profile about the centre line (eq. 1-2), blending the two halves by angle (eq. 3) and
perturbing the ring radius by a sine sum (eq. 4-5).

`evaluate` is the plain numpy statement of the contract (the reference the tests and the
benchmark baseline use); `wood_coords` + `wood_gather_one` are the compiled, batched form
the baker uses, and `wood_points` runs them on a flat array of points (tests, benchmark).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.wood.simd import blend4, tap4

MODES = ("revolve", "blend", "perturbed")
MODE_REVOLVE, MODE_BLEND, MODE_PERTURBED = 0, 1, 2   # MODES.index(...): the kernels branch on these

# The paper's perturbation (section 3.3): k = 3, A = (0.04, 0.02, 0.01), alpha = (2.5, 5, 10).
PAPER_PERTURB: tuple[tuple[float, float], ...] = ((0.04, 2.5), (0.02, 5.0), (0.01, 10.0))

@dataclass(frozen=True)
class WoodParams:
    """How the specimen is revolved: mode and ring perturbation terms (A_i, alpha_i)."""

    mode: str = "perturbed"
    perturb: tuple[tuple[float, float], ...] = field(default=PAPER_PERTURB)

    @property
    def mode_id(self) -> int:
        return MODES.index(self.mode)

    def terms(self) -> tuple[np.ndarray, np.ndarray]:
        """Amplitudes and frequencies as float32 arrays; empty unless mode is perturbed."""
        terms = self.perturb if self.mode == "perturbed" else ()
        amps = np.array([a for a, _ in terms], dtype=np.float32)
        freqs = np.array([f for _, f in terms], dtype=np.float32)
        return amps, freqs


def bilinear(spec: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """tex(u, v): pixel (i, j) centred at (i+1/2, j+1/2), j from the bottom row, clamped.

    `spec` is (H, W, C) with row 0 the BOTTOM row of the image (already flipped).
    """
    h, w = spec.shape[:2]
    x = np.clip(np.asarray(u, np.float32) - np.float32(0.5), -1, w)
    y = np.clip(np.asarray(v, np.float32) - np.float32(0.5), -1, h)
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    i0 = np.clip(x0.astype(np.int64), 0, w - 1)
    i1 = np.clip(x0.astype(np.int64) + 1, 0, w - 1)
    j0 = np.clip(y0.astype(np.int64), 0, h - 1)
    j1 = np.clip(y0.astype(np.int64) + 1, 0, h - 1)
    top = spec[j1, i0] * (1 - fx) + spec[j1, i1] * fx
    bot = spec[j0, i0] * (1 - fx) + spec[j0, i1] * fx
    return bot * (1 - fy) + top * fy


def evaluate(points: np.ndarray, spec: np.ndarray, centre_u: float, params: WoodParams,
             shape: np.ndarray | None = None) -> np.ndarray:
    """Linear colour of the solid texture at texture-space points (N, 3), in plain numpy.

    This is the mapping contract written out directly; `spec` is linear, row 0 = bottom.
    """
    p = np.asarray(points, dtype=np.float32)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r = np.hypot(x, y)                                   # eq. 1: r = sqrt(x^2 + y^2)
    theta = np.arctan2(np.abs(y), x)                     # eq. 3: theta = arccos(x / r), in [0, pi]
    amps, freqs = params.terms()
    eta = np.zeros_like(r)
    for a, f in zip(amps, freqs):                        # eq. 4: eta = sum A_i sin(alpha_i theta)
        eta = eta + a * np.sin(f * theta)
    if shape is not None and len(shape) and params.mode == "perturbed":   # disc: tabulated eta(atan2(y, x))
        eta = shape_lookup(np.asarray(shape, np.float64), x.astype(np.float64), y.astype(np.float64)).astype(np.float32)
    rr = r * (np.float32(1) + eta)                       # eq. 5: r -> r (1 + eta)
    v = np.float32(spec.shape[0] / 2) + z                # eq. 1: v = hs/2 + z
    t1 = bilinear(spec, np.float32(centre_u) - rr, v)    # eq. 1: u1 = ws/2 - r
    if params.mode == "revolve":                         # eq. 2: T = tex(u1, v)
        return t1
    t2 = bilinear(spec, np.float32(centre_u) + rr, v)    # eq. 1: u2 = ws/2 + r
    w = (theta / np.float32(math.pi))[:, None]
    return t1 * w + t2 * (1 - w)                         # eq. 3: T = tex(u1) th/pi + tex(u2) (pi-th)/pi


def shape_lookup(eta: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """eta(phi) at texture-space (x, y), phi = atan2(y, x): the table's periodic linear interpolation
    (the numpy statement of what the kernel does)."""
    n = eta.shape[0]
    t = (np.arctan2(y, x) + np.pi) * (n / (2 * np.pi))
    i0 = np.floor(t)
    f = t - i0
    i0 = i0.astype(np.int64) % n
    return eta[i0] * (1 - f) + eta[(i0 + 1) % n] * f


@njit(cache=True, inline="always")
def ring_table(amps, freqs):
    """The one rule for tabulated ring shapes (disc specimens): amplitudes without frequencies are
    eta(phi) at len(amps) angles (`shape_eta`); no amplitudes at all is no perturbation."""
    return freqs.shape[0] == 0 and amps.shape[0] > 0


@njit(cache=True, inline="always")
def shape_eta(x, y, tab):
    """Tabulated ring shape (end-grain disc specimens, bake.specimen.disc): (eta, d eta / d phi) as float32 at
    phi = atan2(y, x) in [-pi, pi], the periodic linear interpolation of tab[j] = eta(-pi + 2 pi j / n).

    The one extension of the contract: when `freqs` is empty and `amps` is not, `amps` is this table
    and eta(theta) of eq. 4 becomes eta(phi) (the full angle: a real log is not mirror-symmetric)."""
    n = tab.shape[0]
    t = (math.atan2(float(y), float(x)) + math.pi) * (n / (2.0 * math.pi))
    j = int(math.floor(t))
    f = t - j
    i0 = j % n
    i1 = (j + 1) % n
    d = float(tab[i1]) - float(tab[i0])
    return np.float32(tab[i0] + d * f), np.float32(d * (n / (2.0 * math.pi)))


# --- The batched compiled form used by the baker ------------------------------------------------
#
# The baker hands the wood a batch of texture-space points (all sub-samples of a row of texels) and
# gets linear colours back. Two passes: `wood_coords` is pure arithmetic without gathers (branch-free,
# so LLVM vectorises it: AVX2/AVX-512 where present) and turns each point into the two specimen
# lookups (u1, u2, v) and the blend weight theta/pi; `wood_gather_one` then does the bilinear taps from
# the specimen prepared once by `prepare_specimen` (a prefiltered lookup, footprint per sample, takes
# its place: bake.wood.prefilter.gather_filtered).

_ATAN_C = (0.9999994161532377, -0.3333022301899926, 0.19951119254101682, -0.1393327518544935,
           0.09709477935293026, -0.056882765989498464, 0.022568219028797385, -0.004257820308311106)
_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7 = (np.float32(c) for c in _ATAN_C)
_PI = np.float32(math.pi)
_HALF_PI = np.float32(math.pi / 2)
_INV_PI = np.float32(1.0 / math.pi)
_PI_HI = np.float32(3.140625)                    # exact in float32: Cody-Waite split of pi
_PI_LO = np.float32(math.pi - 3.140625)
_F0, _F1, _F05 = np.float32(0.0), np.float32(1.0), np.float32(0.5)
_SIXTH = np.float32(1.0 / 6.0)


@njit(cache=True, inline="always", error_model="numpy")
def atan2_pos(y, x):
    """float32 arctan2(y, x) for y >= 0 (result in [0, pi]), branch-free, |error| < 3e-7 rad; 0 at (0, 0)."""
    ax = abs(x)
    big = ax if ax > y else y
    small = y if ax > y else ax
    a = small / big if big > _F0 else _F0
    s = a * a
    p = _A7
    p = p * s + _A6
    p = p * s + _A5
    p = p * s + _A4
    p = p * s + _A3
    p = p * s + _A2
    p = p * s + _A1
    p = p * s + _A0
    t = a * p
    t = _HALF_PI - t if y > ax else t
    return _PI - t if x < _F0 else t


@njit(cache=True, inline="always", error_model="numpy")
def sin32(phi):
    """float32 sin, branch-free: reduce by multiples of pi (Cody-Waite), odd Taylor to degree 11 (|error| < 1e-7)."""
    k = np.floor(phi * _INV_PI + _F05)                  # float32 throughout (math.floor would be int64)
    r = (phi - k * _PI_HI) - k * _PI_LO
    s = r * r
    p = np.float32(-2.5052108e-08)
    p = p * s + np.float32(2.7557319e-06)
    p = p * s + np.float32(-1.9841270e-04)
    p = p * s + np.float32(8.3333333e-03)
    p = p * s + np.float32(-1.6666667e-01)
    v = r + r * s * p
    odd = k - np.float32(2.0) * np.floor(k * _F05)
    return -v if odd > _F05 else v


def prepare_specimen(spec: np.ndarray) -> np.ndarray:
    """The specimen as the kernels read it: linear float32 (H+3, W+3, 4), RGB + 0, edge-replicated
    one pixel left/below and two right/above, so a bilinear tap needs no clamping of indices and
    a pixel's four bytes-aligned channels share a cache line. Made once per bake."""
    spec = np.asarray(spec, np.float32)
    h, w = spec.shape[:2]
    out = np.zeros((h + 3, w + 3, 4), np.float32)
    out[1:h + 1, 1:w + 1, :3] = spec[..., :3]
    out[0] = out[1]
    out[h + 1:] = out[h]
    out[:, 0] = out[:, 1]
    out[:, w + 1:] = out[:, w:w + 1]
    return out


class Solid(NamedTuple):
    """The solid texture's terms as the kernels read them (`solid`): where the specimen's centre line and
    middle row are, and how the rings are placed (eq. 1-5)."""

    centre_u: np.float32     # the centre line u_c (specimen px)
    half_h: np.float32       # h_s / 2 (eq. 1: v = h_s / 2 + z)
    mode: int                # MODE_*
    amps: np.ndarray         # eq. 4's A_i (float32), or the disc's ring table (`ring_table`)
    freqs: np.ndarray        # eq. 4's alpha_i (float32)


def solid(spec4: np.ndarray, centre_u, mode: int, amps: np.ndarray, freqs: np.ndarray) -> Solid:
    """The `Solid` of a prepared specimen (`prepare_specimen`): h_s / 2 from its size."""
    return Solid(np.float32(centre_u), np.float32((spec4.shape[0] - 3) * 0.5), int(mode), amps, freqs)


class Batch(NamedTuple):
    """float32 scratch for a batch of points (`batch_buffers`): the texture-space points px, py, pz (the
    input of `wood_coords`) and their specimen lookups u1, u2, v and blend weight wt = theta / pi (its output)."""

    px: np.ndarray
    py: np.ndarray
    pz: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    v: np.ndarray
    wt: np.ndarray


class Lookup(NamedTuple):
    """Pass 1's values of one sample (or arrays of them): the half-lookups u1 = u_c - r, u2 = u_c + r, the
    row v and the weight wt = theta / pi of tex(u1) (eq. 1-3), in specimen px."""

    u1: np.float32
    u2: np.float32
    v: np.float32
    wt: np.float32


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def wood_coords(b, m, sd):
    """Pass 1 over points 0..m-1 of Batch `b` (float32): u1, u2, v (specimen px) and the weight theta/pi
    of tex(u1), for the Solid `sd`.

    Loops are split per equation term so each is a straight vector loop (u2 holds eta meanwhile).
    """
    px, py, pz, u1, u2, v, wt = b.px, b.py, b.pz, b.u1, b.u2, b.v, b.wt
    centre_u, half_h, mode, amps, freqs = sd.centre_u, sd.half_h, sd.mode, sd.amps, sd.freqs
    for s in range(m):
        x = px[s]
        y = py[s]
        u1[s] = math.sqrt(x * x + y * y)                 # eq. 1: r
        wt[s] = atan2_pos(abs(y), x)                     # eq. 3: theta = arccos(x/r)
        u2[s] = _F0
        v[s] = half_h + pz[s]                            # eq. 1: v = hs/2 + z
    if mode == MODE_PERTURBED and ring_table(amps, freqs):           # tabulated ring shape (disc): eta(atan2(y, x))
        for s in range(m):
            u2[s] = shape_eta(px[s], py[s], amps)[0]
    elif mode == MODE_PERTURBED:
        for i in range(amps.shape[0]):                   # eq. 4: eta = sum A_i sin(alpha_i theta)
            a = amps[i]
            f = freqs[i]
            for s in range(m):
                u2[s] += a * sin32(f * wt[s])
    for s in range(m):
        rr = u1[s] * (_F1 + u2[s])                       # eq. 5: r (1 + eta)
        u1[s] = centre_u - rr
        u2[s] = centre_u + rr
        wt[s] = wt[s] * _INV_PI


_U1 = np.uint64(1)


@njit(cache=True, inline="always", error_model="numpy")
def tap_axis(u, lim):
    """One axis of a bilinear tap of the prepared specimen: coordinate u (pixel centres at i + 1/2)
    clamped as the contract clamps (u - 1/2 in [-1, lim]; NaN -> -1), as (index of the lower
    neighbour in the edge-replicated array, fraction). Unsigned indices: no wrap-around checks; the
    truncation through int32 (specimens are far smaller), which AVX2 vectorises (float to int64 it cannot)."""
    x = u - _F05
    x = x if x > np.float32(-1.0) else np.float32(-1.0)   # NaN -> -1 too
    x = x if x < lim else lim
    x = x + _F1                                           # >= 0, so truncation is floor
    i = np.int32(x)
    return np.uint64(i), x - np.float32(i)


@njit(cache=True, error_model="numpy")
def bilerp(c00, c10, c01, c11, fx, gx, fy, gy):
    """The bilinear weighting: the one formula of every tap in the package (specimen, latewood,
    pyramid level, push-pull, synthesis low-pass, preview texture). Addressing: `tap_axis` for the
    specimen, `bilinear_axis` for pyramid and push-pull levels; the synthesis low-pass and the
    preview's repeating texture clamp their own ways.
    Rows lerped by fx (gx = 1 - fx), then across by fy (gy = 1 - fy), in the numpy statement's order
    (`bilinear`). A plain compiled function: LLVM inlines it where it is called."""
    return (c00 * gx + c10 * fx) * gy + (c01 * gx + c11 * fx) * fy


@njit(cache=True, inline="always")
def bilinear_axis(x, n):
    """One axis of a bilinear tap of a row of n pixels addressed in float64 (pixel i centred at x = i):
    x clamped to [-1, n] as the contract clamps (NaN -> -1), as (lower index, upper index, both clamped
    to the row, float32 fraction). Pyramid and push-pull levels are read by it (the specimen itself by
    `tap_axis`: float32, edge-replicated)."""
    if not (x > -1.0):
        x = -1.0
    elif x > n:
        x = float(n)
    x0 = math.floor(x)
    f = np.float32(x - x0)
    i0 = int(x0)
    return min(max(i0, 0), n - 1), min(max(i0 + 1, 0), n - 1), f


@njit(cache=True, inline="always", error_model="numpy")
def tap_rgb_at(spec4, i0, fx, j0, fy):
    """Bilinear tap from `tap_axis` indices and fractions (float32 rgb)."""
    i1 = i0 + _U1
    j1 = j0 + _U1
    gx = _F1 - fx
    gy = _F1 - fy
    r = bilerp(spec4[j0, i0, 0], spec4[j0, i1, 0], spec4[j1, i0, 0], spec4[j1, i1, 0], fx, gx, fy, gy)
    g = bilerp(spec4[j0, i0, 1], spec4[j0, i1, 1], spec4[j1, i0, 1], spec4[j1, i1, 1], fx, gx, fy, gy)
    b = bilerp(spec4[j0, i0, 2], spec4[j0, i1, 2], spec4[j1, i0, 2], spec4[j1, i1, 2], fx, gx, fy, gy)
    return r, g, b


@njit(cache=True, inline="always", error_model="numpy")
def tap_l_at(spec4, i0, fx, j0, fy):
    """Channel 3 of the prepared specimen (the PBR pass keeps the latewood indicator L there,
    bake.texture.pbr) by the colour's bilinear tap at its `tap_axis` indices and fractions: (L, dL/du, dL/dv)."""
    j1 = j0 + _U1
    gy_ = _F1 - fy
    i1 = i0 + _U1
    gx_ = _F1 - fx
    c00 = spec4[j0, i0, 3]
    c10 = spec4[j0, i1, 3]
    c01 = spec4[j1, i0, 3]
    c11 = spec4[j1, i1, 3]
    return (bilerp(c00, c10, c01, c11, fx, gx_, fy, gy_),
            (c10 - c00) * gy_ + (c11 - c01) * fy, (c01 - c00) * gx_ + (c11 - c10) * fx)


@njit(cache=True, inline="always", error_model="numpy")
def latewood_sample(spec4, mode, u1, u2, v, wt):
    """L at one sample by the colour's bilinear taps of channel 3, with its eq. 1-3 derivatives:
    (L, dL/d rr, dL/d(theta / pi), dL/dv), rr the perturbed radius (u1 = uc - rr, u2 = uc + rr) and
    v = hs/2 + z (eq. 1); the blend of eq. 3 is L = w L(u1) + (1 - w) L(u2), w = theta / pi."""
    ww = np.float32(spec4.shape[1] - 3)
    j0, fy = tap_axis(v, np.float32(spec4.shape[0] - 3))
    i0, fx = tap_axis(u1, ww)
    l1, da, db = tap_l_at(spec4, i0, fx, j0, fy)
    if mode == MODE_REVOLVE:
        return l1, -da, _F0, db
    i2, fx2 = tap_axis(u2, ww)
    l2, da2, db2 = tap_l_at(spec4, i2, fx2, j0, fy)
    w2 = _F1 - wt
    return wt * l1 + w2 * l2, w2 * da2 - wt * da, l1 - l2, wt * db + w2 * db2


@njit(cache=True, inline="always", error_model="numpy")
def _tap_relief(rel, i0, fx, j0, fy):
    """`tap_l_at` on the relief (texture.pbr.relief_l, 2-D): (L, dL/du, dL/dv)."""
    j1 = j0 + np.uint64(1)
    i1 = i0 + np.uint64(1)
    gx_ = _F1 - fx
    gy_ = _F1 - fy
    c00 = rel[j0, i0]
    c10 = rel[j0, i1]
    c01 = rel[j1, i0]
    c11 = rel[j1, i1]
    return (bilerp(c00, c10, c01, c11, fx, gx_, fy, gy_),
            (c10 - c00) * gy_ + (c11 - c01) * fy, (c01 - c00) * gx_ + (c11 - c10) * fx)


@njit(cache=True, inline="always", error_model="numpy")
def relief_sample(rel, mode, u1, u2, v, wt):
    """The relief's eq. 1-3 derivatives at one sample, `latewood_sample`'s expressions on
    texture.pbr.relief_l: (dL/d rr, dL/d(theta / pi), dL/dv), rr the perturbed radius (u1 = uc - rr, u2 = uc + rr)."""
    ww = np.float32(rel.shape[1] - 3)
    j0, fy = tap_axis(v, np.float32(rel.shape[0] - 3))
    i0, fx = tap_axis(u1, ww)
    l1, da, db = _tap_relief(rel, i0, fx, j0, fy)
    if mode == MODE_REVOLVE:
        return -da, _F0, db
    i2, fx2 = tap_axis(u2, ww)
    l2, da2, db2 = _tap_relief(rel, i2, fx2, j0, fy)
    w2 = _F1 - wt
    return w2 * da2 - wt * da, l1 - l2, wt * db + w2 * db2


@njit(cache=True, inline="always", error_model="numpy")
def wood_gather_one(spec4, mode, u1, u2, v, wt):
    """Linear colour (float32) of one point from pass-1 values (prepared specimen); the two
    half-lookups share their row (same v)."""
    w = np.float32(spec4.shape[1] - 3)
    h = np.float32(spec4.shape[0] - 3)
    j0, fy = tap_axis(v, h)
    i0, fx = tap_axis(u1, w)
    r1, g1, b1 = tap_rgb_at(spec4, i0, fx, j0, fy)          # eq. 1-2: u1 = uc - r
    if mode == MODE_REVOLVE:
        return r1, g1, b1
    i2, fx2 = tap_axis(u2, w)
    r2, g2, b2 = tap_rgb_at(spec4, i2, fx2, j0, fy)         # u2 = uc + r
    q = _F1 - wt                                         # eq. 3
    return r1 * wt + r2 * q, g1 * wt + g2 * q, b1 * wt + b2 * q


@njit(cache=True, error_model="numpy")
def gather_points(spec4, mode, b, s0, s1, col):
    """`wood_gather_one` over points s0..s1-1 of the Batch `b` into col[s] ((N, 4) float32): linear rgb and
    channel 3 by the same taps (the PBR pass's latewood indicator, texture.pbr; 0 for colour alone).
    The point-sample hot path of the bake: a straight loop, the mode chosen outside it, each tap in
    4-lane vector code (bake.wood.simd) with the scalar taps' expressions, so the same values."""
    u1, u2, vv, wt = b.u1, b.u2, b.v, b.wt
    w = np.float32(spec4.shape[1] - 3)
    h = np.float32(spec4.shape[0] - 3)
    if mode == MODE_REVOLVE:                             # eq. 2: T = tex(u1, v)
        for s in range(s0, s1):
            j0, fy = tap_axis(vv[s], h)
            i0, fx = tap_axis(u1[s], w)
            tap4(spec4, j0, i0, fx, fy, col, s)
        return
    n = s1 - s0                                          # the indices first, in a loop LLVM vectorises
    jj = np.empty(n, np.uint64)
    ia = np.empty(n, np.uint64)
    ib = np.empty(n, np.uint64)
    gy = np.empty(n, np.float32)
    ga = np.empty(n, np.float32)
    gb = np.empty(n, np.float32)
    for q in range(n):
        jj[q], gy[q] = tap_axis(vv[s0 + q], h)
        ia[q], ga[q] = tap_axis(u1[s0 + q], w)         # eq. 1-2: u1 = uc - r
        ib[q], gb[q] = tap_axis(u2[s0 + q], w)         # u2 = uc + r
    for q in range(n):
        blend4(spec4, jj[q], ia[q], ga[q], ib[q], gb[q], gy[q], wt[s0 + q], col, s0 + q)   # eq. 3


@njit(cache=True, inline="always", error_model="numpy")
def _bsplinetap_axis(u, lim):
    """One axis of a cubic B-spline tap (`wood_gather_bspline`): the index in the edge-replicated array
    of the first of the four pixels and their weights (pixel centres at i + 1/2, clamped like `tap_axis`)."""
    x = u - _F05
    x = x if x > np.float32(-2.0) else np.float32(-2.0)   # NaN -> -2 too
    x = x if x < lim + _F1 else lim + _F1
    fl = math.floor(x)
    f = np.float32(x - fl)
    g = _F1 - f
    f2 = f * f
    w0 = g * g * g * _SIXTH
    w1 = (np.float32(3.0) * f2 * f - np.float32(6.0) * f2 + np.float32(4.0)) * _SIXTH
    w3 = f2 * f * _SIXTH
    w2 = _F1 - w0 - w1 - w3
    return int(fl), w0, w1, w2, w3


@njit(cache=True, inline="always", error_model="numpy")
def _tap_bspline(spec4, u, v):
    """tex(u, v) of the specimen's cubic B-spline (the kernel of OpenImageIO's "bspline" resize):
    the 4 x 4 pixels round (u, v) weighted by the B-spline basis, indices clamped to the image."""
    w = spec4.shape[1] - 3
    h = spec4.shape[0] - 3
    i, a0, a1, a2, a3 = _bsplinetap_axis(u, np.float32(w))
    j, b0, b1, b2, b3 = _bsplinetap_axis(v, np.float32(h))
    r = np.float32(0.0)
    g = np.float32(0.0)
    b = np.float32(0.0)
    for dj in range(4):
        wy = b0 if dj == 0 else (b1 if dj == 1 else (b2 if dj == 2 else b3))
        jj = min(max(j + dj, 0), h + 1)       # pixel j + dj - 1 at row j + dj; rows 0, h+1.. replicate
        for di in range(4):
            wx = a0 if di == 0 else (a1 if di == 1 else (a2 if di == 2 else a3))
            ii = min(max(i + di, 0), w + 1)
            ww = wx * wy
            r += spec4[jj, ii, 0] * ww
            g += spec4[jj, ii, 1] * ww
            b += spec4[jj, ii, 2] * ww
    return r, g, b


@njit(cache=True, inline="always", error_model="numpy")
def wood_gather_bspline(spec4, mode, u1, u2, v, wt):
    """`wood_gather_one` with the specimen's cubic B-spline instead of its bilinear reconstruction:
    eq. 7 by B-spline interpolation at lookup time. With u, v in original pixels divided by C, this
    is the lookup of the specimen resized C times with the B-spline filter, without building it."""
    r1, g1, b1 = _tap_bspline(spec4, u1, v)
    if mode == MODE_REVOLVE:
        return r1, g1, b1
    r2, g2, b2 = _tap_bspline(spec4, u2, v)
    q = _F1 - wt                                         # eq. 3
    return r1 * wt + r2 * q, g1 * wt + g2 * q, b1 * wt + b2 * q


@njit(cache=True, inline="always")
def batch_buffers(cap):
    """A `Batch` of float32 scratch for up to `cap` points."""
    return Batch(np.empty(cap, np.float32), np.empty(cap, np.float32), np.empty(cap, np.float32),
                 np.empty(cap, np.float32), np.empty(cap, np.float32), np.empty(cap, np.float32),
                 np.empty(cap, np.float32))


@njit(cache=True, error_model="numpy")
def wood_points(points, spec4, centre_u, mode, amps, freqs):
    """Linear colours (N, 3) float32 of texture-space points (N, 3): the bake kernel's two passes
    (`wood_coords`, `gather_points`) on a flat array (what the tests and the benchmark call to compare
    with `evaluate`)."""
    n = points.shape[0]
    out = np.empty((n, 3), np.float32)
    chunk = 4096
    b = batch_buffers(chunk)
    col = np.empty((chunk, 4), np.float32)
    sd = Solid(centre_u, np.float32((spec4.shape[0] - 3) * 0.5), mode, amps, freqs)
    for c0 in range(0, n, chunk):
        m = min(chunk, n - c0)
        for s in range(m):
            b.px[s] = np.float32(points[c0 + s, 0])
            b.py[s] = np.float32(points[c0 + s, 1])
            b.pz[s] = np.float32(points[c0 + s, 2])
        wood_coords(b, m, sd)
        gather_points(spec4, mode, b, 0, m, col)
        for s in range(m):
            out[c0 + s, 0] = col[s, 0]
            out[c0 + s, 1] = col[s, 1]
            out[c0 + s, 2] = col[s, 2]
    return out
