"""Batch throughput: the local engine (--jobs 2) against Dask LocalClusters of 1 and 2 workers.

    PYTHONPATH=. python benchmarks/dask_batch.py [--copies 2] [-r 256] [--samples 4] [--json out.json]

Bakes the example meshes (and ../shared/data/meshes' spot, Duck, teapot, suzanne when present),
each `--copies` times under different names, once per engine, and prints assets per minute (with
and without the engine's start-up: pool spawn or cluster start) and the Dask engine's per-asset
overhead: (wall - start-up - sum of the assets' bake seconds / workers) / assets, i.e. what
transfer, scheduling and result handling add to each asset. Run it once first (or any bake) so the
numba kernels are compiled and cached; every run then loads them from the cache.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bake import BakeOptions

from bake import bake_batch  # noqa: E402
from bake.app.dask import asset_payload  # noqa: E402


def inputs(folder: Path, copies: int) -> list[Path]:
    src = [ROOT / "examples" / n for n in ("box.obj", "sphere.obj", "torus.obj", "vase.obj")]
    shared = ROOT.parent / "shared" / "data" / "meshes"
    src += [p for p in (shared / n for n in ("spot.obj", "Duck.glb", "teapot.obj", "suzanne.obj")) if p.exists()]
    out = []
    for k in range(copies):
        for p in src:
            q = folder / f"{p.stem}_{k}{p.suffix}"
            shutil.copy(p, q)
            out.append(q)
    return out


def run(name: str, files, out: Path, opts, **kw) -> dict:
    t0 = time.perf_counter()
    rep = bake_batch(files, out, opts, **kw)
    wall = time.perf_counter() - t0
    n = len(files)
    assert rep["totals"]["baked"] == n, [a["error"] for a in rep["assets"] if a["error"]]
    startup = rep.get("startup_s") or 0.0
    bake_s = sum(a["seconds"] for a in rep["assets"])
    slots = rep["jobs"]
    row = {"engine": name, "assets": n, "wall_s": round(wall, 2), "startup_s": round(startup, 2),
           "asset_s_mean": round(bake_s / n, 3),
           "assets_per_min": round(60 * n / wall, 1),
           "assets_per_min_warm": round(60 * n / max(wall - startup, 1e-9), 1),
           "overhead_per_asset_s": round((wall - startup - bake_s / slots) / n, 3)}
    print(f"{name:22s} {n} assets  wall {wall:6.1f} s  start-up {startup:4.1f} s  "
          f"mean asset {row['asset_s_mean']:.2f} s  {row['assets_per_min']:6.1f} assets/min "
          f"({row['assets_per_min_warm']:.1f} without start-up)  overhead/asset {row['overhead_per_asset_s']:+.3f} s",
          flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=2)
    ap.add_argument("-r", "--resolution", type=int, default=256)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    opts = BakeOptions(resolution=a.resolution, samples=a.samples, random_placement=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        files = inputs(tmp / "in", a.copies)
        payload = sum(sum(len(b) for b in asset_payload(str(f))["files"].values()) for f in files) / len(files)
        print(f"{len(files)} assets, {a.resolution}², {a.samples} samples/texel, mean payload {payload / 1e3:.0f} kB")
        bake_batch(files[:1], tmp / "warm", opts, jobs=1)   # compile or load the kernels once
        rows = [run("local --jobs 2", files, tmp / "l2", opts, jobs=2),
                run("dask LocalCluster 1", files, tmp / "d1", opts, engine="dask", jobs=1),
                run("dask LocalCluster 2", files, tmp / "d2", opts, engine="dask", jobs=2)]
        for d in ("d1", "d2"):
            for p in (tmp / "l2").glob("*.glb"):
                assert (tmp / d / p.name).read_bytes() == p.read_bytes(), (d, p.name)
        print("outputs byte-identical across engines")
    if a.json:
        a.json.write_text(json.dumps({"assets": len(files), "resolution": a.resolution, "samples": a.samples,
                                      "payload_bytes_mean": payload, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
