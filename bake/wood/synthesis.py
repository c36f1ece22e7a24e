"""Eq. 7 by texture synthesis, the lookup (issue 17): the compiled indirection through the tables of
`bake.specimen.synthmap.SynthMap`, read where a sample lands (the bake kernel, next to the B-spline
lookup), so the enlarged specimen is never built. See bake/specimen/synthmap.py for the tables."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bake.wood.model import bilerp, latewood_sample, wood_gather_one
from bake.wood.prefilter import gather_filtered

KNOT_R = 48.0        # px of radius between independent synthetic ring wanders (bake.specimen.synthmap)
LOW = 4              # px between samples of the blurred specimen (the blend's local mean)
KNOT_COLS = 10       # a placed branch: z0, phi, slope, r_start, scale x, scale z, flip x, flip z, source, ramp
NPARAMS = 19         # SynthMap.params: cr, cv, overlap_r, overlap_v, z0, r_in, h, centre_u, vlo, max slope,
                     # knot reach along z (px), knot patch half size (px), colour drift (log per px, rgb),
                     # extension start radius, drift cap radius, first and end row read (the photo's
                     # frame lines outside them)


def no_knots():
    """The knot tables of no knots (heights, branches, patches)."""
    return np.zeros(0, np.float64), np.zeros((0, KNOT_COLS), np.float32), np.zeros((1, 1, 1, 3), np.float32)


@njit(cache=True, nogil=True, error_model="numpy")
def synth_gather(spec4, mode, u1, u2, v, wt, syn, filt, lat, pf, dux, duy, dvx, dvy, base):
    """Linear colour (float32 rgb) of the enlarged specimen at pass-1 values (u1, u2, v, wt), given in
    px of the enlarged specimen about the original centre line and height: up to four cells (two
    radial columns x two along z) give source rows and ring wanders; the rings are read at the
    blended wander (so overlapping cells' rings coincide: no ghosts), at the source radius of the
    ring table, and the taps blended variance-preservingly. `filt` reads each tap through the
    prefilter (`pf`, footprint dux..dvy: each cell is a translation), else bilinear. Returns
    (r, g, b, L, dL/d rr, dL/d(theta / pi), dL/dv): with `lat`, the 4th channel (the PBR pass's
    latewood indicator, wood.model.latewood_sample) of the same taps, blended linearly by their
    weights; each cell maps the enlarged log to the source by a translation in (rr, v), so the
    source's derivatives are the enlarged log's. Without `lat` those four are 0."""
    shift, offsets, phase, low, wander, band, extw, prm, kz, kn, kpatch = syn
    cr, cv, ovr, ovv, z0, hh = prm[0], prm[1], prm[2], prm[3], prm[4], prm[6]
    uc = prm[7]
    r = 0.5 * (float(u2) - float(u1))
    z = float(v) - 0.5 * hh
    na = offsets.shape[0]
    xa = r / cr
    a0 = int(math.floor(xa))
    fa = xa - a0
    oa = 0.5 * ovr / cr
    a1 = a0
    wa = 1.0
    if fa < oa:
        a1 = a0 - 1
        t = (fa + oa) / (2 * oa)
        wa = t * t * (3 - 2 * t)
    elif fa > 1 - oa:
        a1 = a0 + 1
        t = (fa - (1 - oa)) / (2 * oa)
        wa = 1.0 - t * t * (3 - 2 * t)
    a0 = min(max(a0, 0), na - 1)
    a1 = min(max(a1, 0), na - 1)
    ob = 0.5 * ovv / cv
    va0, wa0, va1, wa1 = _cells(z, a0, z0, phase[a0], cv, ob, offsets, prm[17], prm[18])
    vb0, wb0, vb1, wb1 = _cells(z, a1, z0, phase[a1], cv, ob, offsets, prm[17], prm[18])
    wa0 *= wa
    wa1 *= wa
    wb0 *= 1.0 - wa
    wb1 *= 1.0 - wa
    da0 = _wander_at(wander, band[a0], va0)
    da1 = _wander_at(wander, band[a0], va1) if wa1 > 0.0 else 0.0
    db0 = _wander_at(wander, band[a1], vb0) if wb0 > 0.0 else 0.0
    db1 = _wander_at(wander, band[a1], vb1) if wb1 > 0.0 else 0.0
    # taps reading the same rows (the specimen's own cells, clamped indices) are one tap
    if wa1 > 0.0 and abs(va1 - va0) < 1e-3:
        da0 = (wa0 * da0 + wa1 * da1) / (wa0 + wa1)
        wa0 += wa1
        wa1 = 0.0
    if wb1 > 0.0 and abs(vb1 - vb0) < 1e-3:
        db0 = (wb0 * db0 + wb1 * db1) / (wb0 + wb1)
        wb0 += wb1
        wb1 = 0.0
    if wb0 > 0.0 and abs(vb0 - va0) < 1e-3:
        da0 = (wa0 * da0 + wb0 * db0) / (wa0 + wb0)
        wa0 += wb0
        wb0 = 0.0
    elif wb0 > 0.0 and wa1 > 0.0 and abs(vb0 - va1) < 1e-3:
        da1 = (wa1 * da1 + wb0 * db0) / (wa1 + wb0)
        wa1 += wb0
        wb0 = 0.0
    if wb1 > 0.0 and abs(vb1 - va0) < 1e-3:
        da0 = (wa0 * da0 + wb1 * db1) / (wa0 + wb1)
        wa0 += wb1
        wb1 = 0.0
    elif wb1 > 0.0 and wa1 > 0.0 and abs(vb1 - va1) < 1e-3:
        da1 = (wa1 * da1 + wb1 * db1) / (wa1 + wb1)
        wa1 += wb1
        wb1 = 0.0
    ve = z + 0.5 * hh - prm[8]                 # height in the ring-wander table
    dm = wa * _ring_wander(extw, band, a0, r, cr, ve) + (1.0 - wa) * _ring_wander(extw, band, a1, r, cr, ve)
    rho = r - dm                                  # radius in the straightened specimen
    ir = int(rho) if rho > 0.0 else 0
    ir = min(ir, shift.shape[0] - 1)
    rs = rho + float(shift[ir])                   # ring table: the source ring's radius
    q = np.float32(1.0) - wt if mode != 0 else np.float32(0.0)
    sr = 0.0
    sg = 0.0
    sb = 0.0
    lr = 0.0
    lg = 0.0
    lb = 0.0
    sw2 = 0.0
    sl = sdr = sdt = sdz = sw1 = 0.0
    for i in range(4):
        wi = wa0 if i == 0 else (wa1 if i == 1 else (wb0 if i == 2 else wb1))
        if wi <= 0.0:
            continue
        vi = va0 if i == 0 else (va1 if i == 1 else (vb0 if i == 2 else vb1))
        di = da0 if i == 0 else (da1 if i == 1 else (db0 if i == 2 else db1))
        src = rs + di
        p1 = np.float32(uc - src)
        p2 = np.float32(uc + src)
        vv = np.float32(vi)
        if filt:
            r_, g_, b_ = gather_filtered(pf, mode, p1, p2, vv, wt, dux, duy, dvx, dvy, base)
        else:
            r_, g_, b_ = wood_gather_one(spec4, mode, p1, p2, vv, wt)
        sr += wi * r_
        sg += wi * g_
        sb += wi * b_
        sw2 += wi * wi
        if lat:
            l_, dr_, dt_, dz_ = latewood_sample(spec4, mode, p1, p2, vv, wt)
            sl += wi * l_
            sdr += wi * dr_
            sdt += wi * dt_
            sdz += wi * dz_
            sw1 += wi
        if wi < 0.999:       # the local mean of this tap (eq. 3 weighted), for the blend
            m1r, m1g, m1b = _low(low, p1, vv)
            m2r, m2g, m2b = _low(low, p2, vv)
            p = 1.0 - q
            lr += wi * (p * m1r + q * m2r)
            lg += wi * (p * m1g + q * m2g)
            lb += wi * (p * m1b + q * m2b)
    if sw2 >= 0.999:          # one tap
        yr, yg, yb = sr, sg, sb
    else:   # variance-preserving blend of the detail (Heitz and Neyret 2018), the local means blended linearly
        g = 1.0 / math.sqrt(sw2)
        yr = max(lr + (sr - lr) * g, 0.0)
        yg = max(lg + (sg - lg) * g, 0.0)
        yb = max(lb + (sb - lb) * g, 0.0)
    er = eg = eb = 0.0        # log colour factors, applied in one exp per channel
    if rho >= prm[15]:        # beyond the specimen's last ring: the rim's colour drift, continued outward
        dx = min(rho, prm[16]) - rs               # from the source ring's radius to this one's (capped)
        er, eg, eb = prm[12] * dx, prm[13] * dx, prm[14] * dx
    if kn.shape[0] > 0:       # placed branches (knots) darken the wood where they cross this ring
        kr, kg, kb = _knots(kz, kn, kpatch, prm, r, z, float(wt))
        er += kr
        eg += kg
        eb += kb
    if er != 0.0 or eg != 0.0 or eb != 0.0:
        yr *= math.exp(er)
        yg *= math.exp(eg)
        yb *= math.exp(eb)
    k = 1.0 / sw1 if sw1 > 0.0 else 0.0
    return (np.float32(yr), np.float32(yg), np.float32(yb),
            np.float32(sl * k), np.float32(sdr * k), np.float32(sdt * k), np.float32(sdz * k))


@njit(cache=True, nogil=True, error_model="numpy")
def _knots(kz, kn, kpatch, prm, r, z, wt):
    """Sum of the log ratios (rgb) of the placed branches at ring radius r, height z, azimuth wt
    (theta / pi): branch k crosses the ring surface at height z0 + slope r, azimuth phi; its source
    knot's patch is read at the arc length and height from there, scaled, flipped, and grown from a
    bud over `ramp` px of radius after r_start (bake.specimen.synthmap.place_knots)."""
    smax, reach, ph = prm[9], prm[10], prm[11]
    n = kz.shape[0]
    i = np.searchsorted(kz, z - smax * r - reach)
    lr = 0.0
    lg = 0.0
    lb = 0.0
    pm = kpatch.shape[1] - 1.001
    while i < n and kz[i] <= z + reach:
        k = i
        i += 1
        rs = kn[k, 3]
        if r <= rs:
            continue
        dz = z - (kz[k] + kn[k, 2] * r)
        if abs(dz) >= reach:
            continue
        dt = (wt - kn[k, 1]) * math.pi * r
        if abs(dt) >= reach * 2.0:
            continue
        t = min((r - rs) / kn[k, 9], 1.0)
        gr = t * t * (3.0 - 2.0 * t)
        sz = 0.4 + 0.6 * gr
        x = kn[k, 6] * dt / (kn[k, 4] * sz) + ph
        y = kn[k, 7] * dz / (kn[k, 5] * sz) + ph
        if not (x >= 0.0 and y >= 0.0 and x < pm and y < pm):
            continue
        ix = int(x)
        iy = int(y)
        fx = x - ix
        fy = y - iy
        src = int(kn[k, 8])
        for c in range(3):
            v = bilerp(kpatch[src, iy, ix, c], kpatch[src, iy, ix + 1, c], kpatch[src, iy + 1, ix, c],
                       kpatch[src, iy + 1, ix + 1, c], fx, 1.0 - fx, fy, 1.0 - fy)
            if c == 0:
                lr += gr * v
            elif c == 1:
                lg += gr * v
            else:
                lb += gr * v
    return lr, lg, lb


@njit(cache=True, nogil=True, error_model="numpy")
def _cells(z, a, z0, ph, cv, ob, offsets, lo, hi):
    """The (one or two) cells of radial column a at height z: (source row, weight) x 2 (weight 0: none).
    Rows past the rows read, [lo, hi) (the specimen less its frame lines), are mirrored along the grain."""
    nb = offsets.shape[1]
    zl = z - z0 - ph
    xb = zl / cv
    b0 = int(math.floor(xb))
    fb = xb - b0
    b1 = b0
    wb = 1.0
    if fb < ob:
        b1 = b0 - 1
        t = (fb + ob) / (2 * ob)
        wb = t * t * (3 - 2 * t)
    elif fb > 1 - ob:
        b1 = b0 + 1
        t = (fb - (1 - ob)) / (2 * ob)
        wb = 1.0 - t * t * (3 - 2 * t)
    v0 = zl - b0 * cv + offsets[a, min(max(b0, 0), nb - 1)]
    v1 = zl - b1 * cv + offsets[a, min(max(b1, 0), nb - 1)]
    v0 = 2.0 * lo - v0 if v0 < lo else v0
    v0 = max(2.0 * hi - v0, lo) if v0 > hi else v0
    v1 = 2.0 * lo - v1 if v1 < lo else v1
    v1 = max(2.0 * hi - v1, lo) if v1 > hi else v1
    return v0, wb, v1, 1.0 - wb


@njit(cache=True, nogil=True, error_model="numpy")
def _ring_wander(extw, band, a, r, cr, ve):
    """The wander the rings of the enlarged specimen follow at radius r, table row ve, in column a:
    the column's band inside the specimen's radius; beyond it interpolated between the realisations
    every KNOT_R px."""
    last = band[band.shape[0] - 1]
    if band[a] < last:
        return _wander_at(extw, band[a], ve)
    x = max(r - last * cr, 0.0) / KNOT_R
    k = int(x)
    f = x - k
    k0 = min(last + k, extw.shape[0] - 1)
    k1 = min(k0 + 1, extw.shape[0] - 1)
    return (1.0 - f) * _wander_at(extw, k0, ve) + f * _wander_at(extw, k1, ve)


@njit(cache=True, nogil=True, error_model="numpy")
def _wander_at(wander, bd, v):
    """Ring wander of band bd at source row v (linear between row centres)."""
    nh = wander.shape[1]
    y = v - 0.5
    j = int(math.floor(y))
    f = y - j
    j0 = min(max(j, 0), nh - 1)
    j1 = min(max(j + 1, 0), nh - 1)
    return wander[bd, j0] * (1.0 - f) + wander[bd, j1] * f


@njit(cache=True, nogil=True, error_model="numpy")
def _low(low, u, v):
    """Bilinear lookup of the blurred specimen sampled every LOW px (sample (j, i) at (i LOW, j LOW))."""
    x = min(max(float(u) / LOW, 0.0), low.shape[1] - 1.001)
    y = min(max(float(v) / LOW, 0.0), low.shape[0] - 1.001)
    i = int(x)
    j = int(y)
    fx = x - i
    fy = y - j
    gx = 1.0 - fx
    gy = 1.0 - fy
    return (bilerp(low[j, i, 0], low[j, i + 1, 0], low[j + 1, i, 0], low[j + 1, i + 1, 0], fx, gx, fy, gy),
            bilerp(low[j, i, 1], low[j, i + 1, 1], low[j + 1, i, 1], low[j + 1, i + 1, 1], fx, gx, fy, gy),
            bilerp(low[j, i, 2], low[j, i + 1, 2], low[j + 1, i, 2], low[j + 1, i + 1, 2], fx, gx, fy, gy))


@njit(cache=True, nogil=True, error_model="numpy")
def _render(spec4, syn, pf, width, height, uc_out, out, i0):
    """The enlarged specimen as the bake sees it, pixel centres (i + 1/2, j + 1/2), row 0 bottom:
    column i left of the centre line uc_out reads the left half (eq. 1 u1), right of it the right one."""
    hh = syn[7][6]
    uc = np.float32(syn[7][7])
    dummy = np.zeros(1, np.float32)
    for j in range(height):
        v = np.float32(hh * 0.5 + (j + 0.5) - 0.5 * height)
        for i in range(out.shape[1]):
            x = (i0 + i + 0.5) - uc_out
            r = np.float32(abs(x))
            wt = np.float32(1.0) if x < 0 else np.float32(0.0)
            cr, cg, cb, _l, _dr, _dt, _dz = synth_gather(spec4, 1, uc - r, uc + r, v, wt, syn, False, False, pf,
                                                        dummy[0], dummy[0], dummy[0], dummy[0],
                                                        spec4.reshape((spec4.shape[0] * spec4.shape[1], 4)))
            out[j, i, 0] = cr
            out[j, i, 1] = cg
            out[j, i, 2] = cb




@njit(cache=True, nogil=True, error_model="numpy")
def gather_points(spec4, mode, u1, u2, v, wt, syn, pf, half, out):
    """synth_gather at every (u1[i], u2[i], v[i], wt[i]) into out[i] (float32 rgb): point samples
    for half <= 0 (`pf` = prefilter.no_prefilter().args()), else through the prefilter `pf` with an
    axis-aligned footprint of `half` px half width. Any surface cut from the enlarged log, e.g. a
    flat-sawn board (synthmap.lookup, synthmap.board; tests)."""
    base = spec4.reshape((spec4.shape[0] * spec4.shape[1], 4))
    h = np.float32(half)
    z = np.float32(0.0)
    for i in range(u1.shape[0]):
        r, g, b, _l, _dr, _dt, _dz = synth_gather(spec4, mode, u1[i], u2[i], v[i], wt[i], syn, half > 0.0, False, pf,
                                                  h, z, z, h, base)
        out[i, 0] = r
        out[i, 1] = g
        out[i, 2] = b
