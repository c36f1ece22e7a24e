"""The preview's visibility and resolve kernels: a z-buffer over 1/w that leaves the nearest triangle
per pixel (no back-face culling: open meshes show their inside), and the supersampled frame averaged
in linear light and encoded to 8-bit sRGB."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bake.colour import encode_srgb8

_BAND = 8  # rows per parallel raster band


@njit(cache=True, parallel=True)
def rasterize(sx, sy, iw, faces, depth, tri_id):
    """Z-buffer (on 1/w, larger is nearer) all triangles into depth (H, W); write the nearest
    triangle per pixel into tri_id (H, W).

    The frame is split into horizontal bands processed in parallel; each band clips every
    triangle's bounding box to its rows, so no two threads write the same pixel. Pixel
    centres on an edge belong to both triangles (no cracks; the depth test picks one).
    """
    height, width = depth.shape
    nbands = (height + _BAND - 1) // _BAND
    nf = faces.shape[0]
    eps = -1e-9
    for bi in prange(nbands):
        y_lo = bi * _BAND
        y_hi = min(height, y_lo + _BAND) - 1
        for t in range(nf):
            a = faces[t, 0]
            b = faces[t, 1]
            c = faces[t, 2]
            ya, yb, yc = sy[a], sy[b], sy[c]
            ymin = min(ya, min(yb, yc))
            ymax = max(ya, max(yb, yc))
            ry0 = max(y_lo, int(math.ceil(ymin - 0.5)))
            ry1 = min(y_hi, int(math.floor(ymax - 0.5)))
            if ry0 > ry1:
                continue
            if iw[a] <= 0.0 or iw[b] <= 0.0 or iw[c] <= 0.0:
                continue  # behind the camera (cannot happen with the framing camera)
            xa, xb, xc = sx[a], sx[b], sx[c]
            xmin = min(xa, min(xb, xc))
            xmax = max(xa, max(xb, xc))
            rx0 = max(0, int(math.ceil(xmin - 0.5)))
            rx1 = min(width - 1, int(math.floor(xmax - 0.5)))
            if rx0 > rx1:
                continue
            area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
            if abs(area) < 1e-14:
                continue
            inv = 1.0 / area
            # barycentrics are affine in (px, py): l = l_x * px + l_y * py + l_c
            l0x = (yb - yc) * inv
            l0y = (xc - xb) * inv
            l0c = (xb * yc - xc * yb) * inv
            l1x = (yc - ya) * inv
            l1y = (xa - xc) * inv
            l1c = (xc * ya - xa * yc) * inv
            wa, wb, wc = iw[a], iw[b], iw[c]
            for y in range(ry0, ry1 + 1):
                py = y + 0.5
                r0 = l0y * py + l0c
                r1 = l1y * py + l1c
                for x in range(rx0, rx1 + 1):
                    px = x + 0.5
                    w0 = l0x * px + r0
                    w1 = l1x * px + r1
                    w2 = 1.0 - w0 - w1
                    if w0 < eps or w1 < eps or w2 < eps:
                        continue
                    z = w0 * wa + w1 * wb + w2 * wc
                    if z > depth[y, x]:
                        depth[y, x] = z
                        tri_id[y, x] = t


@njit(cache=True, parallel=True)
def resolve_srgb(lin, ss, out):
    """Average ss x ss linear samples per pixel of lin into out (H, W, 3) as 8-bit sRGB."""
    height, width = out.shape[0], out.shape[1]
    norm = 1.0 / (ss * ss)
    for y in prange(height):
        for x in range(width):
            for ch in range(3):
                acc = 0.0
                for j in range(ss):
                    for i in range(ss):
                        acc += lin[y * ss + j, x * ss + i, ch]
                out[y, x, ch] = encode_srgb8(acc * norm)
