"""Several atlases per asset (`--texel-density` past `--max-resolution`): a beam that needs more texels
than one texture holds gets one texture set and material per page, at the density asked for, with the
same wood at every surface point as a bake of the same asset in one large atlas (read back from the
output files, looked up at random surface points), and long faces cut so every chart fits a page."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from helpers import linear8, woodbake_subprocess
from normals import Glb, _bilinear

RHO, CAP = 128.0, 256   # px per metre and the page size: a 4 m beam needs about 3 pages of 256²


def _beam(folder, length=4.0):
    path = folder / "beam.glb"
    trimesh.creation.box((length, 0.1, 0.15)).export(path)
    return path


def _surface(glb_path):
    """Per material: (positions, uv, triangles, baseColor image in linear light) of its primitives."""
    g = Glb(glb_path)
    out = {}
    for mesh in g.doc["meshes"]:
        for p in mesh["primitives"]:
            at = p["attributes"]
            mat = g.doc["materials"][p["material"]]
            img = linear8(g.image(mat["pbrMetallicRoughness"]["baseColorTexture"]["index"]).astype(np.uint8))
            out.setdefault(p["material"], []).append((g.accessor(at["POSITION"]).astype(np.float64),
                                                      g.accessor(at["TEXCOORD_0"]).astype(np.float64),
                                                      g.accessor(p["indices"]).astype(np.int64).reshape(-1, 3), img))
    return out


def _density(prims) -> float:
    num = den = 0.0
    for pos, uv, tri, img in prims:
        a3 = 0.5 * np.linalg.norm(np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]]), axis=1)
        t = uv[tri]
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        ok = a3 > 0
        num += float(np.sum(a3[ok] * img.shape[0] * np.sqrt(a2[ok] / a3[ok])))
        den += float(a3[ok].sum())
    return num / den


def _containing(pos, tri, points):
    """Per point: (distance to the plane of the face holding its projection, that face, barycentrics)."""
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = points[:, None, :] - a[None]                                   # (N, M, 3)
    dist = np.abs(np.einsum("nmk,mk->nm", d, n))
    e1, e2 = b - a, c - a
    d11, d12, d22 = np.sum(e1 * e1, 1), np.sum(e1 * e2, 1), np.sum(e2 * e2, 1)
    p1, p2 = np.einsum("nmk,mk->nm", d, e1), np.einsum("nmk,mk->nm", d, e2)
    den = d11 * d22 - d12 ** 2
    v = (d22 * p1 - d12 * p2) / den
    w = (d11 * p2 - d12 * p1) / den
    inside = (v >= -1e-6) & (w >= -1e-6) & (v + w <= 1 + 1e-6)
    dist = np.where(inside, dist, np.inf)
    face = np.argmin(dist, axis=1)
    k = np.arange(len(points))
    return dist[k, face], face, np.column_stack([1 - v[k, face] - w[k, face], v[k, face], w[k, face]])


def _colours_at(surface, points):
    """The baked colour at 3D `points` on the surface: the face of any material holding it, its UV there."""
    cols = np.full((len(points), 3), np.nan)
    best = np.full(len(points), np.inf)
    for prims in surface.values():
        for pos, uv, tri, img in prims:
            dist, face, bary = _containing(pos, tri, points)
            c = _bilinear(img, np.einsum("nk,nkd->nd", bary, uv[tri[face]]))
            take = dist < best
            cols[take], best[take] = c[take], dist[take]
    assert np.all(best < 1e-6)
    return cols


def _bake(src, out, cap):
    r = woodbake_subprocess(src, "-o", out, "--texel-density", RHO, "--max-resolution", cap, "--samples", "4",
                            "--json", "-q")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_a_beam_past_the_cap_gets_pages_at_the_density_with_the_same_wood(tmp_path):
    src = _beam(tmp_path)
    s = _bake(src, tmp_path / "paged.glb", CAP)
    one = _bake(src, tmp_path / "one.glb", 2048)
    assert s["texture"]["pages"] >= 2 and s["texture"]["width"] == CAP, s["texture"]
    assert one["texture"]["pages"] == 1
    assert abs(s["texel_density"]["mean"] / RHO - 1) <= 0.02 and s["texel_density"]["p5"] >= 0.98 * RHO
    assert any("atlases" in n for n in s["notes"]), s["notes"]
    paged = _surface(tmp_path / "paged.glb")
    g = Glb(tmp_path / "paged.glb")
    assert len(g.doc["materials"]) == len(paged) == s["texture"]["pages"]
    for prims in paged.values():                   # every page at the density, read from the file
        assert prims[0][3].shape[:2] == (CAP, CAP)
        assert abs(_density(prims) / RHO - 1) <= 0.02
    # the same wood at the same surface points as the one-atlas bake
    mesh = trimesh.load(src, force="mesh")
    pts, _ = trimesh.sample.sample_surface(mesh, 3000, seed=1)
    a, b = _colours_at(paged, pts), _colours_at(_surface(tmp_path / "one.glb"), pts)
    rms = float(np.sqrt(np.mean((a - b) ** 2)))
    spread = float(np.std(b))
    assert rms <= 0.1 * spread, (rms, spread)


def test_the_pages_validate_and_the_obj_names_a_material_per_page(tmp_path):
    ext = pytest.importorskip("external")
    src = _beam(tmp_path)
    s = _bake(src, tmp_path / "paged.glb", CAP)
    report = ext.validate_gltf(tmp_path / "paged.glb")
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, report["issues"]
    o = _bake(src, tmp_path / "paged.obj", CAP)
    n = o["texture"]["pages"]
    assert n == s["texture"]["pages"]
    mtl = (tmp_path / "paged.mtl").read_text()
    assert mtl.count("newmtl wood_") == n and "map_Kd paged.png" in mtl and f"map_Kd paged_{n}.png" in mtl
    used = {ln.split()[1] for ln in (tmp_path / "paged.obj").read_text().splitlines() if ln.startswith("usemtl ")}
    assert used == {f"wood_{k + 1}" for k in range(n)}
    assert sorted(o["outputs"]) == sorted(str(p) for p in tmp_path.glob("paged*") if p.suffix != ".glb")
    again = _bake(src, tmp_path / "paged.obj", 2048)               # one atlas now: the pages' files go
    assert again["texture"]["pages"] == 1
    assert sorted(again["outputs"]) == sorted(str(p) for p in tmp_path.glob("paged*") if p.suffix != ".glb")
