"""The preview's deferred shader: per pixel, the triangle the rasteriser left is interpolated again
(perspective-correct, with the UVs' screen-space derivatives), its textures sampled and the pixel lit.

Lighting is in linear light: Phong reflection with Blinn's half vector, ambient + diffuse + a modest
white specular (shininess 32) from a key and a weaker fill light fixed relative to the camera;
two-sided (normals are turned towards the viewer). A glTF material's maps shade too: the
`normalTexture` (tangent space, decoded against the file's TANGENT, else tangents from the UVs as the
bake makes them: n = x T + y B + z N, B = cross(N, T) w, x and y times the texture's scale) perturbs
the shading normal; the `metallicRoughnessTexture`'s G times `roughnessFactor` sets the specular lobe:
Blinn-Phong with the exponent of GGX's width, n = 2 / alpha^2 - 2 (alpha = roughness^2, at least
`MIN_ALPHA`: the lights are not points), normalised as (n + 8) / (32 + 8), so n = 32 is the plain
lobe; `KHR_materials_clearcoat` adds a second lobe of its own roughness on the geometric normal (the
glTF rule without a clearcoat normal map). Metallic, anisotropy and occlusion are not shaded. A
material without a metallicRoughnessTexture keeps the plain lobe and one without a normal map the
interpolated normal, so a colour-only bake renders as it did before the maps were shaded, bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from bake.preview.textures import TexCoord, sample_trilinear

AMBIENT = 0.14
SHININESS = 32.0
#: Narrowest specular lobe shaded (GGX alpha): the key and fill lights stand for small area lights,
#: so a mirror-like clearcoat shows a glint a few pixels wide rather than a sub-pixel spark.
MIN_ALPHA = 0.1
#: Specular weight of a clearcoat lobe relative to the light's specular (a dielectric coat, as the base).
CLEARCOAT_SPECULAR = 1.0
# Directions *towards* the light in camera space (x right, y up, z towards the viewer).
KEY_DIR = (-0.45, 0.65, 0.62)  # upper left, in front
KEY_DIFFUSE = 0.85
KEY_SPECULAR = 0.22
FILL_DIR = (0.75, -0.05, 0.45)  # right, slightly low
FILL_DIFFUSE = 0.30
FILL_SPECULAR = 0.05


class Lights(NamedTuple):
    """The lights and the lobe constants, as the kernel reads them (scalars stay run-time values)."""

    direction: np.ndarray   # (n, 3) unit directions towards the lights, camera space
    diffuse: np.ndarray     # (n,)
    specular: np.ndarray    # (n,)
    ambient: float
    shininess: float
    min_alpha: float
    clearcoat_specular: float


def lights() -> Lights:
    """The key and fill lights and the look's constants."""
    dirs = [np.asarray(d, dtype=np.float64) for d in (KEY_DIR, FILL_DIR)]
    return Lights(np.asarray([d / np.linalg.norm(d) for d in dirs], dtype=np.float64),
                  np.asarray([KEY_DIFFUSE, FILL_DIFFUSE], dtype=np.float64),
                  np.asarray([KEY_SPECULAR, FILL_SPECULAR], dtype=np.float64),
                  AMBIENT, SHININESS, MIN_ALPHA, CLEARCOAT_SPECULAR)


class ScreenArgs(NamedTuple):
    """What the rasteriser left per pixel and per vertex (`raster.rasterize`)."""

    tri_id: np.ndarray      # (H, W) triangle per pixel, -1 background
    sx: np.ndarray          # per vertex screen x, y and 1 / w
    sy: np.ndarray
    iw: np.ndarray


class SurfaceArgs(NamedTuple):
    """The mesh in view space."""

    faces: np.ndarray
    pos: np.ndarray
    nrm: np.ndarray
    uv: np.ndarray
    tan: np.ndarray         # (V, 3) view-space tangents
    tan_w: np.ndarray       # (V,) their handedness, +-1
    face_mat: np.ndarray


class Interp(NamedTuple):
    """A pixel inside a triangle: perspective-correct barycentrics b0..b2 and what the UV derivatives
    need: the screen-space barycentrics' (constant) x and y derivatives, the corners' 1/w and their
    interpolated q = 1/w."""

    b0: float
    b1: float
    b2: float
    l0x: float
    l1x: float
    l2x: float
    l0y: float
    l1y: float
    l2y: float
    wa: float
    wb: float
    wc: float
    q: float


@njit(cache=True, inline="always")
def _dot(p, r):
    return p[0] * r[0] + p[1] * r[1] + p[2] * r[2]


@njit(cache=True, inline="always")
def _interp(arr, tri, it, k):
    """Attribute column k of arr at the pixel (perspective-correct)."""
    return it.b0 * arr[tri[0], k] + it.b1 * arr[tri[1], k] + it.b2 * arr[tri[2], k]


@njit(cache=True, inline="always")
def _interp3(arr, tri, it):
    return _interp(arr, tri, it, 0), _interp(arr, tri, it, 1), _interp(arr, tri, it, 2)


@njit(cache=True, inline="always")
def _pixel_weights(scr, tri, px, py):
    """The `Interp` of pixel centre (px, py) in triangle `tri` (its corners' vertex indices)."""
    a, b, c = tri
    xa, xb, xc = scr.sx[a], scr.sx[b], scr.sx[c]
    ya, yb, yc = scr.sy[a], scr.sy[b], scr.sy[c]
    inv = 1.0 / ((xb - xa) * (yc - ya) - (xc - xa) * (yb - ya))
    # screen-space barycentrics and their (constant) derivatives
    l0x = (yb - yc) * inv
    l0y = (xc - xb) * inv
    l1x = (yc - ya) * inv
    l1y = (xa - xc) * inv
    l2x = -l0x - l1x
    l2y = -l0y - l1y
    l0 = ((xb - px) * (yc - py) - (xc - px) * (yb - py)) * inv
    l1 = ((xc - px) * (ya - py) - (xa - px) * (yc - py)) * inv
    l2 = 1.0 - l0 - l1
    wa, wb, wc = scr.iw[a], scr.iw[b], scr.iw[c]
    q = l0 * wa + l1 * wb + l2 * wc  # interpolated 1/w
    return Interp(l0 * wa / q, l1 * wb / q, l2 * wc / q, l0x, l1x, l2x, l0y, l1y, l2y, wa, wb, wc, q)


@njit(cache=True, inline="always")
def _view_and_normal(sg, tri, it):
    """(unit direction to the eye, unit shading normal on the visible side, whether it was flipped,
    the face normal turned towards the viewer), view space."""
    a, b, c = tri
    pos = sg.pos
    P0, P1, P2 = _interp3(pos, tri, it)
    pl = math.sqrt(P0 * P0 + P1 * P1 + P2 * P2)
    view = (-P0 / pl, -P1 / pl, -P2 / pl)
    e10 = pos[b, 0] - pos[a, 0]
    e11 = pos[b, 1] - pos[a, 1]
    e12 = pos[b, 2] - pos[a, 2]
    e20 = pos[c, 0] - pos[a, 0]
    e21 = pos[c, 1] - pos[a, 1]
    e22 = pos[c, 2] - pos[a, 2]
    g = (e11 * e22 - e12 * e21, e12 * e20 - e10 * e22, e10 * e21 - e11 * e20)
    if _dot(g, view) < 0.0:  # turn the face towards the viewer
        g = (-g[0], -g[1], -g[2])
    N0, N1, N2 = _interp3(sg.nrm, tri, it)
    nl = math.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
    if nl < 1e-12:
        N0, N1, N2 = g
        nl = math.sqrt(N0 * N0 + N1 * N1 + N2 * N2)
    n = (N0 / nl, N1 / nl, N2 / nl)
    flip = _dot(n, g) < 0.0
    if flip:  # two-sided: shading normal on the visible side
        n = (-n[0], -n[1], -n[2])
    return view, n, flip


@njit(cache=True, inline="always")
def _tex_coord(uv, tri, it):
    """The pixel's `TexCoord`: d(attr)/dx = (d(attr*q)/dx - attr * dq/dx) / q, attr*q and q affine in screen."""
    a, b, c = tri
    ua, ub, uc = uv[a, 0], uv[b, 0], uv[c, 0]
    va, vb, vc = uv[a, 1], uv[b, 1], uv[c, 1]
    u = it.b0 * ua + it.b1 * ub + it.b2 * uc
    v = it.b0 * va + it.b1 * vb + it.b2 * vc
    qx = it.l0x * it.wa + it.l1x * it.wb + it.l2x * it.wc
    qy = it.l0y * it.wa + it.l1y * it.wb + it.l2y * it.wc
    dudx = (it.l0x * it.wa * ua + it.l1x * it.wb * ub + it.l2x * it.wc * uc - u * qx) / it.q
    dudy = (it.l0y * it.wa * ua + it.l1y * it.wb * ub + it.l2y * it.wc * uc - u * qy) / it.q
    dvdx = (it.l0x * it.wa * va + it.l1x * it.wb * vb + it.l2x * it.wc * vc - v * qx) / it.q
    dvdy = (it.l0y * it.wa * va + it.l1y * it.wb * vb + it.l2y * it.wc * vc - v * qy) / it.q
    return TexCoord(u, v, dudx, dvdx, dudy, dvdy)


@njit(cache=True, inline="always")
def _normal_mapped(sg, tri, it, n, flip, code, scale):
    """The shading normal n perturbed by the normal map's sample `code` (rgb in [0, 1]) of the given
    scale, in the tangent frame on the unflipped normal: T Gram-Schmidt'ed, B = cross(N, T) w.
    n unchanged where the frame or the result degenerates."""
    s0 = -1.0 if flip else 1.0
    M0 = s0 * n[0]
    M1 = s0 * n[1]
    M2 = s0 * n[2]
    T0, T1, T2 = _interp3(sg.tan, tri, it)
    tw = 1.0 if sg.tan_w[tri[0]] >= 0.0 else -1.0
    d = T0 * M0 + T1 * M1 + T2 * M2
    T0 -= d * M0
    T1 -= d * M1
    T2 -= d * M2
    tl = math.sqrt(T0 * T0 + T1 * T1 + T2 * T2)
    if not (tl > 1e-12):
        return n
    T0 /= tl
    T1 /= tl
    T2 /= tl
    B0 = tw * (M1 * T2 - M2 * T1)
    B1 = tw * (M2 * T0 - M0 * T2)
    B2 = tw * (M0 * T1 - M1 * T0)
    x_ = (2.0 * code[0] - 1.0) * scale
    y_ = (2.0 * code[1] - 1.0) * scale
    z_ = 2.0 * code[2] - 1.0
    P0 = x_ * T0 + y_ * B0 + z_ * M0
    P1 = x_ * T1 + y_ * B1 + z_ * M1
    P2 = x_ * T2 + y_ * B2 + z_ * M2
    pl2 = math.sqrt(P0 * P0 + P1 * P1 + P2 * P2)
    if not (pl2 > 1e-12):
        return n
    return s0 * P0 / pl2, s0 * P1 / pl2, s0 * P2 / pl2


@njit(cache=True)
def _lobe(rough, min_alpha, shininess):
    """(Blinn-Phong exponent, peak normalisation) of a lobe of roughness `rough`: GGX's alpha =
    rough^2 (at least min_alpha), n = 2 / alpha^2 - 2, scaled by (n + 8) / (shininess + 8)."""
    alpha = max(rough * rough, min_alpha)
    n = max(2.0 / (alpha * alpha) - 2.0, 1.0)
    return n, (n + 8.0) / (shininess + 8.0)


@njit(cache=True, inline="always")
def _blinn_phong(light, n, view, coat_n, rough, coat, coat_rough):
    """(diffuse factor with ambient, white specular) at shading normal n seen from `view`: the base
    lobe (the plain one where rough < 0) and a clearcoat lobe of weight `coat` on `coat_n`."""
    dif = light.ambient
    spec = 0.0
    n_exp = light.shininess
    n_norm = 1.0
    if rough >= 0.0:
        n_exp, n_norm = _lobe(rough, light.min_alpha, light.shininess)
    c_exp, c_norm = _lobe(coat_rough, light.min_alpha, light.shininess)
    for k in range(light.direction.shape[0]):
        L = (light.direction[k, 0], light.direction[k, 1], light.direction[k, 2])
        ndl = _dot(n, L)
        if ndl <= 0.0:
            continue
        dif += light.diffuse[k] * ndl
        H = (L[0] + view[0], L[1] + view[1], L[2] + view[2])
        hl = math.sqrt(H[0] * H[0] + H[1] * H[1] + H[2] * H[2])
        if hl > 1e-12:
            ndh = _dot(n, H) / hl
            if ndh > 0.0:
                if rough >= 0.0:
                    spec += light.specular[k] * n_norm * ndh ** n_exp
                else:
                    spec += light.specular[k] * ndh ** light.shininess
            if coat > 0.0 and _dot(coat_n, L) > 0.0:
                gdh = _dot(coat_n, H) / hl
                if gdh > 0.0:
                    spec += coat * light.clearcoat_specular * light.specular[k] * c_norm * gdh ** c_exp
    return dif, spec


@njit(cache=True, parallel=True)
def shade(scr, sg, mats, mips, light, bg, out):
    """Deferred shading of every pixel into `out` (H, W, 3) float32 linear light: `scr` a ScreenArgs,
    `sg` a SurfaceArgs, `mats` the scene's Materials, `mips` its Mips, `light` the Lights, `bg` the
    linear background."""
    height, width = scr.tri_id.shape
    for y in prange(height):
        py = y + 0.5
        for x in range(width):
            t = scr.tri_id[y, x]
            if t < 0:
                out[y, x, 0] = bg[0]
                out[y, x, 1] = bg[1]
                out[y, x, 2] = bg[2]
                continue
            tri = (sg.faces[t, 0], sg.faces[t, 1], sg.faces[t, 2])
            it = _pixel_weights(scr, tri, x + 0.5, py)
            view, n, flip = _view_and_normal(sg, tri, it)
            m = sg.face_mat[t]
            tex = mats.base_tex[m]
            ntex = mats.normal_tex[m]
            rtex = mats.rough_tex[m]
            cr = mats.base_color[m, 0]
            cg = mats.base_color[m, 1]
            cb = mats.base_color[m, 2]
            coat_n = n  # the interpolated normal (the clearcoat's)
            rough = -1.0
            if tex >= 0 or ntex >= 0 or rtex >= 0:
                st = _tex_coord(sg.uv, tri, it)
                if tex >= 0:
                    tr, tg, tb = sample_trilinear(mips, tex, st)
                    cr *= tr
                    cg *= tg
                    cb *= tb
                if rtex >= 0:
                    _, rg, _ = sample_trilinear(mips, rtex, st)
                    rough = min(max(rg * mats.roughness[m], 0.0), 1.0)
                if ntex >= 0:
                    n = _normal_mapped(sg, tri, it, n, flip, sample_trilinear(mips, ntex, st), mats.normal_scale[m])
            dif, spec = _blinn_phong(light, n, view, coat_n, rough, mats.clearcoat[m], mats.clearcoat_roughness[m])
            out[y, x, 0] = cr * dif + spec
            out[y, x, 1] = cg * dif + spec
            out[y, x, 2] = cb * dif + spec
