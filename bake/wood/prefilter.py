"""Area sampling (the paper's section 4.2): footprint-aware prefiltered specimen lookups.

Each of a texel's N x N sub-samples stands for its cell; `bake.wood.footprint` carries the cell through
the mapping (eq. 1-6) to a parallelogram in specimen pixels at each half-lookup (u1, v), (u2, v).
`gather_filtered` then returns the solid-texture colour with each half-lookup replaced by the average
of the specimen over its footprint, found from (tables: `bake.wood.pyramid`, lookups: `bake.wood.taps`)

- ``trilinear``: a mip pyramid of the linear specimen and trilinear selection by the footprint's
  major width;
- ``aniso``: the same pyramid, up to `MAX_ANISO` trilinear taps spread along the major axis, each
  selected by the width left per tap (the minor width or major / taps);
- ``sat``: a summed-area table (float64), the exact average over the footprint's bounding
  rectangle, widened to at least 1 px (a 1 px box over the pixel image *is* the contract's
  bilinear lookup, so small footprints reproduce the contract);
- ``box`` (the default): a box with the footprint parallelogram's second moments (half widths
  sqrt(a^2 + b^2) per axis), integrated straight from the pixels while it spans <= BOX_SPAN px
  (the same sum the SAT gives, without building a table), else on a 2 x 2 box pyramid level,
  built only as deep as `footprint_bound` says the bake needs. Because these boxes integrate a
  cell whole, grids of up to 4 x 4 sub-samples whose cells span >= 1 px are merged 2 x 2
  (`sub_grid`): the same area at a quarter of the lookups.

``none`` is the contract's point sample, bit for bit (the baker does not call this module then).
The baker uses `footprint.footprint_row` after its pass 1 (`wood.model.wood_coords`) and `gather_filtered`
in place of `wood.model.wood_gather_one`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from bake.wood.footprint import MAX_HALF_PX
from bake.wood.model import MODE_REVOLVE
from bake.wood.pyramid import (DOWNSAMPLE, SAT_MARGIN, build_box_levels, build_pyramid, build_sat,
                               box_levels_needed)
from bake.wood.taps import tap_aniso, tap_box, tap_sat, tap_trilinear

FILTERS = ("none", "trilinear", "aniso", "sat", "box")
DEFAULT_FILTER = "box"       # best PSNR at 1-64 samples of the measured filters, and the cheapest (benchmarks/aliasing.py)
FILTER_NONE, FILTER_TRILINEAR, FILTER_ANISO, FILTER_SAT, FILTER_BOX = 0, 1, 2, 3, 4
MAX_ANISO = 8          # taps along the major axis (filter aniso)
LOD_BIAS = 0.0         # added to log2(width) when picking mip levels (measured: see benchmarks/aliasing.py)
SAT_MAX_PIXELS = 40 * 1024 * 1024   # larger specimens (eq. 7 enlargements) use aniso instead: 32 bytes/px


class PrefilterArgs(NamedTuple):
    """A prefilter as the compiled lookups read it (`Prefilter.args`)."""

    fid: int                 # FILTERS index (0 = point samples)
    pyr: np.ndarray          # packed pyramid / box levels (rows of rgb)
    levels: np.ndarray       # the level table (bake.wood.pyramid)
    scales: np.ndarray       # per level (x, y) scale from level-0 px
    sat: np.ndarray          # summed-area table (filter sat)
    base: np.ndarray         # the prepared specimen as (P, 4) rows: filter box's level 0
    lod_bias: float
    max_taps: int            # anisotropic taps at most
    sat_margin: int
    gain: float              # footprint_gain G (0: unknown): bounds of the footprints
    bend: float              # footprint_gain K


@dataclass
class Prefilter:
    """Everything the kernel needs for one filter: id, packed pyramid, level table, SAT, settings."""

    name: str
    fid: int
    pyr: np.ndarray
    levels: np.ndarray
    scales: np.ndarray
    sat: np.ndarray
    lod_bias: float = LOD_BIAS
    max_taps: int = MAX_ANISO
    gain: float = 0.0        # footprint_gain G, K (0: unknown)
    bend: float = 0.0

    def args(self, spec4: np.ndarray) -> PrefilterArgs:
        """The record the kernels take, with the prepared specimen `spec4` (wood.model.prepare_specimen)."""
        return PrefilterArgs(self.fid, self.pyr, self.levels, self.scales, self.sat,
                             spec4.reshape((spec4.shape[0] * spec4.shape[1], 4)), float(self.lod_bias),
                             int(self.max_taps), SAT_MARGIN, float(self.gain), float(self.bend))


def prepare(name: str, spec: np.ndarray, lod_bias: float = LOD_BIAS, max_aniso: int = MAX_ANISO,
            downsample: str = DOWNSAMPLE, max_half: float = MAX_HALF_PX,
            gain: tuple[float, float] = (0.0, 0.0)) -> Prefilter:
    """Build the tables filter `name` needs from the linear specimen (dummies for the others).
    `max_half` bounds the footprints' half widths in px (`footprint_bound`): filter box builds
    only the coarse levels such boxes need, so a bake of small footprints builds no table at all.
    `gain` (`footprint_gain`, 0 = unknown) lets the baker skip the footprint pass for rows whose
    cells are all certain to stay under the 1 px box that equals the plain tap (sat, box)."""
    if name not in FILTERS:
        raise ValueError(f"unknown filter {name!r}: use one of {', '.join(FILTERS)}")
    h, w = spec.shape[:2]
    if name == "sat" and (h + 2 * SAT_MARGIN + 1) * (w + 2 * SAT_MARGIN + 1) > SAT_MAX_PIXELS:
        name = "aniso"      # a float64 table of 32 bytes/px would not fit comfortably; the pyramid takes 16
    fid = FILTERS.index(name)
    pyr = np.zeros((1, 3), np.float32)
    levels = np.zeros((1, 3), np.int64)
    levels[0] = (0, 1, 1)
    scales = np.ones((1, 2), np.float64)
    sat = np.zeros((2, 2, 4), np.float64)
    if fid in (FILTER_TRILINEAR, FILTER_ANISO):
        pyr, levels, scales = build_pyramid(spec, downsample)
    elif fid == FILTER_SAT:
        sat = build_sat(spec)
    elif fid == FILTER_BOX:
        pyr, levels = build_box_levels(spec, box_levels_needed(max_half))
    g, k = gain if fid in (FILTER_SAT, FILTER_BOX) else (0.0, 0.0)
    return Prefilter(name, fid, pyr, levels, scales, sat, float(lod_bias), int(max_aniso), float(g), float(k))


def no_prefilter() -> Prefilter:
    return prepare("none", np.zeros((1, 1, 3), np.float32))


@njit(cache=True)
def _filtered_tap(pf, u, v, au, av, bu, bv):
    """Filter pf.fid's average of the specimen over the parallelogram (u, v) + s a + t b, |s|, |t| <= 1."""
    fid = pf.fid
    if fid == FILTER_TRILINEAR:
        la = au * au + av * av
        lb = bu * bu + bv * bv
        return tap_trilinear(pf, u, v, 2.0 * math.sqrt(max(la, lb)))
    if fid == FILTER_ANISO:
        return tap_aniso(pf, u, v, au, av, bu, bv)
    if fid == FILTER_BOX:
        # a box of the parallelogram's second moments: half widths sqrt(a^2 + b^2) per axis (its
        # bounding box, as sat takes, has up to twice the variance; README, Area sampling compares them)
        return tap_box(pf.base, pf.pyr, pf.levels, u, v, math.sqrt(au * au + bu * bu), math.sqrt(av * av + bv * bv))
    return tap_sat(pf.sat, pf.sat_margin, u, v, abs(au) + abs(bu), abs(av) + abs(bv))


@njit(cache=True)
def gather_filtered(pf, mode, at, fp):
    """Pass 2 for prefiltered bakes: eq. 3 of the two footprint-averaged half-lookups (float32 rgb) of
    the wood.model.Lookup `at` with the footprint.Footprint `fp` of (u2, v); that of (u1, v) is it
    mirrored in u."""
    r1, g1, b1 = _filtered_tap(pf, at.u1, at.v, -fp.dux, fp.dvx, -fp.duy, fp.dvy)
    if mode == MODE_REVOLVE:
        return np.float32(r1), np.float32(g1), np.float32(b1)
    r2, g2, b2 = _filtered_tap(pf, at.u2, at.v, fp.dux, fp.dvx, fp.duy, fp.dvy)
    q = np.float32(1.0) - at.wt
    return np.float32(r1 * at.wt + r2 * q), np.float32(g1 * at.wt + g2 * q), np.float32(b1 * at.wt + b2 * q)
