"""Where the object sits in the log: eq. 6 (rotate, then translate), the trunk-axis choice, the
pixel scale, and the seeded per-asset placements of `--random-placement`."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

# Axis permutations that make the chosen trunk axis texture z:
# axis z -> (x, y, z), axis x -> (y, z, x), axis y -> (z, x, y).
AXIS_PERMUTATION = {"z": (0, 1, 2), "x": (1, 2, 0), "y": (2, 0, 1)}


def rotation(tilt_deg: float, spin_deg: float) -> np.ndarray:
    """Rz(spin) @ Rx(tilt), degrees: the rotation of eq. 6."""
    t, s = math.radians(tilt_deg), math.radians(spin_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    rz = np.array([[math.cos(s), -math.sin(s), 0], [math.sin(s), math.cos(s), 0], [0, 0, 1]])
    return rz @ rx


@dataclass(frozen=True)
class Placement:
    """Where the object sits in the log: eq. 6 plus the axis choice and the pixel scale.

    `centre` is the mesh's bounding-box centre (mesh units); `offset` (dx, dy) is in mesh
    units; `tilt` and `spin` in degrees; `scale` is specimen pixels per mesh unit (s).
    """

    centre: tuple[float, float, float]
    axis: str = "z"
    offset: tuple[float, float] = (0.0, 0.0)
    tilt: float = 0.0
    spin: float = 0.0
    scale: float = 1.0

    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) with texture-space point X = A @ p + b, in specimen pixels (float64)."""
        perm = np.zeros((3, 3))
        for row, col in enumerate(AXIS_PERMUTATION[self.axis]):
            perm[row, col] = 1.0
        rot = rotation(self.tilt, self.spin)
        a = self.scale * rot @ perm
        b = self.scale * (np.array([self.offset[0], self.offset[1], 0.0]) - rot @ perm @ np.asarray(self.centre))
        return a, b

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Texture-space positions (specimen px) of mesh points (N, 3)."""
        a, b = self.affine()
        return np.asarray(points, dtype=np.float64) @ a.T + b

    def scaled(self, scale: float) -> "Placement":
        """The same placement at s = `scale` specimen px per mesh unit (measure at s = 1, then scale)."""
        return Placement(self.centre, self.axis, self.offset, self.tilt, self.spin, scale)


def bounding_cylinder(points: np.ndarray) -> tuple[float, float]:
    """(radius, half-height) of the cylinder about texture z that holds `points` (eq. 7's d / 2, h_b / 2)."""
    if not len(points):
        return 0.0, 0.0
    return float(np.hypot(points[:, 0], points[:, 1]).max()), float(np.abs(points[:, 2]).max())


def auto_axis(bounds: np.ndarray) -> str:
    """The trunk axis for `--axis auto`: the longest bounding-box extent (grain runs along a part)."""
    return "xyz"[int(np.argmax(bounds[1] - bounds[0]))]


# ---------------------------------------------------------------- seeded per-asset placement

def _unit(seed: int, key: str, i: int) -> float:
    """A uniform number in [0, 1) from sha256(seed, key, i): stable across runs, processes, machines."""
    digest = hashlib.sha256(f"woodbake-placement\0{seed}\0{key}\0{i}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0 ** 64


def draw_placement(seed: int, key: str, vertices, centre, axis: str, *, offset=(0.0, 0.0), tilt: float = 0.0,
                   spin: float = 0.0, max_offset: float = 0.25, max_tilt: float = 10.0) -> dict:
    """The per-asset placement of `--random-placement`, added to the given offset/tilt/spin.

    tilt is uniform in [-max_tilt, max_tilt] degrees, spin uniform in [-180, 180) degrees, and
    the offset uniform over the disc of radius `max_offset` x R, where R is the object's bounding
    radius about the trunk axis after that tilt and spin (so the bound means the same on a
    teacup and a table). Every number comes from sha256 of (seed, key, i), never Python's hash().
    """
    tilt_d = (2.0 * _unit(seed, key, 0) - 1.0) * max_tilt
    spin_d = 360.0 * _unit(seed, key, 1) - 180.0
    tilt_t = float(tilt + tilt_d)
    spin_t = float(spin + spin_d)
    radius, _ = bounding_cylinder(Placement(tuple(centre), axis, (0.0, 0.0), tilt_t, spin_t).apply(vertices))
    rho = max_offset * radius * math.sqrt(_unit(seed, key, 2))
    phi = 2.0 * math.pi * _unit(seed, key, 3)
    dx, dy = rho * math.cos(phi), rho * math.sin(phi)
    return {"seed": seed, "key": key, "max_offset": max_offset, "max_tilt": max_tilt,
            "bounding_radius": radius, "drawn": {"offset": [dx, dy], "tilt": tilt_d, "spin": spin_d},
            "offset": [float(offset[0] + dx), float(offset[1] + dy)], "tilt": tilt_t, "spin": spin_t}
