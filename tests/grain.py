"""Grain read from the pixels alone: which way the baked wood's rings run on each board of an asset.

`along_share` is the share of the baked luminance gradient's energy that points along a board's
long axis, the gradient taken on the surface in 3D (through each face's UV -> 3D Jacobian) at random
points weighted by area: long grain (rings running along the board) gives a small share, end or
cross grain (rings across it) a large one. The boards are given as boxes (the test's own knowledge
of the meshes it generated), never taken from woodbake.
"""

from __future__ import annotations

import numpy as np
import trimesh

from helpers import load_baked
from contract import srgb_decode

LUM = np.array([0.2126, 0.7152, 0.0722])


class Box:
    """A board as the test generated it: centre, unit axes (rows: length, width, thickness), size."""

    def __init__(self, centre, axes, size):
        self.centre = np.asarray(centre, float)
        self.axes = np.asarray(axes, float)
        self.size = np.asarray(size, float)

    @classmethod
    def of(cls, mesh: trimesh.Trimesh) -> "Box":
        """The box of a generated board (a closed box mesh, possibly turned): its face normals are its axes."""
        axes = []
        for n in mesh.face_normals:
            if all(abs(n @ a) < 1e-6 for a in axes):
                axes.append(n / np.linalg.norm(n))
        assert len(axes) == 3, "not a box"
        axes = np.array(axes)
        local = mesh.vertices @ axes.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        order = np.argsort(-(hi - lo))
        return cls(((lo + hi) / 2) @ axes, axes[order], (hi - lo)[order])

    def contains(self, points: np.ndarray, tol: float = 1e-4) -> np.ndarray:
        local = np.abs((points - self.centre) @ self.axes.T)
        return np.all(local <= self.size / 2 + tol, axis=1)


class Baked:
    """A baked asset as points, Jacobians and the linear luminance of its colour texture."""

    def __init__(self, path):
        self.mesh, tex = load_baked(path)
        self.lum = srgb_decode(tex[..., :3].astype(float) / 255.0) @ LUM
        self.h, self.w = self.lum.shape
        gy, gx = np.gradient(self.lum)       # per texel, rows down
        self.gx, self.gy = gx, gy

    def _bilinear(self, img, uv):
        x = uv[:, 0] * self.w - 0.5
        y = (1 - uv[:, 1]) * self.h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = x - x0, y - y0
        i0 = np.clip(x0, 0, self.w - 1).astype(int)
        i1 = np.clip(x0 + 1, 0, self.w - 1).astype(int)
        j0 = np.clip(y0, 0, self.h - 1).astype(int)
        j1 = np.clip(y0 + 1, 0, self.h - 1).astype(int)
        return ((img[j0, i0] * (1 - fx) + img[j0, i1] * fx) * (1 - fy)
                + (img[j1, i0] * (1 - fx) + img[j1, i1] * fx) * fy)

    def samples(self, faces: np.ndarray, n: int, seed: int = 0):
        """n random surface points of `faces`, by area: (points, uv, face)."""
        m = self.mesh
        rng = np.random.default_rng(seed)
        area = m.area_faces[faces]
        face = faces[rng.choice(len(faces), size=n, p=area / area.sum())]
        a, b = rng.random(n), rng.random(n)
        flip = a + b > 1
        a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
        bary = np.column_stack([1 - a - b, a, b])
        pts = np.einsum("ni,nij->nj", bary, m.vertices[m.faces[face]])
        uv = np.einsum("ni,nij->nj", bary, m.visual.uv[m.faces[face]])
        return pts, uv, face

    def surface_gradient(self, uv: np.ndarray, face: np.ndarray) -> np.ndarray:
        """(n, 3) 3D surface gradient of the luminance at (uv, face): J (J^T J)^-1 (dL/du, dL/dv)."""
        g_uv = np.column_stack([self._bilinear(self.gx, uv) * self.w, -self._bilinear(self.gy, uv) * self.h])
        m = self.mesh
        p = m.vertices[m.faces[face]]
        t = m.visual.uv[m.faces[face]]
        dp = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)      # (n, 3, 2)
        dt = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=2)      # (n, 2, 2)
        jac = dp @ np.linalg.inv(dt)                                        # dP/d(uv), (n, 3, 2)
        jtj = np.transpose(jac, (0, 2, 1)) @ jac
        return np.einsum("nij,njk,nk->ni", jac, np.linalg.inv(jtj), g_uv)

    def faces_in(self, box: Box) -> np.ndarray:
        """The faces of the board in `box`: inside it, on one of its six faces and facing out (a touching
        board's face on the same plane faces in; a joined board's faces inside the box are not its own)."""
        m = self.mesh
        corners = m.vertices[m.faces]
        inside = box.contains(corners.reshape(-1, 3)).reshape(-1, 3).all(axis=1)
        local_c = (corners.mean(axis=1) - box.centre) @ box.axes.T
        local_n = m.face_normals @ box.axes.T
        k = np.argmax(np.abs(local_n), axis=1)
        rows = np.arange(len(k))
        on_face = np.abs(np.abs(local_c[rows, k]) - box.size[k] / 2) <= 1e-4
        outward = np.sign(local_n[rows, k]) == np.sign(local_c[rows, k])
        return np.flatnonzero(inside & on_face & outward & (m.area_faces > 0))

    def along_share(self, box: Box, n: int = 4000, seed: int = 0) -> float:
        """The share of the luminance gradient's energy along the box's long axis, on its faces."""
        faces = self.faces_in(box)
        assert len(faces), "no face of the baked asset lies in the board's box"
        _, uv, face = self.samples(faces, n, seed)
        g = self.surface_gradient(uv, face)
        return float(((g @ box.axes[0]) ** 2).sum() / max((g ** 2).sum(), 1e-300))

    def luminance_at(self, box: Box, local: np.ndarray) -> np.ndarray:
        """The luminance at board-local surface points (l, w, t of `box`): each found in the baked
        triangle of the box that holds it (nearest plane among those whose barycentrics hold it)."""
        pts = box.centre + local @ box.axes
        faces = self.faces_in(box)
        tri = self.mesh.vertices[self.mesh.faces[faces]]                    # (m, 3, 3)
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        n = np.cross(e1, e2)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d = (pts[:, None, :] - tri[None, :, 0]) @ np.eye(3)                  # (k, m, 3)
        dist = np.abs(np.einsum("kmi,mi->km", d, n))
        # barycentrics of the projection: solve [e1 e2] (b1, b2) = d - (d.n) n in least squares
        g = np.stack([e1, e2], axis=2)                                       # (m, 3, 2)
        pinv = np.linalg.pinv(g)                                             # (m, 2, 3)
        bc = np.einsum("mij,kmj->kmi", pinv, d)                              # (k, m, 2)
        inside = (bc[..., 0] >= -1e-6) & (bc[..., 1] >= -1e-6) & (bc.sum(axis=-1) <= 1 + 1e-6)
        score = np.where(inside, dist, np.inf)
        best = np.argmin(score, axis=1)
        assert np.all(np.isfinite(score[np.arange(len(pts)), best])), "a point on no triangle of the board"
        b = bc[np.arange(len(pts)), best]
        f = faces[best]
        t = self.mesh.visual.uv[self.mesh.faces[f]]
        uv = t[:, 0] * (1 - b[:, :1] - b[:, 1:]) + t[:, 1] * b[:, :1] + t[:, 2] * b[:, 1:]
        return self._bilinear(self.lum, uv)


def surface_points(box: Box, n: int, seed: int = 0) -> np.ndarray:
    """n board-local points on the box's two wide faces (l, w, +-t/2), uniform."""
    rng = np.random.default_rng(seed)
    l = (rng.random(n) - 0.5) * box.size[0] * 0.96
    w = (rng.random(n) - 0.5) * box.size[1] * 0.96
    t = np.where(rng.random(n) < 0.5, -0.5, 0.5) * box.size[2]
    return np.column_stack([l, w, t])
