"""Load, repair and unwrap cost on a big mesh (the bars: each of load and repair <= 1 s for the
53 MB OBJ of a 1.3M-face sphere, unwrap <= 1 s per 100k faces).

    python benchmarks/big_mesh.py [--subdivisions 8] [--resolution 4096] [--repeats 3]

Writes the icosphere (trimesh, `subdivisions` 8: 1,310,720 faces) as a plain OBJ into a temporary
folder (not kept), warms the kernels once on a small sphere, then times `load`, `check` + `repair`
and `unwrap(..., charts="fast")` `repeats` times each and prints the medians (wall seconds).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from bake.atlas.unwrap import unwrap
from bake.mesh.load import check, load
from bake.mesh.repair import repair


def _write(path: Path, mesh: trimesh.Trimesh) -> None:
    with open(path, "w") as f:
        np.savetxt(f, mesh.vertices, fmt="v %.8f %.8f %.8f")
        np.savetxt(f, mesh.faces + 1, fmt="f %d %d %d")


def _timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--resolution", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="woodbake-big-") as tmp:
        small, big = Path(tmp) / "small.obj", Path(tmp) / "big.obj"
        _write(small, trimesh.creation.icosphere(3))
        _write(big, trimesh.creation.icosphere(args.subdivisions))
        os.sync()                     # the 53 MB written back before the timed loads, not during them
        m = check(load(small))
        unwrap(check(repair(m)[0]), 512, 8, charts="fast")            # warm-up: kernels loaded or compiled
        t_load, m = _timed(lambda: load(big), args.repeats)
        t_rep, r = _timed(lambda: repair(check(m))[0], args.repeats)
        r = check(r)
        t_unw, a = _timed(lambda: unwrap(r, args.resolution, 8, charts="fast"), args.repeats)
        size = os.path.getsize(big) / 1e6
    print(f"{len(m.faces)} faces, {size:.1f} MB OBJ, medians of {args.repeats} (load average {os.getloadavg()[0]:.1f}):")
    print(f"load {t_load:.2f} s, check + repair {t_rep:.2f} s, unwrap at {args.resolution}^2 {t_unw:.2f} s "
          f"({t_unw / (len(r.faces) / 1e5):.2f} s per 100k faces; {a.charts} charts, UV area {a.uv_area:.3f}, "
          f"stretch p95 {a.stretch_p95:.2f})")


if __name__ == "__main__":
    main()
