"""Sawing: where each board of an asset was cut from the log (eq. 6 per board), as a sawmill cuts it.

A board's trunk axis runs along its length; its cross-section (width x thickness) sits in the log's
cross-section at a distance from the pith, turned by its sawing: flat-sawn (the wide face tangent to
the rings: cathedral figure on the face), quarter-sawn (the wide face radial: straight stripes) or
rift-sawn (45 degrees between). Its spin about the pith, its height in the log and a small tilt
(grain run-out) are drawn per board from the asset's seed, so no two boards are the same wood and
the same asset cuts the same way every time.

All lengths here are in mesh units; the log's radius and length are the specimen's (times eq. 7's
C) divided by the scale s. Pure functions: the pipeline's place stage calls `cut_boards`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

SAWINGS = ("mixed", "flat", "quarter", "rift")
SAW_ANGLE = {"flat": 0.0, "rift": 45.0, "quarter": 90.0}   # the wide face's turn from the tangent, degrees
MIXED = (("flat", 0.55), ("quarter", 0.25), ("rift", 0.20))  # a lumber yard's delivery: mostly flat-sawn
FALLBACK = {"quarter": "rift", "rift": "flat", "flat": None}  # mixed: a board too wide for its sawing
PITH_CLEAR = 0.06      # a board's cross-section keeps this share of the log's radius clear of the pith
LOG_FILL = 0.97        # ... and stays inside this share of the log's radius (the lookups' reach included)
MAX_BOARD_TILT = 2.0   # drawn grain run-out of a board, degrees
OFFSET_RANGE = 0.5     # boards are drawn from the inner part of the room between the pith and the bark


def unit(seed: int, key: str, board: int, i: int) -> float:
    """A uniform number in [0, 1) from sha256(seed, key, board, i): stable across runs and machines."""
    digest = hashlib.sha256(f"woodbake-board\0{seed}\0{key}\0{board}\0{i}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0 ** 64


def _corners(size: np.ndarray, angle_deg: float) -> np.ndarray:
    """(4, 2) corners of the board's cross-section (width along x, thickness along y) turned by the
    sawing angle, about its centre: (x, y) in the log's cross-section, y the radial direction."""
    w, t = float(size[1]) / 2.0, float(size[2]) / 2.0
    a = math.radians(angle_deg)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return np.array([[sx * w, sy * t] for sx in (-1, 1) for sy in (-1, 1)]) @ rot.T


def radial_range(size: np.ndarray, angle_deg: float, radius: float) -> tuple[float, float]:
    """(nearest, farthest) distance of the board's centre from the pith, along the radial direction,
    at which its cross-section clears the pith by PITH_CLEAR x radius and lies inside LOG_FILL x radius
    of a log of `radius`; nearest > farthest when it does not fit."""
    c = _corners(size, angle_deg)
    near = float(-c[:, 1].min()) + PITH_CLEAR * radius
    lim = LOG_FILL * radius
    if np.any(np.abs(c[:, 0]) >= lim):
        return near, -math.inf
    far = float(np.min(np.sqrt(lim * lim - c[:, 0] ** 2) - c[:, 1]))
    return near, far


def needed_radius(size: np.ndarray, angle_deg: float) -> float:
    """The smallest log radius in which the board fits at this sawing (`radial_range` not empty)."""
    if not float(np.max(size)) > 0:
        return 0.0

    def fits(r: float) -> bool:
        near, far = radial_range(size, angle_deg, r)
        return near <= far

    hi = float(np.max(size))
    while not fits(hi):
        hi *= 2.0
    lo = 0.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


@dataclass(frozen=True)
class BoardCut:
    """Where one board sits in the log: its sawing, distance from the pith (`offset`), turn about the
    pith (`spin`, degrees), height along the log (`rise`), grain run-out (`tilt`, degrees), and
    whether it had to be enlarged into (it fits no log of the specimen's size: eq. 7)."""

    sawing: str
    offset: float
    spin: float
    rise: float
    tilt: float

    def affine(self, centre: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, b): the log-space point (mesh units, z the trunk axis) of a mesh point p is A p + b, for a
        board of box `centre` and `axes` (rows: length, width, thickness)."""
        # board frame (l, w, t) -> log frame before the sawing turn: x = w, y = t, z = l
        frame = np.array([axes[1], axes[2], axes[0]])
        ct, st = math.cos(math.radians(self.tilt)), math.sin(math.radians(self.tilt))
        tilt = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])        # run-out: about the width
        a = math.radians(SAW_ANGLE[self.sawing])
        turn = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
        p = math.radians(self.spin)
        spin = np.array([[math.cos(p), -math.sin(p), 0.0], [math.sin(p), math.cos(p), 0.0], [0.0, 0.0, 1.0]])
        rot = spin @ turn @ tilt @ frame                                            # eq. 6: the rotation
        shift = spin @ np.array([0.0, self.offset, self.rise])                      # eq. 6: the translation
        return rot, shift - rot @ np.asarray(centre, np.float64)


def choose_sawing(sawing: str, u: float) -> str:
    """The sawing of one board: the option's, or for "mixed" one drawn from MIXED by `u` in [0, 1)."""
    if sawing != "mixed":
        return sawing
    acc = 0.0
    for name, share in MIXED:
        acc += share
        if u < acc:
            return name
    return MIXED[-1][0]


def cut_board(size: np.ndarray, sawing: str, radius: float, half_length: float, seed: int, key: str,
              index: int) -> BoardCut:
    """The cut of board `index` of the asset `key`: its sawing (a mixed draw falls back to a sawing
    the log is wide enough for), then offset, spin, rise and tilt drawn from (seed, key, index) within
    a log of `radius` and half-length `half_length` (mesh units)."""
    name = choose_sawing(sawing, unit(seed, key, index, 0))
    near, far = radial_range(size, SAW_ANGLE[name], radius)
    while sawing == "mixed" and near > far and FALLBACK[name] is not None:
        name = FALLBACK[name]
        near, far = radial_range(size, SAW_ANGLE[name], radius)
    offset = near + unit(seed, key, index, 1) * OFFSET_RANGE * max(far - near, 0.0)
    spin = 360.0 * unit(seed, key, index, 2)
    room = max(half_length - float(size[0]) / 2.0, 0.0)
    rise = (2.0 * unit(seed, key, index, 3) - 1.0) * room
    tilt = (2.0 * unit(seed, key, index, 4) - 1.0) * MAX_BOARD_TILT
    return BoardCut(name, float(offset), float(spin), float(rise), float(tilt))
