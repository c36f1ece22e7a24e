"""Filling the empty atlas: push-pull (OpenImageIO) so coarse mip levels do not bleed background.

Gutter texels next to charts are evaluated exactly by the baker; everything further away is
filled here, in linear light, from the chart and gutter colours.
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio

from .colour import linear_to_srgb8, srgb_to_linear


def fill_empty(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Return `rgb` (uint8 sRGB) with texels where `mask == 0` filled by push-pull; others untouched."""
    empty = mask == 0
    if not empty.any() or empty.all():
        return rgb
    lin = srgb_to_linear(rgb.astype(np.float32) / np.float32(255.0))
    rgba = np.zeros(rgb.shape[:2] + (4,), np.float32)
    filled = ~empty
    rgba[filled, :3] = lin[filled]
    rgba[filled, 3] = 1.0
    spec = oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 4, oiio.FLOAT)
    spec.alpha_channel = 3
    src = oiio.ImageBuf(spec)
    src.set_pixels(oiio.ROI(), rgba)
    del rgba
    dst = oiio.ImageBufAlgo.fillholes_pushpull(src)
    out = np.asarray(dst.get_pixels(oiio.FLOAT), np.float32).reshape(rgb.shape[0], rgb.shape[1], 4)
    result = rgb.copy()
    result[empty] = linear_to_srgb8(out[empty, :3])
    return result
