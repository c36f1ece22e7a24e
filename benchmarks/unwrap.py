"""Unwrap cost and quality of `--charts fast`, as docs/unwrap.md's tables report it.

    python benchmarks/unwrap.py [MESH ...]      # default: the 20k / 82k icospheres, the 100k torus and
                                                # ../shared's bunny, spot, fandisk, teapot when present

Per mesh: load, `mesh.check`, one warm-up `unwrap(m, 2048, 8, charts="fast")`, then 3 timed calls;
prints the median wall seconds, the median CPU seconds of this process and its packing children,
and the atlas's charts, utilisation, UV area, p95/mean stretch and overlap count.
"""

from __future__ import annotations

import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import trimesh

from bake.atlas.unwrap import unwrap
from bake.mesh.load import check, load
from bake.texel.raster import uv_overlaps

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _meshes(folder: Path) -> list[Path]:
    made = {"ico20k.obj": trimesh.creation.icosphere(5), "ico82k.obj": trimesh.creation.icosphere(6),
            "torus100k.obj": trimesh.creation.torus(1.0, 0.3, major_sections=250, minor_sections=200)}
    out = []
    for name, mesh in made.items():
        mesh.export(folder / name)
        out.append(folder / name)
    out += [SHARED / n for n in ("stanford-bunny.obj", "spot.obj", "fandisk.obj", "teapot.obj") if (SHARED / n).is_file()]
    return out


def main(paths: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        meshes = [Path(p) for p in paths] or _meshes(Path(tmp))
        print("| mesh | faces | wall s | CPU s | charts | utilisation | UV area | p95/mean | overlaps |")
        print("|---|---|---|---|---|---|---|---|---|")
        for path in meshes:
            m = check(load(path))
            unwrap(m, 2048, 8, charts="fast")
            walls, cpus = [], []
            for _ in range(3):
                c0, t0 = _cpu(), time.perf_counter()
                a = unwrap(m, 2048, 8, charts="fast")
                walls.append(time.perf_counter() - t0)
                cpus.append(_cpu() - c0)
            print(f"| {path.name} | {len(m.faces)} | {statistics.median(walls):.2f} | {statistics.median(cpus):.2f} | "
                  f"{a.charts} | {a.utilization:.3f} | {a.uv_area:.3f} | {a.stretch_p95 / a.stretch_mean:.2f} | "
                  f"{uv_overlaps(a.uv, a.faces, 2048)} |", flush=True)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    main(sys.argv[1:])
