"""What finding and cutting the boards costs a bake: the boards and place stages' seconds against the
whole bake, on 20k-face assets (a carving, 26 boards of 768 faces, 1,667 boxes of 12), defaults
(2048², 16 samples, default maps), alternating --grain boards and --grain whole.

    python benchmarks/boards.py [--runs 3]

Prints per asset the medians of boards_s + place_s, of the whole bake with each grain, and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import trimesh

from bake.options import BakeOptions
from bake.pipeline import bake_file


def _assets(folder: Path) -> dict[str, Path]:
    out = {}
    ico = trimesh.creation.icosphere(subdivisions=5, radius=0.2)           # 20,480 faces: one carving
    out["icosphere (carving)"] = ico
    boards = []
    for i in range(26):                                                     # 26 boards of 768 faces
        b = trimesh.creation.box((0.6, 0.02, 0.1)).subdivide().subdivide().subdivide()
        b.apply_translation((0.0, 0.03 * i, 0.0))
        boards.append(b)
    out["26 boards"] = trimesh.util.concatenate(boards)
    boxes = [trimesh.creation.box((0.4, 0.02, 0.1)) for _ in range(1667)]   # 20,004 faces of 1,667 boards
    for i, b in enumerate(boxes):
        b.apply_translation((0.0, 0.03 * (i % 40), 0.12 * (i // 40)))
    out["1667 boxes"] = trimesh.util.concatenate(boxes)
    paths = {}
    for name, mesh in out.items():
        p = folder / (name.split()[0] + ".obj")
        mesh.export(p)
        paths[name] = p
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ns = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = _assets(tmp)
        bake_file(paths["26 boards"], tmp / "warm.glb", BakeOptions(resolution=64))   # compile the kernels first
        print("| asset | faces | boards_s + place_s | total, boards | total, whole | boards / whole |")
        print("|---|---|---|---|---|---|")
        for name, path in paths.items():
            stages, total = [], {"boards": [], "whole": []}
            for _ in range(ns.runs):
                for grain in ("boards", "whole"):
                    s = bake_file(path, tmp / f"{grain}.glb", BakeOptions(grain=grain))
                    total[grain].append(s["timings"]["total_s"])
                    if grain == "boards":
                        stages.append(s["timings"]["boards_s"] + s["timings"]["place_s"])
            faces = len(trimesh.load(path, process=False, force="mesh").faces)
            b, w = statistics.median(total["boards"]), statistics.median(total["whole"])
            print(f"| {name} | {faces} | {statistics.median(stages):.3f} s | {b:.2f} s | {w:.2f} s | {b / w:.3f} |")


if __name__ == "__main__":
    main()
