"""`woodbake bench`: kernel throughput, per-stage times, peak RSS, cold vs warm compile cache,
the plain-numpy baseline, and the xatlas option trade-off (README, "Performance").

Every bake runs in a fresh child process (so peak RSS is per configuration and the numba cache
is what a user's second run sees); figures are medians over `repeats` runs. The CPU is usually
shared, so the kernel is also reported per CPU-second of the bake process (wall clock is what a
user sees, CPU time is what the code costs).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from bake.atlas import unwrap as unwrap_mod
from bake.atlas.unwrap import run_xatlas_child, weld
from bake.mesh import load as mesh_mod
from bake.options import BakeOptions
from bake.pipeline import bake_file
from bake.specimen import library as specimen_mod
from bake.specimen.scale import choose_scale
from bake.texel.raster import TexelPlan, uv_overlaps
from bake.texture.bake import bake_texture
from bake.wood.model import WoodParams, evaluate, prepare_specimen, wood_points
from bake.wood.placement import Placement, auto_axis

MESHES = {"1k": ("torus", 32, 16), "20k": ("icosphere", 5, None), "100k": ("torus", 250, 200)}
QUICK = [("1k", 1024, 16), ("20k", 2048, 1), ("20k", 2048, 16), ("20k", 2048, 64), ("100k", 2048, 16)]
FULL = [(m, r, s) for m in MESHES for r in (1024, 2048, 4096) for s in (1, 16, 64)]
STAGES = ("load_s", "unwrap_s", "raster_s", "bake_s", "pad_s", "export_s", "total_s")


def make_mesh(name: str, folder: Path) -> Path:
    """The benchmark meshes: 1k-face torus, 20k-face icosphere, 100k-face torus (OBJ, generated)."""

    path = folder / f"bench_{name}.obj"
    if not path.exists():
        kind, a, b = MESHES[name]
        tm = trimesh.creation.icosphere(a) if kind == "icosphere" else trimesh.creation.torus(1.0, 0.35, a, b)
        tm.export(path)
    return path


def _child_bake(mesh: str, res: int, samples: int, out: str) -> dict:
    """One bake in this (child) process: the pipeline's timings, plus CPU time and peak RSS."""

    # point samples (the mapping contract's), not area sampling, unless WOODBAKE_BENCH_FILTER names a filter
    opts = BakeOptions(resolution=res, samples=samples, uv="unwrap", filter=os.environ.get("WOODBAKE_BENCH_FILTER", "none"))
    c0 = time.process_time()
    s = bake_file(mesh, out, opts)
    cpu = time.process_time() - c0
    return {"timings": s["timings"], "samples": s["samples_evaluated"], "cpu_s": cpu,
            "utilization": s["atlas"]["utilization"],
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def _child_kernel(mesh: str, res: int, samples: int, numpy_samples: int) -> dict:
    """Kernel alone on the real plan (wall and CPU time), and `evaluate` (numpy) vs the compiled
    `wood_points` on a subset of the same sub-sample positions."""

    m = mesh_mod.check(mesh_mod.load(mesh))
    atlas = unwrap_mod.unwrap(m, res, 8)
    spec = specimen_mod.load(None)
    b = m.bounds
    axis = auto_axis(b)
    c = tuple((b[0] + b[1]) / 2)
    s, *_ = choose_scale(Placement(c, axis).apply(atlas.vertices), spec)
    pts = Placement(c, axis).scaled(s).apply(atlas.vertices)
    params = WoodParams()
    amps, freqs = params.terms()
    plan = TexelPlan(atlas.uv, atlas.faces, pts, res, 128, 8)
    bake_texture(plan, samples, spec.pixels, spec.uc, params.mode_id, amps, freqs)   # warm
    runs = []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        _, _, count = bake_texture(plan, samples, spec.pixels, spec.uc, params.mode_id, amps, freqs)
        runs.append((time.perf_counter() - t0, time.process_time() - c0))
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    # A subset of the same samples: the n x n sub-samples of the texel under each triangle's centroid.
    n = int(round(samples ** 0.5))
    rng = np.random.default_rng(0)
    ok = np.flatnonzero(plan.ok)
    tri = rng.choice(ok, size=min(len(ok), max(1, numpy_samples // (n * n))), replace=False)
    cen = np.floor(plan.q[tri].mean(axis=1))
    offs = (np.arange(n) + 0.5) / n
    sx = (cen[:, 0, None, None] + offs[None, None, :]).repeat(n, 1)
    sy = (cen[:, 1, None, None] + offs[None, :, None]).repeat(n, 2)
    g = plan.geom
    dx = sx - g.q0[tri, 0, None, None]
    dy = sy - g.q0[tri, 1, None, None]
    xyz = np.stack([g.x0[tri, a, None, None] + g.dxdx[tri, a, None, None] * dx + g.dxdy[tri, a, None, None] * dy
                    for a in range(3)], axis=-1).reshape(-1, 3).astype(np.float32)
    t0 = time.perf_counter()
    evaluate(xyz, spec.pixels, spec.uc, params)
    t_np = time.perf_counter() - t0
    spec4 = prepare_specimen(spec.pixels)
    wood_points(xyz[:10], spec4, np.float32(spec.uc), params.mode_id, amps, freqs)
    t0 = time.perf_counter()
    wood_points(xyz, spec4, np.float32(spec.uc), params.mode_id, amps, freqs)
    t_nb = time.perf_counter() - t0
    import numba  # after the thread count of the run is set
    return {"samples": int(count), "wall_s": wall, "cpu_s": cpu, "threads": numba.get_num_threads(),
            "threading_layer": numba.threading_layer(), "numpy_samples": len(xyz),
            "numpy_msps": len(xyz) / t_np / 1e6, "compiled_1thread_msps": len(xyz) / t_nb / 1e6}


def _spawn(args: list[str], env: dict | None = None) -> dict:
    proc = subprocess.run([sys.executable, "-m", "bake.app.bench", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _med(rows, key):
    return statistics.median(r[key] for r in rows)


def unwrap_tradeoffs(meshes=("20k", "100k", "1k"), resolution=2048, padding=8, repeats=1, echo=print):
    """xatlas chart/pack options: seconds and utilisation per mesh (child process, as the bake runs it)."""

    # (bruteForce=True was measured too: 54 s instead of 3.2 s for the 1k mesh, for +4 % utilisation.)
    variants = {
        "xatlas defaults (pack at R)": ({}, {"resolution": resolution, "padding": padding}),
        "pack at R/2": ({}, {"resolution": resolution // 2, "padding": max(1, padding // 2)}),
        "pack at R/4": ({}, {"resolution": resolution // 4, "padding": max(1, padding // 4)}),
        "R/2 + blockAlign": ({}, {"resolution": resolution // 2, "padding": max(1, padding // 2), "blockAlign": True}),
        "R/2 + max_cost 4": ({"max_cost": 4.0}, {"resolution": resolution // 2, "padding": max(1, padding // 2)}),
        "R/4 + max_cost 4": ({"max_cost": 4.0}, {"resolution": resolution // 4, "padding": max(1, padding // 4)}),
    }
    rows = []
    echo("| mesh | xatlas options | seconds | utilisation | charts |\n|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in meshes:
            m = mesh_mod.check(mesh_mod.load(make_mesh(name, Path(tmp))))
            v, f = weld(m.vertices, m.faces)
            for label, (chart, pack) in variants.items():
                times, util = [], 0.0
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    r = run_xatlas_child(v.astype(np.float32), f.astype(np.uint32), {"chart": chart, "pack": {"bilinear": True, **pack}}, 600)
                    times.append(time.perf_counter() - t0)
                    util = float(r.get("utilization", 0.0))
                row = {"mesh": name, "variant": label, "seconds": statistics.median(times), "utilization": util,
                       "charts": int(r.get("charts", 0))}
                rows.append(row)
                echo(f"| {name} | {label} | {row['seconds']:.2f} | {util:.3f} | {row['charts']} |")
    return rows


SHARED_MESHES = ("stanford-bunny.obj", "spot.obj", "fandisk.obj", "teapot.obj")


def _child_unwrap(mesh: str, charts: str, resolution: int, padding: int, repeats: int) -> dict:
    """`unwrap` of one mesh `repeats` times in this process (a warm-up run first for the compiled
    charter's cache load); seconds per run and the last atlas's figures."""

    m = mesh_mod.check(mesh_mod.load(mesh))
    if charts == "fast":
        unwrap_mod.unwrap(m, resolution, padding, charts=charts)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a = unwrap_mod.unwrap(m, resolution, padding, charts=charts)
        times.append(time.perf_counter() - t0)
    return {"faces": int(len(m.faces)), "seconds": times, "charting": a.charting, "charts": a.charts,
            "utilization": a.utilization, "uv_area": a.uv_area, "stretch_mean": a.stretch_mean,
            "stretch_p95": a.stretch_p95, "gap_px": a.gap_px, "overlaps": uv_overlaps(a.uv, a.faces, resolution)}


def unwrap_charts(resolution=2048, padding=8, repeats=3, echo=print, shared: str | None = None) -> list:
    """`--charts fast` vs `--charts xatlas` per mesh: seconds (median), charts, utilisation (xatlas's
    texel measure and the UV area), texel stretch mean / p95 (by area), overlapping texels."""
    shared = Path(shared or Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        meshes = [("20k icosphere", make_mesh("20k", Path(tmp))), ("100k torus", make_mesh("100k", Path(tmp)))]
        meshes += [(n, shared / n) for n in SHARED_MESHES if (shared / n).exists()]
        echo("| mesh | faces | charts option | seconds | charts | utilisation | UV area | stretch mean | p95 | p95/mean | overlaps |")
        echo("|---|---|---|---|---|---|---|---|---|---|---|")
        for label, path in meshes:
            for charts in ("fast", "xatlas"):
                r = _spawn(["unwrap", str(path), charts, str(resolution), str(padding), str(repeats)])
                r.update(mesh=label, option=charts, median_s=statistics.median(r["seconds"]))
                rows.append(r)
                echo(f"| {label} | {r['faces']} | {charts} | {r['median_s']:.2f} | {r['charts']} | {r['utilization']:.3f} | "
                     f"{r['uv_area']:.3f} | {r['stretch_mean']:.3f} | {r['stretch_p95']:.3f} | "
                     f"{r['stretch_p95'] / r['stretch_mean']:.2f} | {r['overlaps']} |")
    return rows


def run(full: bool = False, repeats: int = 3, echo=print, big: bool = False) -> dict:
    grid = FULL if full else QUICK
    result = {"bakes": [], "kernel": None, "cold_warm": None}
    with tempfile.TemporaryDirectory(prefix="woodbake-bench-") as tmp:
        folder = Path(tmp)
        # cold vs warm compile cache: the same small bake with an empty cache dir, then with it filled
        cache = folder / "numba-cache"
        mesh1k = str(make_mesh("1k", folder))
        cold = _spawn(["bake", mesh1k, "1024", "16", str(folder / "o.glb")], {"NUMBA_CACHE_DIR": str(cache)})
        warm = _spawn(["bake", mesh1k, "1024", "16", str(folder / "o.glb")], {"NUMBA_CACHE_DIR": str(cache)})
        result["cold_warm"] = {"cold_total_s": cold["timings"]["total_s"], "warm_total_s": warm["timings"]["total_s"],
                               "cold": cold["timings"], "warm": warm["timings"]}
        echo(f"compile cache: first run (cold) {cold['timings']['total_s']:.2f} s, warm {warm['timings']['total_s']:.2f} s "
             f"(1k faces, 1024², 16 samples; raster+bake+pad cold "
             f"{sum(cold['timings'][k] for k in ('raster_s', 'bake_s', 'pad_s')):.2f} s, warm "
             f"{sum(warm['timings'][k] for k in ('raster_s', 'bake_s', 'pad_s')):.2f} s)")
        k = _spawn(["kernel", str(make_mesh("20k", folder)), "2048", "16", "200000"])
        result["kernel"] = k
        echo(f"kernel, 20k faces 2048²/16 ({k['samples'] / 1e6:.1f} M samples, {k['threads']} threads, "
             f"{k['threading_layer']}): {k['samples'] / k['wall_s'] / 1e6:.1f} M samples/s wall, "
             f"{k['samples'] / k['cpu_s'] / 1e6:.1f} M samples per CPU-s "
             f"(= {k['samples'] / k['cpu_s'] / 1e6 * k['threads']:.1f} M/s on {k['threads']} unshared cores)")
        echo(f"numpy baseline (bake.wood.model.evaluate, same process, {k['numpy_samples']} of the same samples): "
             f"{k['numpy_msps']:.2f} M samples/s; compiled wood_points on them, 1 thread: "
             f"{k['compiled_1thread_msps']:.1f} M/s; bake kernel / numpy = "
             f"{k['samples'] / k['wall_s'] / 1e6 / k['numpy_msps']:.0f}x wall")
        echo("")
        echo("| mesh | res | spp | load | unwrap | raster | bake | pad | export | total | r+b+p | M samples/s (bake) | ×numpy | peak RSS MB |")
        echo("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        if big:
            grid = grid + [("20k", 8192, 16)]
        for name, res, spp in grid:
            mp = str(make_mesh(name, folder))
            rows = [_spawn(["bake", mp, str(res), str(spp), str(folder / "o.glb")]) for _ in range(repeats)]
            t = {s: statistics.median(r["timings"][s] for r in rows) for s in STAGES}
            msps = rows[0]["samples"] / t["bake_s"] / 1e6
            rss = max(r["peak_rss_mb"] for r in rows)
            rbp = t["raster_s"] + t["bake_s"] + t["pad_s"]
            result["bakes"].append({"mesh": name, "resolution": res, "samples": spp, "timings": t, "msps": msps,
                                    "peak_rss_mb": rss, "runs": rows})
            echo(f"| {name} | {res} | {spp} | " + " | ".join(f"{t[s]:.2f}" for s in STAGES) +
                 f" | {rbp:.2f} | {msps:.1f} | {msps / k['numpy_msps']:.0f} | {rss:.0f} |")
    return result


def main(argv: list[str]) -> None:
    if argv[0] == "bake":
        print(json.dumps(_child_bake(argv[1], int(argv[2]), int(argv[3]), argv[4])))
    elif argv[0] == "unwrap":
        print(json.dumps(_child_unwrap(argv[1], argv[2], int(argv[3]), int(argv[4]), int(argv[5]))))
    elif argv[0] == "kernel":
        print(json.dumps(_child_kernel(argv[1], int(argv[2]), int(argv[3]), int(argv[4]))))


if __name__ == "__main__":
    main(sys.argv[1:])
