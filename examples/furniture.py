"""Make furniture meshes of many boards, each asset ONE OBJ object (metres, Y up), as game assets come:
a stool with splayed legs, a crate, a shelf, a chair, and a table whose top and apron are one shell.

Every board is a closed box; the table's top and apron rails are united into one shell (pymeshlab's
boolean union), as many modelled tables are. Run `python examples/furniture.py [FOLDER]` to write
stool.obj, crate.obj, shelf.obj, chair.obj, table.obj and planks.obj; output is deterministic.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def board(size, centre=(0.0, 0.0, 0.0), rotate=None) -> trimesh.Trimesh:
    """A closed box of `size` (x, y, z) metres at `centre`, turned by `rotate` (a list of (degrees, axis))."""
    m = trimesh.creation.box(extents=size)
    for deg, axis in rotate or ():
        m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(deg), axis))
    m.apply_translation(centre)
    return m


def stool() -> list[trimesh.Trimesh]:
    """3 seat planks along x, 4 legs splayed 8 degrees outwards, 4 rails between the legs."""
    parts = [board((0.42, 0.03, 0.115), (0.0, 0.46, z)) for z in (-0.12, 0.0, 0.12)]
    for sx in (-1, 1):
        for sz in (-1, 1):
            # a leg 0.45 m long, its foot splayed out: tilted 8 degrees about x and about z
            parts.append(board((0.04, 0.45, 0.04), (sx * 0.16, 0.22, sz * 0.13),
                               [(sx * 8.0, (0, 0, 1)), (-sz * 8.0, (1, 0, 0))]))
    parts += [board((0.36, 0.03, 0.025), (0.0, 0.16, sz * 0.155)) for sz in (-1, 1)]
    parts += [board((0.025, 0.03, 0.26), (sx * 0.19, 0.16, 0.0)) for sx in (-1, 1)]
    return parts


def crate() -> list[trimesh.Trimesh]:
    """15 planks (3 per long wall, 3 per short wall, 3 on the floor) and 4 corner posts."""
    w, d, h, t = 0.60, 0.40, 0.36, 0.02
    parts = [board((0.04, h, 0.04), (sx * (w / 2 - 0.02), h / 2, sz * (d / 2 - 0.02)))
             for sx in (-1, 1) for sz in (-1, 1)]
    for i in range(3):
        y = 0.02 + (i + 0.5) * (h - 0.04) / 3
        parts += [board((w - 0.08, 0.1, t), (0.0, y, sz * (d / 2 - t / 2))) for sz in (-1, 1)]
        parts += [board((t, 0.1, d - 0.08), (sx * (w / 2 - t / 2), y, 0.0)) for sx in (-1, 1)]
    for i in range(3):
        parts.append(board((w - 0.08, t, 0.1), (0.0, t / 2, (i - 1) * 0.12)))
    return parts


def shelf() -> list[trimesh.Trimesh]:
    """Two sides, four shelves and a top: 0.8 m wide, 1.2 m high, 0.3 m deep."""
    parts = [board((0.02, 1.2, 0.30), (sx * 0.40, 0.60, 0.0)) for sx in (-1, 1)]
    parts += [board((0.78, 0.02, 0.28), (0.0, y, 0.0)) for y in (0.05, 0.40, 0.75, 1.10)]
    return parts


def chair() -> list[trimesh.Trimesh]:
    """A seat of 4 planks, 2 front legs, 2 back legs rising into the back, a back rail and 3 slats."""
    parts = [board((0.11, 0.025, 0.42), (x, 0.45, 0.0)) for x in (-0.165, -0.055, 0.055, 0.165)]
    parts += [board((0.04, 0.44, 0.04), (sx * 0.19, 0.22, 0.18)) for sx in (-1, 1)]
    parts += [board((0.04, 0.92, 0.04), (sx * 0.19, 0.46, -0.19), [(-4.0, (1, 0, 0))]) for sx in (-1, 1)]
    parts.append(board((0.34, 0.06, 0.025), (0.0, 0.85, -0.215)))
    parts += [board((0.05, 0.30, 0.02), (x, 0.66, -0.20), [(-4.0, (1, 0, 0))]) for x in (-0.09, 0.0, 0.09)]
    return parts


def table_boards() -> list[trimesh.Trimesh]:
    """The table's boards as boxes: the top, 4 apron rails, 4 legs (`table` unites the first five)."""
    top = board((1.20, 0.03, 0.70), (0.0, 0.735, 0.0))
    # the rails reach 5 mm into the top and into each other, so the union has no coplanar faces
    rails = [board((1.08, 0.09, 0.025), (0.0, 0.685, sz * 0.29)) for sz in (-1, 1)]
    rails += [board((0.025, 0.09, 0.60), (sx * 0.53, 0.685, 0.0)) for sx in (-1, 1)]
    legs = [board((0.06, 0.72, 0.06), (sx * 0.55, 0.36, sz * 0.30)) for sx in (-1, 1) for sz in (-1, 1)]
    return [top, *rails, *legs]


def table() -> list[trimesh.Trimesh]:
    """A top with its apron rails united into one shell, and 4 separate legs: 1.2 x 0.75 x 0.7 m."""
    import pymeshlab  # the union of the top and the apron: pymeshlab is one of the project's dependencies

    boxes = table_boards()
    ms = pymeshlab.MeshSet()
    for m in boxes[:5]:
        ms.add_mesh(pymeshlab.Mesh(m.vertices, m.faces))
    current = 0   # unite them one by one (generate_boolean_union adds the result as a new mesh)
    for i in range(1, 5):
        ms.generate_boolean_union(first_mesh=current, second_mesh=i)
        current = ms.current_mesh_id()
    shell = ms.current_mesh()
    united = trimesh.Trimesh(shell.vertex_matrix(), shell.face_matrix(), process=True)
    return [united, *boxes[5:]]


def planks() -> list[trimesh.Trimesh]:
    """Two equal planks side by side (1 m x 0.15 m x 0.025 m): each must be different wood."""
    return [board((1.0, 0.025, 0.15), (0.0, 0.0, z)) for z in (-0.09, 0.09)]


FURNITURE = {"stool": stool, "crate": crate, "shelf": shelf, "chair": chair, "table": table, "planks": planks}


def boards(name: str) -> list[trimesh.Trimesh]:
    """Every board of furniture `name` as its own closed box (the table's top and rails before the union)."""
    return table_boards() if name == "table" else FURNITURE[name]()


def as_one_object(boards: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """All boards in one mesh (one OBJ object), each board's faces unwelded from the others."""
    return trimesh.util.concatenate(boards)


def write(name: str, folder: Path = HERE) -> Path:
    """Write furniture `name` as folder/name.obj (one object, no UVs); returns the path."""
    mesh = as_one_object(FURNITURE[name]())
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False)
    path = Path(folder) / f"{name}.obj"
    path.write_text(text)
    return path


def main(out: Path = HERE) -> None:
    for name in FURNITURE:
        path = write(name, out)
        print(f"{path.name}: {len(trimesh.load(path, process=False).faces)} faces")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
