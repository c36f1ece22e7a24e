"""Normal maps across UV seams: decode each bake's normal map as a glTF viewer does (tests/normals.py:
the GLB's bytes, the exported TANGENT, B = cross(N, T) w) on both sides of every smooth seam edge and
print the angle between the two sides' object-space normals (median, 95th percentile, max over seeds
of the random points) and the map's mean tilt. Meshes: Spot and the Stanford bunny of ../shared (when
present) and a generated smooth torus.

    python benchmarks/normal_seams.py [RESOLUTION] [SAMPLES] [--sigma S] [--no-fade]

`--sigma 0` bakes without the relief's band limit (bake.texture.pbr.RELIEF_SIGMA), `--no-fade` without
the relief's fade on faces turned against their vertex normals (pbr.relief_weights): the before figures.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from normals import seam_angles  # noqa: E402  (tests/normals.py: the independent decoder)

import bake.texture.pbr as pbr  # noqa: E402
from bake.options import BakeOptions  # noqa: E402
from bake.pipeline import bake_file  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "meshes"


def meshes(folder: Path) -> dict[str, Path]:
    torus = folder / "torus.obj"
    trimesh.creation.torus(1.0, 0.35, major_sections=96, minor_sections=48).export(torus)
    out = {name: SHARED / file for name, file in (("spot", "spot.obj"), ("bunny", "stanford-bunny.obj"))
           if (SHARED / file).exists()}
    return {**out, "torus": torus}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("resolution", nargs="?", type=int, default=1024)
    ap.add_argument("samples", nargs="?", type=int, default=16)
    ap.add_argument("--sigma", type=float, default=None, help="RELIEF_SIGMA for this run (0: no band limit)")
    ap.add_argument("--no-fade", action="store_true", help="keep the relief on faces turned against their normals")
    a = ap.parse_args()
    if a.sigma is not None:
        pbr.RELIEF_SIGMA = a.sigma
    if a.no_fade:                                        # the weights' ramp past any angle a face can make
        pbr.FOLD_START, pbr.FOLD_END = 180.0, 181.0
    print(f"{a.resolution}^2 / {a.samples} samples, relief sigma {pbr.RELIEF_SIGMA} texels")
    print(f"{'mesh':8s} {'seams':>6s} {'median':>7s} {'p95':>6s} {'max':>6s} {'tilt':>6s}  (degrees; "
          "max over seeds 0-3)")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in meshes(Path(tmp)).items():
            out = Path(tmp) / f"{name}.glb"
            bake_file(path, out, BakeOptions(resolution=a.resolution, samples=a.samples))
            runs = [seam_angles(out, seed=s) for s in range(4)]
            ang = np.concatenate([r[0] for r in runs])
            print(f"{name:8s} {len(runs[0][0]) // 8:6d} {np.median(ang):7.2f} {np.percentile(ang, 95):6.2f} "
                  f"{max(r[0].max() for r in runs):6.2f} {runs[0][1].mean():6.2f}", flush=True)


if __name__ == "__main__":
    main()
