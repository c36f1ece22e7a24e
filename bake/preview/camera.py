"""The preview's camera: named views, a perspective camera framing the object's bounding sphere,
and the projection of the scene's vertices to the screen.

+Y is up; azimuth 0 looks at the +Z (glTF "front") side and positive azimuth moves the camera
towards +X. The camera stands at the distance that makes the bounding sphere fill `FRAME_FILL` of
the smaller half-frame.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bake.errors import UsageError

#: Named views: (azimuth_deg, elevation_deg). "3/4" is the default preview view.
VIEWS: dict[str, tuple[float, float]] = {
    "3/4": (40.0, 28.0),
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "right": (90.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
}
FOV_Y_DEG = 30.0
#: Radius of the bounding sphere's silhouette as a fraction of the smaller half-frame.
FRAME_FILL = 0.9


class Camera(NamedTuple):
    """A view: rows [right, up, back] of the world-to-view rotation, the eye and the focal lengths."""

    rot: np.ndarray     # (3, 3)
    eye: np.ndarray     # (3,)
    fx: float
    fy: float


def resolve_view(view, azimuth_deg, elevation_deg) -> tuple[float, float]:
    """(azimuth, elevation) in degrees of a named view, either angle overridden; elevation clamped."""
    if view not in VIEWS:
        raise UsageError(f"unknown view {view!r}: use one of {', '.join(VIEWS)}")
    az, el = VIEWS[view]
    if azimuth_deg is not None:
        az = float(azimuth_deg)
    if elevation_deg is not None:
        el = float(elevation_deg)
    el = max(-90.0, min(90.0, el))
    return az, el


def bounding_sphere(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of the bounding box and the radius of the sphere about it holding every vertex."""
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0
    radius = float(np.sqrt(((vertices - centre) ** 2).sum(axis=1).max()))
    return centre, max(radius, 1e-9)


def framing_camera(centre, radius, azimuth_deg, elevation_deg, width, height) -> Camera:
    """The camera at (azimuth, elevation) that frames the sphere (centre, radius) in width x height."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    back = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    # d(back)/d(elevation): perpendicular to `back`, never degenerate (also for top/bottom)
    up = np.array([-math.sin(el) * math.sin(az), math.cos(el), -math.sin(el) * math.cos(az)])
    right = np.cross(up, back)
    rot = np.stack([right, up, back])
    tan_y = math.tan(math.radians(FOV_Y_DEG) / 2.0)
    aspect = width / height
    tan_min = tan_y * min(1.0, aspect)
    alpha = math.atan(FRAME_FILL * tan_min)  # angular radius of the sphere's silhouette
    dist = radius / math.sin(alpha)
    eye = np.asarray(centre, dtype=np.float64) + dist * back
    fy = 1.0 / tan_y
    fx = fy / aspect
    return Camera(rot, eye, fx, fy)


def project(cam: Camera, vertices: np.ndarray, width: int, height: int):
    """(view-space positions (V, 3), screen x, screen y, 1 / w) of world-space vertices in a
    width x height frame (pixel centres at +0.5); 1 / w is 0 behind the eye."""
    pos = (vertices - cam.eye) @ cam.rot.T  # view space: camera looks down -z
    w = -pos[:, 2]
    with np.errstate(divide="ignore"):
        iw = np.where(w > 1e-12, 1.0 / w, 0.0)
    sx = np.ascontiguousarray((pos[:, 0] * cam.fx * iw + 1.0) * 0.5 * width)
    sy = np.ascontiguousarray((1.0 - pos[:, 1] * cam.fy * iw) * 0.5 * height)
    return pos, sx, sy, iw
