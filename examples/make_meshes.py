"""Make the example meshes of the paper's Fig. 4 shapes: box, sphere, torus, vase (OBJ, metres, Y up).

Y up is glTF's convention and what most tools write to OBJ, so the baked GLBs stand upright in any
viewer (the vase's axis and the box's 0.12 m side are +Y). Run `python examples/make_meshes.py`
to regenerate them; output is deterministic.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def box() -> trimesh.Trimesh:
    """A 0.30 x 0.18 x 0.12 m plank-like box, faces unwelded so each face shades flat."""
    m = trimesh.creation.box(extents=(0.30, 0.18, 0.12))
    m = m.subdivide().subdivide()
    m.unmerge_vertices()
    return m


def sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=4, radius=0.12)


def torus() -> trimesh.Trimesh:
    return trimesh.creation.torus(major_radius=0.15, minor_radius=0.05, major_sections=96, minor_sections=48)


def vase() -> trimesh.Trimesh:
    """A turned vase: a smooth profile revolved about z (0.32 m tall), open at the top (Y up after main)."""
    z = np.linspace(0.0, 0.32, 60)
    r = 0.06 + 0.045 * np.sin(np.pi * z / 0.32 * 1.3) ** 2 - 0.02 * (z / 0.32) ** 3
    r[0] = 1e-4
    profile = np.column_stack([r, z])
    profile = np.vstack([[0.0, 0.0], profile])
    return trimesh.creation.revolve(profile, sections=96)


SHAPES = {"box": box, "sphere": sphere, "torus": torus, "vase": vase}


Z_UP_TO_Y_UP = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])   # (x, y, z) -> (x, z, -y)


def main(out: Path = HERE) -> None:
    for name, make in SHAPES.items():
        mesh = make()
        mesh.apply_transform(Z_UP_TO_Y_UP)     # shapes are built about z; written Y up
        text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False)
        (out / f"{name}.obj").write_text(text)
        print(f"{name}.obj: {len(mesh.faces)} faces")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
