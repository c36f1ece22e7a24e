"""The specimen's scale on the object: s (specimen px per mesh unit) from a width, physical units or
an auto-fit of the bounding cylinder, and eq. 7's enlargement C when the object outgrows the specimen."""

from __future__ import annotations

import numpy as np

from bake.errors import WoodbakeError
from bake.mesh.load import GLTF_SUFFIXES
from bake.specimen.library import Specimen
from bake.wood.placement import bounding_cylinder

UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}   # metres per unit of --units


def mesh_units_m(units: str, source_suffix: str) -> float | None:
    """Metres per mesh unit when known: glTF is metres by specification; OBJ/PLY/STL/OFF carry none."""
    if units == "auto":
        return 1.0 if source_suffix in GLTF_SUFFIXES else None
    return UNITS_M.get(units)


def choose_scale(points_unscaled: np.ndarray, spec: Specimen, specimen_width: float | None = None,
                 unit_m: float | None = None, reach: float = 1.0) -> tuple[float, str, float, float]:
    """Specimen px per mesh unit s, its source, and the object's bounding cylinder (radius, half-height).

    Order: --specimen-width; the specimen's physical width when the mesh units are known; else
    auto-fit (the largest s at which the bounding cylinder about z fits the specimen cylinder).
    """
    radius, half_h = bounding_cylinder(points_unscaled)
    if specimen_width is not None:
        return spec.width / specimen_width, "specimen-width", radius, half_h
    if spec.width_m and unit_m:
        return spec.width / (spec.width_m / unit_m), "physical", radius, half_h
    s = fit_scale(spec, radius, half_h, reach)
    if s is None:
        raise WoodbakeError("the mesh has zero extent: nothing to bake: export it with faces of non-zero area")
    return s, "auto-fit", radius, half_h


def fit_scale(spec: Specimen, radius: float, half_h: float, reach: float = 1.0) -> float | None:
    """Auto-fit: the largest s at which the bounding cylinder (radius x reach, half-height) fits the
    specimen cylinder (usable radius, half the height); None for a body of zero extent."""
    limits = [x for x in ((spec.usable_radius / (radius * reach)) if radius > 0 else None,
                          (spec.height / 2.0 / half_h) if half_h > 0 else None) if x]
    return min(limits) if limits else None


def ring_reach(mode: str, perturb, spec: Specimen) -> float:
    """How far out the lookups reach, as a factor of r: eq. 5 reads tex at r (1 + eta), so with the
    perturbation on, a point on the bounding cylinder reads up to 1 + max eta times its radius
    (1 + sum |A_i| for eq. 4's terms; the measured table's maximum for discs). Fitting r times this
    keeps every lookup inside the specimen instead of smearing its border column over the surface."""
    if mode != "perturbed":
        return 1.0
    if spec.shape is not None and len(spec.shape):
        return 1.0 + max(0.0, float(np.max(spec.shape)))
    return 1.0 + float(sum(abs(a) for a, _ in perturb))


def enlargement(spec: Specimen, s: float, radius: float, half_h: float) -> float:
    """Eq. 7: C = max(d / w_s, h_b / h_s) for the bounding cylinder at scale s; 1 when it fits.

    The usable width is 2 min(u_c, w_s - u_c), which is w_s when the centre line is centred
    as the paper assumes.
    """
    d = 2.0 * radius * s
    h_b = 2.0 * half_h * s
    c = max(d / (2.0 * spec.usable_radius), h_b / spec.height)
    return c if c > 1.0 + 1e-9 else 1.0
