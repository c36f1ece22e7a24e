"""PBR maps baked beside the base colour: roughness, a tangent-space normal map and the
fibre direction (anisotropy), from the same texture-space points (eq. 1-6) and the same lookups.

The solid functions
    L(X)  latewood indicator in [0, 1], a documented transfer from the specimen itself (`latewood`):
          its luminance, high-passed across the rings (u) and normalised by the local contrast, so
          dark bands (latewood) read ~1 and light ones (earlywood) ~0, whatever the heart/sap colour.
          It rides in the 4th (free) channel of the prepared specimen: no extra lookup for it.
    h(X)  height = depth * L (latewood stands proud: earlywood wears and is brushed out first).
    rho   roughness = a - b L (earlywood is porous and duller), per finish (`FINISHES`).
The gradient of h in texture space is the chain rule through eq. 1-5: dL/du, dL/dv of the very
bilinear taps that gave L (no extra lookups) times d(u1, u2, v, theta/pi)/dX (`_chain_row`; its
factors, smooth over the object, once per texel). Averaged over a texel's sub-samples this is the
difference of the bilinear height across the texel's footprint, so it is continuous from texel to
texel; with --samples 1 under magnification the specimen's pixel grid shows as facets. It is a function of the 3D point only, so both sides of a UV seam
see the same gradient; it is projected on the surface's tangent plane and perturbs the normal
interpolated from the vertex normals, and the result is encoded against the interpolated tangent
frame (vertex tangents from the UVs, `vertex_tangents`, exactly the ones written into the file).

Averaging per texel: roughness as roughness^2 (the sqrt of the mean of rho^2, as filtering tools
do); the height gradient is averaged over the texel's sub-samples (the gradient of the box-filtered
height) and the perturbed normal renormalised. The texture-space frame is a similarity of object
space (rotation and the scale s), so tangent-space coefficients computed there are the ones a
viewer decodes in object space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.errors import UsageError
from bake.texture.blur import box1d, gaussian_blur
from bake.wood.model import (MODE_PERTURBED, MODE_REVOLVE, prepare_specimen, ring_table, shape_eta, sin32, tap_axis,
                             tap_l_at, tap_rgb_at)

MAP_NAMES = ("base", "roughness", "normal", "anisotropy")
_F0, _F1 = np.float32(0.0), np.float32(1.0)
_INV_PI = np.float32(1.0 / math.pi)
FINISH_NAMES = ("raw", "oiled", "varnished")


@dataclass(frozen=True)
class Finish:
    """Roughness rho = rough - rough_span * L; relief depth (specimen px); anisotropy strength (0: none);
    clearcoat (factor, roughness) or None."""

    rough: float
    rough_span: float
    depth: float
    anisotropy: float
    clearcoat: tuple[float, float] | None = None


FINISHES = {
    "raw": Finish(rough=0.82, rough_span=0.30, depth=1.2, anisotropy=0.0),
    "oiled": Finish(rough=0.48, rough_span=0.12, depth=0.9, anisotropy=0.45),
    "varnished": Finish(rough=0.50, rough_span=0.15, depth=0.6, anisotropy=0.3, clearcoat=(1.0, 0.06)),
}
BASE_ROUGHNESS = 0.6      # the constant of a colour-only bake (bake.export.ROUGHNESS)


def parse_maps(text: str | None, finish: str) -> tuple[str, ...]:
    """The maps a bake makes, in MAP_NAMES order: `--maps` as given (comma separated; base is always
    made) or, for None / "auto", base, roughness, normal and, for a glossy finish, anisotropy."""
    if finish not in FINISHES:
        raise UsageError(f"--finish {finish!r} is unknown: use one of {', '.join(FINISH_NAMES)}")
    if text is None or str(text).strip() in ("", "auto"):
        want = {"base", "roughness", "normal"} | ({"anisotropy"} if FINISHES[finish].anisotropy > 0 else set())
    else:
        want = {w.strip() for w in str(text).split(",") if w.strip()}
        bad = sorted(want - set(MAP_NAMES))
        if bad:
            raise UsageError(f"--maps {text!r}: unknown map {bad[0]!r}: use a comma list of {', '.join(MAP_NAMES)} "
                             "(or auto)")
        if "base" not in want:
            raise UsageError(f"--maps {text!r} lacks base: the base colour is always baked (e.g. --maps base,normal)")
        if "anisotropy" in want and FINISHES[finish].anisotropy <= 0:
            raise UsageError("--maps anisotropy needs a glossy finish: add --finish oiled or --finish varnished")
    return tuple(m for m in MAP_NAMES if m in want)


# ----------------------------------------------------------------------------- the solid functions

def latewood(lin: np.ndarray) -> np.ndarray:
    """The latewood indicator L (H, W) float32 in (0, 1) of a linear (H, W, 3) specimen: luminance
    (perceptual, sqrt of linear), high-passed across the rings by a Gaussian (three box passes) of
    sigma = 1.2 % of the width (>= 2 px), divided by the local standard deviation, through a logistic (dark = latewood)."""
    lin = np.asarray(lin, np.float32)
    lum = 0.2126 * lin[..., 0] + 0.7152 * lin[..., 1] + 0.0722 * lin[..., 2]
    g = np.sqrt(np.maximum(lum, 0.0)).astype(np.float32)
    sigma = max(2.0, 0.012 * lin.shape[1])
    width = max(3, int(round(2.0 * sigma)) | 1)           # three box passes ~ a Gaussian of this sigma

    def smooth(a):
        for _ in range(3):
            a = box1d(a, width, axis=1)
        return a

    hp = g - smooth(g)
    sd = np.sqrt(smooth(hp * hp) + np.float32(1e-8))
    return (np.float32(1.0) / (np.float32(1.0) + np.exp(np.float32(2.0) * hp / sd))).astype(np.float32)


def prepare_pbr_specimen(lin: np.ndarray, lw: np.ndarray | None = None) -> np.ndarray:
    """wood.model.prepare_specimen with L (`latewood(lin)` unless given) in its 4th (free) channel,
    edge-replicated the same way."""
    spec4 = prepare_specimen(lin)
    lw = latewood(lin) if lw is None else lw
    h, w = lw.shape
    c = spec4[..., 3]
    c[1:h + 1, 1:w + 1] = lw
    c[0] = c[1]
    c[h + 1:] = c[h]
    c[:, 0] = c[:, 1]
    c[:, w + 1:] = c[:, w:w + 1]
    return spec4


RELIEF_SIGMA = 2.0   # the relief's low-pass (relief_l), in texels of the bake
def relief_l(spec4: np.ndarray, texel_px: float) -> np.ndarray:
    """The relief the normal map is the gradient of: L (channel 3 of the prepared specimen, edges
    replicated alike) low-passed by a Gaussian of RELIEF_SIGMA texels (`texel_px`: a texel's length in
    specimen px), (H+3, W+3) float32. Rings finer than the texel grid alias in a sampled gradient, and
    alias differently on the two sides of a UV seam (their grids are unrelated), so the decoded normals
    disagreed there by the whole relief (Spot at 1024^2/16: seam p95 3.97 -> 0.35 degrees, docs/pbr.md).
    The roughness keeps the unfiltered L: it is a footprint average, not a derivative."""
    h, w = spec4.shape[0] - 3, spec4.shape[1] - 3
    out = np.ascontiguousarray(spec4[..., 3], np.float32).copy()
    sigma = RELIEF_SIGMA * float(texel_px)
    if sigma > 0.25:                                      # coarser than the specimen's own pixels
        out[1:h + 1, 1:w + 1] = gaussian_blur(out[1:h + 1, 1:w + 1], min(sigma, 0.25 * max(h, w)))
        out[0] = out[1]
        out[h + 1:] = out[h]
        out[:, 0] = out[:, 1]
        out[:, w + 1:] = out[:, w:w + 1]
    return out


# ----------------------------------------------------------------------------- tangent frames

def vertex_tangents(vertices, faces, normals, uv) -> np.ndarray:
    """Per-vertex tangents (V, 4) float32 from the UVs (OBJ style, v up): T along +u, w = +-1 with the
    bitangent cross(N, T) w along +v (the glTF convention). Per face dP/du, dP/dv (Lengyel), summed at
    the vertices weighted by corner angle, Gram-Schmidt against the vertex normal (MikkTSpace-like).
    A vertex with no usable UV gradient gets any unit vector perpendicular to its normal."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    t = np.asarray(uv, np.float64)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    w0, w1, w2 = t[f[:, 0]], t[f[:, 1]], t[f[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = w1 - w0, w2 - w0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    r = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    su = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r           # dP/du
    sv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r           # dP/dv

    def unit(a):
        ln = np.linalg.norm(a, axis=1, keepdims=True)
        return a / np.maximum(ln, 1e-300)

    su, sv = unit(su), unit(sv)
    corners = ((e1, e2), (p2 - p1, p0 - p1), (p0 - p2, p1 - p2))
    ang = np.concatenate([np.arccos(np.clip(np.sum(unit(a) * unit(b), axis=1), -1.0, 1.0)) for a, b in corners])
    at = f.T.reshape(-1)                                 # corner 0 of every face, then 1, then 2
    # the sums in that order, as np.add.at over the three corners made them (bit for bit), 10x faster
    tan = np.stack([np.bincount(at, np.tile(su[:, k], 3) * ang, len(v)) for k in range(3)], axis=1)
    bit = np.stack([np.bincount(at, np.tile(sv[:, k], 3) * ang, len(v)) for k in range(3)], axis=1)
    nn = unit(n)
    tan = tan - np.sum(tan * nn, axis=1, keepdims=True) * nn
    bad = np.linalg.norm(tan, axis=1) < 1e-12
    if bad.any():                                        # any perpendicular
        helper = np.where(np.abs(nn[bad, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        tan[bad] = helper - np.sum(helper * nn[bad], axis=1, keepdims=True) * nn[bad]
    tan = unit(tan)
    w = np.where(np.sum(np.cross(nn, tan) * bit, axis=1) < 0.0, -1.0, 1.0)
    return np.column_stack([tan, w]).astype(np.float32)


class Frames(NamedTuple):
    """Per face, how the shader's frame varies over it, in texture space (float32; `frame_table`): the
    corner P_a, W with barycentrics (b, c) = W (P - P_a), and N, T, B (bitangent cross(N, T) w), each as
    (value at corner a, difference to corner b, difference to corner c) x xyz."""

    corner: np.ndarray       # (F, 3)
    bary: np.ndarray         # (F, 2, 3)
    normal: np.ndarray       # (F, 3, 3)
    tangent: np.ndarray      # (F, 3, 3)
    bitangent: np.ndarray    # (F, 3, 3)
    relief: np.ndarray       # (F, 3): the relief's weight (`relief_weights`), value at a, to b, to c


FOLD_START, FOLD_END = 80.0, 90.0   # degrees between a face and a vertex normal: the relief fades over this


def relief_weights(vertices, faces, normals, weld=None) -> np.ndarray:
    """Per vertex the weight of the normal map's relief (float64 in [0, 1]): 0 at the corners of a face
    turned away from its vertex normals (a scan's folded spike: a vertex normal more than FOLD_END from
    the face's own), 1 where every face is within FOLD_START, linear between; the smallest over the
    faces round the 3-D vertex (`weld`: one id per vertex, equal for a seam's copies), so both sides of
    a seam fade alike. There the shading frame turns through the face's plane and no map can agree
    with itself across a seam: the map goes flat (the vertex normal) rather than disagree."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    g = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    lg = np.linalg.norm(g, axis=1)
    g /= np.maximum(lg, 1e-300)[:, None]
    nc = n[f] / np.maximum(np.linalg.norm(n[f], axis=2, keepdims=True), 1e-300)      # (F, 3, 3)
    cos = np.einsum("fj,fkj->fk", g, nc).min(axis=1)                                  # worst corner
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    face_w = np.where(lg > 0.0, np.clip((FOLD_END - ang) / (FOLD_END - FOLD_START), 0.0, 1.0), 1.0)
    if face_w.min(initial=1.0) == 1.0:                   # nothing turned (most meshes): no per-vertex pass
        return np.ones(len(v))
    key = np.arange(len(v)) if weld is None else np.asarray(weld, np.int64)
    w = np.ones(int(key.max()) + 1 if len(key) else 0)
    np.minimum.at(w, key[f].reshape(-1), np.repeat(face_w, 3))
    return w[key]


def frame_table(points, vertices, faces, normals, tangents, weld=None) -> Frames:
    """The Frames of the faces at texture-space points `points` (the placed vertices). Vectors are turned
    from object to texture space by the face's own rotation Q: texture space is a similarity s Q of object space per placement, so [E_tex / s | n_tex] = Q [E_obj | n_obj] for the
    edge pairs E and unit normals n, s^2 the ratio of the face's areas; Q follows in closed form
    (the inverse by cross products), elementwise over all faces. `weld` as `relief_weights` takes it."""
    X = np.asarray(points, np.float64)
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    tg = np.asarray(tangents, np.float64)
    b = np.cross(n, tg[:, :3]) * tg[:, 3:4]
    a1, a2 = X[f[:, 1]] - X[f[:, 0]], X[f[:, 2]] - X[f[:, 0]]      # texture-space edges
    o1, o2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]      # object-space edges
    ca = np.cross(a1, a2)
    co = np.cross(o1, o2)
    la = np.linalg.norm(ca, axis=1)
    lo = np.linalg.norm(co, axis=1)
    ok = (la > 1e-30) & (lo > 1e-30)
    sc = np.where(ok, np.sqrt(np.where(ok, la, 1.0) / np.where(ok, lo, 1.0)), 1.0)[:, None]
    ua = ca / np.where(ok, la, 1.0)[:, None]
    uo = co / np.where(ok, lo, 1.0)[:, None]
    # Q = M_a M_o^-1 with M = [e1 e2 u] (columns); M_o^-1 has rows (e2 x u, u x e1, e1 x e2) / det
    r1, r2, r3 = np.cross(o2, uo), np.cross(uo, o1), co
    det = np.einsum("ij,ij->i", o1, r1)
    det = np.where(np.abs(det) > 1e-300, det, 1.0)[:, None]
    cols = (a1 / sc, a2 / sc, ua)

    def turn(w):                                         # Q w for per-face vectors w (F, 3)
        c1 = np.einsum("ij,ij->i", r1, w)[:, None] / det
        c2 = np.einsum("ij,ij->i", r2, w)[:, None] / det
        c3 = np.einsum("ij,ij->i", r3, w)[:, None] / det
        out = cols[0] * c1 + cols[1] * c2 + cols[2] * c3
        return np.where(ok[:, None], out, w)             # degenerate face: the identity
    g11 = np.einsum("ij,ij->i", a1, a1)                  # W = (E^T E)^-1 E^T, E = [a1 a2]
    g12 = np.einsum("ij,ij->i", a1, a2)
    g22 = np.einsum("ij,ij->i", a2, a2)
    gd = g11 * g22 - g12 * g12
    gd = np.where(np.abs(gd) > 1e-300, gd, 1.0)[:, None]
    bary = np.stack([(g22[:, None] * a1 - g12[:, None] * a2) / gd, (g11[:, None] * a2 - g12[:, None] * a1) / gd], axis=1)

    def varying(attr):                                   # (value at a, to b, to c) x xyz
        c0, c1_, c2_ = (turn(attr[f[:, c]]) for c in range(3))
        return np.ascontiguousarray(np.stack([c0, c1_ - c0, c2_ - c0], axis=1), np.float32)
    rw = relief_weights(v, f, n, weld)[f]
    relief = np.ascontiguousarray(np.stack([rw[:, 0], rw[:, 1] - rw[:, 0], rw[:, 2] - rw[:, 0]], axis=1), np.float32)
    return Frames(np.ascontiguousarray(X[f[:, 0]], np.float32), np.ascontiguousarray(bary, np.float32), varying(n),
                  varying(tg[:, :3]), varying(b), relief)


# ----------------------------------------------------------------------------- the kernel

@njit(cache=True, error_model="numpy")
def _chain_row(xyw, m, sd, d):
    """The chain-rule factors of eq. 1-5 at the texture-space points (x, y) = xyw[0:2, t] of m texels into
    d[0:4, t] (float64): (d rr/dx, d rr/dy, d theta/dx, d theta/dy), rr = r (1 + eta) the perturbed
    radius (u1 = uc - rr, u2 = uc + rr) and theta = atan2(|y|, x) the blend angle of eq. 3 (xyw[2, t] =
    theta / pi, the samples' mean; `sd` the wood.model.Solid). Evaluated once per texel (at its samples'
    mean point): they vary on the scale of the object, not of the rings. Straight loops, eq. 4's terms
    outside the texels, so LLVM vectorises them."""
    amps, freqs = sd.amps, sd.freqs
    r = np.empty(m, np.float64)
    for t in range(m):
        x = xyw[0, t]
        y = xyw[1, t]
        rt = max(math.sqrt(x * x + y * y), 1e-6)
        r2 = rt * rt
        r[t] = rt
        d[0, t] = x / rt                                 # d r / dx
        d[1, t] = y / rt
        d[2, t] = -abs(y) / r2                           # d theta / dx
        d[3, t] = (x / r2) if y >= 0 else (-x / r2)
    if sd.mode == MODE_PERTURBED and ring_table(amps, freqs):   # tabulated eta(phi), phi = atan2(y, x)
        for t in range(m):
            x = xyw[0, t]
            y = xyw[1, t]
            eta, deta = shape_eta(x, y, amps)
            r2 = r[t] * r[t]
            d[0, t] = (1.0 + eta) * d[0, t] + r[t] * deta * (-y / r2)
            d[1, t] = (1.0 + eta) * d[1, t] + r[t] * deta * (x / r2)
    elif sd.mode == MODE_PERTURBED:                      # eq. 4: eta = sum A sin(alpha theta)
        eta = np.zeros(m, np.float64)
        deta = np.zeros(m, np.float64)
        for i in range(amps.shape[0]):
            a = amps[i]
            f = freqs[i]
            for t in range(m):
                th = np.float32(xyw[2, t] * math.pi)
                eta[t] += a * sin32(f * th)
                deta[t] += a * f * sin32(f * th + np.float32(math.pi / 2))
        for t in range(m):
            d[0, t] = (1.0 + eta[t]) * d[0, t] + r[t] * deta[t] * d[2, t]
            d[1, t] = (1.0 + eta[t]) * d[1, t] + r[t] * deta[t] * d[3, t]


@njit(cache=True, inline="always", error_model="numpy")
def gather_with_latewood(spec4, mode, u1, u2, v, wt):
    """wood.model.wood_gather_one and `latewood_sample` from one set of taps (the same expressions,
    so the same values): (r, g, b, L, dL/d rr, dL/d(theta / pi), dL/dv)."""
    ww = np.float32(spec4.shape[1] - 3)
    j0, fy = tap_axis(v, np.float32(spec4.shape[0] - 3))
    i0, fx = tap_axis(u1, ww)
    r1, g1, b1 = tap_rgb_at(spec4, i0, fx, j0, fy)          # eq. 1-2: u1 = uc - r
    l1, da, db = tap_l_at(spec4, i0, fx, j0, fy)
    if mode == MODE_REVOLVE:
        return r1, g1, b1, l1, -da, _F0, db
    i2, fx2 = tap_axis(u2, ww)
    r2, g2, b2 = tap_rgb_at(spec4, i2, fx2, j0, fy)         # u2 = uc + r
    l2, da2, db2 = tap_l_at(spec4, i2, fx2, j0, fy)
    q = _F1 - wt                                         # eq. 3
    return (r1 * wt + r2 * q, g1 * wt + g2 * q, b1 * wt + b2 * q,
            wt * l1 + q * l2, q * da2 - wt * da, l1 - l2, wt * db + q * db2)


class MapArgs(NamedTuple):
    """The PBR maps' part of the bake kernel's arguments (`maps_args`; `no_maps` when colour only)."""

    on: bool                # bake the maps at all
    frames: Frames          # frame_table
    rough: float            # the Finish: roughness rho = rough - rough_span L
    rough_span: float
    depth: float            # relief depth h = depth L (specimen px)
    anisotropic: bool       # the finish has anisotropy: bake its map
    mr: np.ndarray          # (R, R, 3) uint8 metallicRoughness out
    nrm: np.ndarray         # (R, R, 3) uint8 tangent-space normal out
    ani: np.ndarray         # (R, R, 3) uint8 anisotropy out, or (1, 1, 3) when the finish has none
    relief: np.ndarray      # (H+3, W+3) float32 relief_l: the normal map's L, band-limited ((1, 1): none)


def maps_args(resolution: int, frames: Frames, finish: Finish, relief: np.ndarray) -> MapArgs:
    """MapArgs of a PBR bake at `resolution` (outputs allocated), `relief` from `relief_l`."""
    res = resolution
    return MapArgs(True, Frames(*(np.ascontiguousarray(a, np.float32) for a in frames)), float(finish.rough),
                   float(finish.rough_span), float(finish.depth), bool(finish.anisotropy > 0),
                   np.zeros((res, res, 3), np.uint8), np.zeros((res, res, 3), np.uint8),
                   np.zeros((res, res, 3) if finish.anisotropy > 0 else (1, 1, 3), np.uint8),
                   np.ascontiguousarray(relief, np.float32))


def no_maps() -> MapArgs:
    """MapArgs of a colour-only bake: the same types (so one compiled kernel serves both), no outputs."""
    z = np.zeros((1, 1, 3), np.uint8)
    v = np.zeros((1, 3, 3), np.float32)
    return MapArgs(False, Frames(np.zeros((1, 3), np.float32), np.zeros((1, 2, 3), np.float32), v, v, v,
                                 np.zeros((1, 3), np.float32)),
                   0.0, 0.0, 0.0, False, z, z, z, np.zeros((1, 1), np.float32))


# The rows of the bake kernel's per-texel sums for `store_maps` (SUM_ROWS, texels) float32: sum rho^2, of
# (dL/d rr, dL/d(theta/pi), dL/dv), of the points x, y, z, of theta / pi.
SUM_A2, SUM_GX, SUM_GY, SUM_GZ, SUM_CX, SUM_CY, SUM_CZ, SUM_W = range(8)
SUM_ROWS = 8


@njit(cache=True, inline="always", error_model="numpy")
def _at(m, f, bb, bc):
    """Per-face vector m[f] (value at corner a, to b, to c) at barycentrics (bb, bc) of face f."""
    return (m[f, 0, 0] + bb * m[f, 1, 0] + bc * m[f, 2, 0], m[f, 0, 1] + bb * m[f, 1, 1] + bc * m[f, 2, 1],
            m[f, 0, 2] + bb * m[f, 1, 2] + bc * m[f, 2, 2])


@njit(cache=True, inline="always")
def _byte(x):
    """[-1, 1] -> 0..255, rounded, clamped (NaN -> 0)."""
    return np.uint8(min(max(int((x * 0.5 + 0.5) * 255.0 + 0.5), 0), 255))


@njit(cache=True, error_model="numpy")
def store_maps(ma, k, cols, own, inv, sums, m, sd):
    """Texels (k, cols[t]), t < m, of the maps of `ma` from their sub-samples' sums (sums[:, t], the SUM_*
    rows, float32) on faces own[t] (the owners' Frames), inv[t] 1 / samples, `sd` the wood.model.Solid.
    Roughness as the sqrt of the mean rho^2; the normal from the mean gradient of h = depth L, by the chain
    rule at the mean point. A row of texels at once: the frames are read per texel, then the arithmetic
    runs in straight loops over the row, which LLVM vectorises."""
    fr = ma.frames
    depth = np.float32(ma.depth)
    nb = np.empty((10, m), np.float32)    # per texel N, T, B and the relief's weight at the samples' mean point
    xyw = np.empty((3, m), np.float32)    # the mean point's x, y and theta / pi
    for t in range(m):
        f = own[t]
        iv = inv[t]
        cx = sums[SUM_CX, t] * iv
        cy = sums[SUM_CY, t] * iv
        # the shader's frame at the texel (owner face, interpolated at the samples' mean point)
        qx = cx - fr.corner[f, 0]
        qy = cy - fr.corner[f, 1]
        qz = sums[SUM_CZ, t] * iv - fr.corner[f, 2]
        w = fr.bary
        bb = w[f, 0, 0] * qx + w[f, 0, 1] * qy + w[f, 0, 2] * qz
        bc = w[f, 1, 0] * qx + w[f, 1, 1] * qy + w[f, 1, 2] * qz
        # clamped into the face: a gutter texel's frame is the one the viewer interpolates at the face's
        # edge, not the vertex frame extrapolated past it (which turns fast on small faces of a crease)
        bb = max(bb, _F0)
        bc = max(bc, _F0)
        if bb + bc > _F1:
            sbc = bb + bc
            bb = bb / sbc
            bc = bc / sbc
        nb[0, t], nb[1, t], nb[2, t] = _at(fr.normal, f, bb, bc)
        nb[3, t], nb[4, t], nb[5, t] = _at(fr.tangent, f, bb, bc)
        nb[6, t], nb[7, t], nb[8, t] = _at(fr.bitangent, f, bb, bc)
        nb[9, t] = fr.relief[f, 0] + bb * fr.relief[f, 1] + bc * fr.relief[f, 2]
        xyw[0, t] = cx
        xyw[1, t] = cy
        xyw[2, t] = sums[SUM_W, t] * iv
    d = np.empty((4, m), np.float64)
    _chain_row(xyw, m, sd, d)
    out = np.empty((7, m), np.uint8)      # roughness, normal xyz, anisotropy xy and strength
    for t in range(m):
        iv = inv[t]
        rho = math.sqrt(max(sums[SUM_A2, t] * iv, 0.0))
        out[0, t] = np.uint8(min(max(int(rho * 255.0 + 0.5), 0), 255))
        nx, ny, nz = nb[0, t], nb[1, t], nb[2, t]
        tx_, ty_, tz_ = nb[3, t], nb[4, t], nb[5, t]
        bx, by, bz = nb[6, t], nb[7, t], nb[8, t]
        ln = math.sqrt(nx * nx + ny * ny + nz * nz) + 1e-30
        nx, ny, nz = nx / ln, ny / ln, nz / ln
        ln = math.sqrt(tx_ * tx_ + ty_ * ty_ + tz_ * tz_) + 1e-30
        tx_, ty_, tz_ = tx_ / ln, ty_ / ln, tz_ / ln
        ln = math.sqrt(bx * bx + by * by + bz * bz) + 1e-30
        bx, by, bz = bx / ln, by / ln, bz / ln
        # inverse of the frame [T B N] by its cofactors: rows B x N, N x T, T x B over det
        c1x = by * nz - bz * ny
        c1y = bz * nx - bx * nz
        c1z = bx * ny - by * nx
        c2x = ny * tz_ - nz * ty_
        c2y = nz * tx_ - nx * tz_
        c2z = nx * ty_ - ny * tx_
        c3x = ty_ * bz - tz_ * by
        c3y = tz_ * bx - tx_ * bz
        c3z = tx_ * by - ty_ * bx
        det = tx_ * c1x + ty_ * c1y + tz_ * c1z
        det = 1e-6 if abs(det) < 1e-6 else det
        # texture-space gradient of L by the chain rule (factors at the mean point), then the
        # perturbed normal: N - depth * (gradient of h on the tangent plane)
        dw = depth * nb[9, t]
        hr = sums[SUM_GX, t] * iv * dw
        ht = sums[SUM_GY, t] * iv * dw * _INV_PI
        sx = hr * d[0, t] + ht * d[2, t]
        sy = hr * d[1, t] + ht * d[3, t]
        sz = sums[SUM_GZ, t] * iv * dw
        dn = sx * nx + sy * ny + sz * nz
        px_ = nx - (sx - dn * nx)
        py_ = ny - (sy - dn * ny)
        pz_ = nz - (sz - dn * nz)
        mx = (c1x * px_ + c1y * py_ + c1z * pz_) / det
        my = (c2x * px_ + c2y * py_ + c2z * pz_) / det
        mz = (c3x * px_ + c3y * py_ + c3z * pz_) / det
        ln = math.sqrt(mx * mx + my * my + mz * mz) + 1e-30
        out[1, t] = _byte(mx / ln)
        out[2, t] = _byte(my / ln)
        out[3, t] = _byte(mz / ln)
        if ma.anisotropic:   # fibre direction: the trunk axis (texture z) on the tangent plane
            ex = -nz * nx
            ey = -nz * ny
            ez = 1.0 - nz * nz
            st = math.sqrt(max(ez, 0.0))                  # |axis on the plane| = sin(axis, normal)
            ax = (c1x * ex + c1y * ey + c1z * ez) / det
            ay = (c2x * ex + c2y * ey + c2z * ez) / det
            la = math.sqrt(ax * ax + ay * ay)
            flat = la < 1e-9
            out[4, t] = _byte(1.0 if flat else ax / la)
            out[5, t] = _byte(0.0 if flat else ay / la)
            out[6, t] = np.uint8(min(max(int(st * 255.0 + 0.5), 0), 255))
    for t in range(m):
        i = cols[t]
        ma.mr[k, i, 0] = 255
        ma.mr[k, i, 1] = out[0, t]
        ma.mr[k, i, 2] = 0
        ma.nrm[k, i, 0] = out[1, t]
        ma.nrm[k, i, 1] = out[2, t]
        ma.nrm[k, i, 2] = out[3, t]
        if ma.anisotropic:
            ma.ani[k, i, 0] = out[4, t]
            ma.ani[k, i, 1] = out[5, t]
            ma.ani[k, i, 2] = out[6, t]


# ----------------------------------------------------------------------------- the material

def material(maps: tuple[str, ...], finish_name: str, first_texture: int = 1) -> tuple[dict, list[str], list[str]]:
    """(glTF material, the maps in texture order after the base colour, extensionsUsed) of a PBR bake."""
    fin = FINISHES[finish_name]
    pbr = {"baseColorTexture": {"index": 0}, "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
           "roughnessFactor": BASE_ROUGHNESS if finish_name == "raw" else round(fin.rough - fin.rough_span / 2, 4)}
    mat = {"name": "wood", "pbrMetallicRoughness": pbr}
    order, ext = [], {}
    idx = first_texture
    if "roughness" in maps:
        pbr["metallicRoughnessTexture"] = {"index": idx}
        pbr["roughnessFactor"] = 1.0
        pbr["metallicFactor"] = 1.0           # the texture's B (0) is the metallic
        order.append("roughness")
        idx += 1
    if "normal" in maps:
        mat["normalTexture"] = {"index": idx, "scale": 1.0}
        order.append("normal")
        idx += 1
    if fin.clearcoat is not None:
        ext["KHR_materials_clearcoat"] = {"clearcoatFactor": fin.clearcoat[0],
                                          "clearcoatRoughnessFactor": fin.clearcoat[1]}
    if "anisotropy" in maps:
        ext["KHR_materials_anisotropy"] = {"anisotropyStrength": fin.anisotropy, "anisotropyRotation": 0.0,
                                           "anisotropyTexture": {"index": idx}}
        order.append("anisotropy")
        idx += 1
    if ext:
        mat["extensions"] = ext
    return mat, order, sorted(ext)


def needs_tangents(maps: tuple[str, ...]) -> bool:
    return "normal" in maps or "anisotropy" in maps
