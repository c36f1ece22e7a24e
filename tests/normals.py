"""An independent decode of a baked GLB's normal map, as a glTF viewer does it, to measure seams.

Reads the GLB's own bytes (JSON chunk, binary chunk, accessors) without woodbake or trimesh, decodes the
normal texture with the exported TANGENT as glTF specifies (n = normalize(T x + B y + N z), B = cross(N, T) w,
the vertex attributes interpolated barycentrically, as the Khronos sample viewer and three.js interpolate
N, T and B), and compares the object-space normals the two sides of every UV seam decode at the same
3D points.
"""

from __future__ import annotations

import io
import json
import struct

import numpy as np
from PIL import Image

COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


class Glb:
    """A GLB's JSON and its accessors as numpy arrays."""

    def __init__(self, path):
        data = open(path, "rb").read()
        assert data[:4] == b"glTF"
        n = struct.unpack_from("<I", data, 12)[0]
        self.doc = json.loads(data[20:20 + n])
        off = 20 + n
        m = struct.unpack_from("<I", data, off)[0]
        self.bin = data[off + 8:off + 8 + m]

    def accessor(self, i: int) -> np.ndarray:
        a = self.doc["accessors"][i]
        v = self.doc["bufferViews"][a["bufferView"]]
        start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        dt = COMPONENTS[a["componentType"]]
        k = WIDTH[a["type"]]
        arr = np.frombuffer(self.bin, dt, count=a["count"] * k, offset=start)
        return arr.reshape(a["count"], k) if k > 1 else arr

    def image(self, texture: int) -> np.ndarray:
        img = self.doc["images"][self.doc["textures"][texture]["source"]]
        v = self.doc["bufferViews"][img["bufferView"]]
        raw = self.bin[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]]
        return np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"), np.float64)

    def primitives(self):
        """(positions, normals, tangents, uv, triangles) of every primitive, in its mesh's frame."""
        for mesh in self.doc["meshes"]:
            for p in mesh["primitives"]:
                at = p["attributes"]
                yield (self.accessor(at["POSITION"]).astype(np.float64), self.accessor(at["NORMAL"]).astype(np.float64),
                       self.accessor(at["TANGENT"]).astype(np.float64), self.accessor(at["TEXCOORD_0"]).astype(np.float64),
                       self.accessor(p["indices"]).astype(np.int64).reshape(-1, 3))


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup (REPEAT off: clamped) at glTF UVs (v down), texel centres at +1/2."""
    h, w = img.shape[:2]
    x, y = uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0, i1 = np.clip(x0, 0, w - 1).astype(int), np.clip(x0 + 1, 0, w - 1).astype(int)
    j0, j1 = np.clip(y0, 0, h - 1).astype(int), np.clip(y0 + 1, 0, h - 1).astype(int)
    return (img[j0, i0] * (1 - fx) + img[j0, i1] * fx) * (1 - fy) + (img[j1, i0] * (1 - fx) + img[j1, i1] * fx) * fy


def _unit(a):
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)


def decode(normal_map, nrm, tan, uv, tri, face, bary):
    """Object-space normals at barycentrics `bary` of faces `face`: the map decoded in the interpolated
    frame (N, T, B = cross(N, T) w interpolated from the vertices, each normalised)."""
    c = tri[face]
    n = _unit(np.einsum("ki,kij->kj", bary, nrm[c]))
    t = _unit(np.einsum("ki,kij->kj", bary, tan[c, :3]))
    b_vert = np.cross(nrm, tan[:, :3]) * tan[:, 3:4]
    b = _unit(np.einsum("ki,kij->kj", bary, b_vert[c]))
    st = np.einsum("ki,kij->kj", bary, uv[c])
    m = _bilinear(normal_map, st) / 255.0 * 2.0 - 1.0
    return _unit(t * m[:, :1] + b * m[:, 1:2] + n * m[:, 2:3])


SMOOTH = np.cos(np.radians(0.1))   # vertex normals closer than this across an edge: a smooth edge


def seam_angles(path, points_per_edge: int = 8, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(angles in degrees between the two sides' decoded normals at random points of every smooth UV seam edge,
    the maps' tilt: angles between the decoded normal and the interpolated vertex normal, all sides)."""
    glb = Glb(path)
    mat = glb.doc["materials"][0]
    normal_map = glb.image(mat["normalTexture"]["index"])
    rng = np.random.default_rng(seed)
    angles, tilts = [], []
    for pos, nrm, tan, uv, tri in glb.primitives():
        key = np.round(pos, 7)
        _, pid = np.unique(key, axis=0, return_inverse=True)
        pid = pid.reshape(-1)
        edges = {}
        for f, (a, b, c) in enumerate(tri):
            for i, j in ((a, b), (b, c), (c, a)):
                k = (min(pid[i], pid[j]), max(pid[i], pid[j]))
                edges.setdefault(k, []).append((f, i, j))
        for sides in edges.values():
            if len(sides) != 2:
                continue
            (fa, ia, ja), (fb, ib, jb) = sides
            if pid[ia] != pid[ib]:                       # orient side b like side a
                ib, jb = jb, ib
            if np.abs(uv[[ia, ja]] - uv[[ib, jb]]).max() < 1e-7:
                continue                                 # not a seam
            if min(nrm[ia] @ nrm[ib], nrm[ja] @ nrm[jb]) < SMOOTH:
                continue                                 # a hard edge: the vertex normals differ already
            s = rng.uniform(0.05, 0.95, points_per_edge)
            out = []
            for f, i, j in ((fa, ia, ja), (fb, ib, jb)):
                bary = np.zeros((points_per_edge, 3))
                corner = list(tri[f])
                bary[:, corner.index(i)] = 1 - s
                bary[:, corner.index(j)] = s
                out.append(decode(normal_map, nrm, tan, uv, tri, np.full(points_per_edge, f), bary))
                n = _unit(np.einsum("ki,kij->kj", bary, nrm[tri[np.full(points_per_edge, f)]]))
                tilts.append(np.degrees(np.arccos(np.clip(np.sum(out[-1] * n, axis=1), -1, 1))))
            angles.append(np.degrees(np.arccos(np.clip(np.sum(out[0] * out[1], axis=1), -1, 1))))
    return np.concatenate(angles), np.concatenate(tilts)
