"""How an atlas covers the square and stretches the surface: the UV triangles' areas, and the texel
stretch (3D area / UV area, normalised) the summary reports."""

from __future__ import annotations

import numpy as np


def uv_areas(q: np.ndarray) -> np.ndarray:
    """Area of each UV triangle, (F,) from its corners' UVs (F, 3, 2)."""
    e1 = q[:, 1] - q[:, 0]
    e2 = q[:, 2] - q[:, 0]
    return np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]))


def uv_stats(points: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> dict:
    """UV area (fraction of [0,1]^2 covered), and texel stretch: per triangle (3D area / UV area)
    normalised by the atlas's (sum 3D / sum UV), its mean and 95th percentile weighted by 3D area."""
    p = points[faces]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    a3 = 0.5 * np.sqrt((d1[:, 1] * d2[:, 2] - d1[:, 2] * d2[:, 1]) ** 2 + (d1[:, 2] * d2[:, 0] - d1[:, 0] * d2[:, 2]) ** 2
                       + (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) ** 2)
    auv = uv_areas(uv[faces])
    ok = (auv > 0) & (a3 > 0)
    if not ok.any():
        return {"uv_area": 0.0, "stretch_mean": float("nan"), "stretch_p95": float("nan")}
    s = (a3[ok] / auv[ok]) / (a3[ok].sum() / auv[ok].sum())
    w = a3[ok] / a3[ok].sum()
    o = np.argsort(s, kind="stable")
    cw = np.cumsum(w[o])
    p95 = float(s[o][min(int(np.searchsorted(cw, 0.95)), len(o) - 1)])
    return {"uv_area": float(auv.sum()), "stretch_mean": float((s * w).sum()), "stretch_p95": p95}
