"""PBR maps' cost: bake time of the one pass with roughness + normal (+ anisotropy)
against the colour-only bake (--maps base), 2048² / 16 samples on a 20k-face mesh.

    python benchmarks/pbr.py [REPEATS]

Prints the median of REPEATS (default 3) of the summary's bake_s (wall: the kernel pass, including
the PBR specimen preparation) and pad_s for each variant, run alternately, and their ratio to base;
and the process CPU time (user + sys) of the pass itself (texture.bake.bake_texture / bake_pbr), which
other work on a shared machine disturbs much less than the wall time.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import trimesh

import bake.pipeline.stages as pipeline_mod
from bake.options import BakeOptions
from bake.pipeline import bake_file

CPU: list[float] = []


def _timed(fn):
    def run(*a, **k):
        t0 = time.process_time()
        try:
            return fn(*a, **k)
        finally:
            CPU.append(time.process_time() - t0)
    return run


pipeline_mod.bake_texture = _timed(pipeline_mod.bake_texture)
pipeline_mod.bake_pbr = _timed(pipeline_mod.bake_pbr)

VARIANTS = {"base": dict(maps="base"), "full raw": dict(), "full varnished": dict(finish="varnished")}


def main(reps: int = 3) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        mesh = trimesh.creation.icosphere(subdivisions=5)          # 20480 faces
        mesh.apply_scale((0.1, 0.1, 0.25))
        src = Path(tmp) / "ico20k.obj"
        mesh.export(src)
        print(f"mesh: {len(mesh.faces)} faces, 2048^2, 16 samples, {reps} runs each")
        bake_file(src, Path(tmp) / "warm.glb", BakeOptions(resolution=256, samples=4))          # compile
        bake_file(src, Path(tmp) / "warm.glb", BakeOptions(resolution=256, samples=4, maps="base"))
        times = {k: [] for k in VARIANTS}
        for _ in range(reps):
            for name, kw in VARIANTS.items():
                s = bake_file(src, Path(tmp) / "o.glb", BakeOptions(resolution=2048, samples=16, **kw))
                times[name].append((s["timings"]["bake_s"], s["timings"]["pad_s"], s["timings"]["total_s"], CPU[-1]))
        base = statistics.median(t[0] for t in times["base"])
        base_cpu = statistics.median(t[3] for t in times["base"])
        for name, ts in times.items():
            b = statistics.median(t[0] for t in ts)
            p = statistics.median(t[1] for t in ts)
            tot = statistics.median(t[2] for t in ts)
            cpu = statistics.median(t[3] for t in ts)
            print(f"{name:15s} bake_s {b:7.2f}  ({b / base:4.2f}x base)   pass CPU {cpu:7.2f} s ({cpu / base_cpu:4.2f}x)"
                  f"   pad_s {p:5.2f}   total_s {tot:6.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
