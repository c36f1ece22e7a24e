"""Vertex normals against their faces over the development meshes: per mesh, the share of face corners
whose vertex normal is more than 60 degrees off the face's own normal, after loading and after the
repair stage (which creases the normals a file lacks, bake.mesh.normals), and the vertex counts.
Only meshes with such corners are listed. Skips without ../shared.

    python benchmarks/corner_normals.py [FOLDER ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bake.errors import WoodbakeError
from bake.mesh.load import MESH_SUFFIXES, load
from bake.options import BakeOptions
from bake.pipeline.stages import repair_mesh

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def off_share(mesh, degrees: float = 60.0) -> float:
    """Share of the corners of faces with area whose vertex normal is more than `degrees` off the face's."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(fn, axis=1)
    ok = length > 0
    cos = np.einsum("fk,fck->fc", fn[ok] / length[ok, None], mesh.normals[f[ok]].astype(np.float64))
    return float((cos < np.cos(np.radians(degrees))).mean()) if ok.any() else 0.0


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]] or [SHARED / "corpus", SHARED / "meshes"]
    files = sorted(p for d in folders if d.is_dir() for p in d.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        print("no meshes (../shared absent?)")
        return
    print("| mesh | faces | vertices loaded -> repaired | corners > 60 deg off, loaded | repaired |")
    print("|---|---|---|---|---|")
    for path in files:
        try:
            loaded = load(path)
            mesh, _ = repair_mesh(loaded, BakeOptions())
        except WoodbakeError:
            continue
        a, b = off_share(loaded), off_share(mesh)
        if max(a, b) > 0.001:
            print(f"| {path.parent.name}/{path.name} | {len(loaded.faces)} | {len(loaded.vertices)} -> "
                  f"{len(mesh.vertices)} | {a:.3f} | {b:.3f} |")


if __name__ == "__main__":
    main()
