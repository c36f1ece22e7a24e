"""An independent statement of the mapping contract (README, "The mapping contract"), for tests.

Written from the contract's text, not from bake.wood.model, so that the two can disagree.
"""

from __future__ import annotations

import numpy as np

PERM = {"z": [0, 1, 2], "x": [1, 2, 0], "y": [2, 0, 1]}


def to_texture_space(p, bounds, axis, s, offset=(0.0, 0.0), tilt=0.0, spin=0.0):
    """Mesh points -> texture-space points (specimen px)."""
    c = (bounds[0] + bounds[1]) / 2.0
    q = (np.asarray(p, float) - c)[:, PERM[axis]]
    t, w = np.radians(tilt), np.radians(spin)
    rx = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    rz = np.array([[np.cos(w), -np.sin(w), 0], [np.sin(w), np.cos(w), 0], [0, 0, 1]])
    q = q @ (rz @ rx).T + np.array([offset[0], offset[1], 0.0])
    return s * q


SAW_DEG = {"flat": 0.0, "rift": 45.0, "quarter": 90.0}


def board_texture_space(p, cut, s):
    """Mesh points of one board -> texture-space points (specimen px), from its entry of the summary's
    cut list (docs/contract.md, Boards): the board frame (length l, width w, thickness t) as x = w,
    y = t, z = l; tilted about x (run-out), turned about z by the sawing (flat 0, rift 45, quarter 90
    degrees), moved `offset` from the pith along y and `rise` along z, spun about z; scaled by s."""
    axes = np.asarray(cut["axes"], float)
    q = (np.asarray(p, float) - np.asarray(cut["centre"], float)) @ axes.T        # (l, w, t)
    q = q[:, [1, 2, 0]]                                                              # (w, t, l)
    t, b, w = (np.radians(a) for a in (cut["tilt"], SAW_DEG[cut["sawing"]], cut["spin"]))
    rx = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    rb = np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    rz = np.array([[np.cos(w), -np.sin(w), 0], [np.sin(w), np.cos(w), 0], [0, 0, 1]])
    q = (q @ (rb @ rx).T + np.array([0.0, cut["offset"], cut["rise"]])) @ rz.T
    return s * q


def in_board(p, cut, tol=1e-6):
    """Which of the points `p` lie in the board's box (its centre, axes and size in the cut list)."""
    local = np.abs((np.asarray(p, float) - np.asarray(cut["centre"], float)) @ np.asarray(cut["axes"], float).T)
    return np.all(local <= np.asarray(cut["size"], float) / 2 + tol, axis=1)


def tex(img_bottom_up, u, v):
    """Bilinear lookup, pixel (i, j) centred at (i+.5, j+.5), j from the bottom, clamped."""
    h, w = img_bottom_up.shape[:2]
    x = np.asarray(u, float) - 0.5
    y = np.asarray(v, float) - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    ci = lambda a: np.clip(a, 0, w - 1).astype(int)  # noqa: E731
    cj = lambda a: np.clip(a, 0, h - 1).astype(int)  # noqa: E731
    i0, i1, j0, j1 = ci(x0), ci(x0 + 1), cj(y0), cj(y0 + 1)
    return ((img_bottom_up[j0, i0] * (1 - fx) + img_bottom_up[j0, i1] * fx) * (1 - fy)
            + (img_bottom_up[j1, i0] * (1 - fx) + img_bottom_up[j1, i1] * fx) * fy)


def solid(points, img_bottom_up, mode, perturb=(), centre_u=None):
    """The solid texture T at texture-space points; img is linear, row 0 = bottom."""
    h, w = img_bottom_up.shape[:2]
    uc = w / 2.0 if centre_u is None else centre_u
    x, y, z = (np.asarray(points, float)[:, i] for i in range(3))
    r = np.sqrt(x * x + y * y)
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = np.where(r > 0, np.arccos(np.clip(x / np.where(r > 0, r, 1), -1, 1)), 0.0)
    eta = sum(a * np.sin(al * theta) for a, al in perturb) if mode == "perturbed" else 0.0
    rr = r * (1 + eta)
    v = h / 2.0 + z
    t1 = tex(img_bottom_up, uc - rr, v)
    if mode == "revolve":
        return t1
    t2 = tex(img_bottom_up, uc + rr, v)
    return t1 * (theta / np.pi)[:, None] + t2 * ((np.pi - theta) / np.pi)[:, None]


def srgb_decode(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(c):
    c = np.clip(np.asarray(c, float), 0, 1)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)
