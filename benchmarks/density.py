"""`--texel-density` over a small asset library: a cup, a chair, a 20 m beam and a 40 m one, each
baked by `woodbake` in a fresh process, the density read back from the output GLB (UV area x texture
size against the triangles' area in metres, per material: one per atlas) and the summary's figures.

    python benchmarks/density.py [--rho 512] [--samples 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import io
import json
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
TYPES = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def assets(folder: Path) -> dict[str, Path]:
    """The library, made here: (name -> GLB path)."""
    chair = trimesh.load(ROOT / "examples" / "chair.obj", force="mesh")
    chair.apply_scale(1.0 / chair.extents.max())
    made = {"cup 0.3 m": trimesh.creation.cylinder(radius=0.06, height=0.3, sections=48),
            "chair 1 m": chair,
            "beam 20 x 0.2 x 0.3 m": trimesh.creation.box((20.0, 0.2, 0.3)),
            "beam 40 x 0.4 x 0.6 m": trimesh.creation.box((40.0, 0.4, 0.6))}
    out = {}
    for i, (name, mesh) in enumerate(made.items()):
        out[name] = folder / f"asset{i}.glb"
        mesh.export(out[name])
    return out


def read_back(path: Path) -> list[tuple[int, float]]:
    """Per material of a GLB: (texture side, area-weighted mean px per metre of its primitives)."""
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    binary = data[20 + n + 8:]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        k = WIDTH[a["type"]]
        arr = np.frombuffer(binary, TYPES[a["componentType"]], count=a["count"] * k,
                            offset=v.get("byteOffset", 0) + a.get("byteOffset", 0))
        return arr.reshape(a["count"], k).astype(np.float64) if k > 1 else arr.astype(np.int64)

    sums: dict[int, list[float]] = {}
    for mesh in doc["meshes"]:
        for p in mesh["primitives"]:
            pos, uv = accessor(p["attributes"]["POSITION"]), accessor(p["attributes"]["TEXCOORD_0"])
            tri = accessor(p["indices"]).reshape(-1, 3)
            a3 = 0.5 * np.linalg.norm(np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]]), axis=1)
            t = uv[tri]
            e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
            a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
            ok = a3 > 0
            s = sums.setdefault(p["material"], [0.0, 0.0])
            s[0] += float(np.sum(a3[ok] * np.sqrt(a2[ok] / a3[ok])))
            s[1] += float(a3[ok].sum())
    out = []
    for m, (num, den) in sorted(sums.items()):
        tex = doc["materials"][m]["pbrMetallicRoughness"]["baseColorTexture"]["index"]
        view = doc["bufferViews"][doc["images"][doc["textures"][tex]["source"]]["bufferView"]]
        start = view.get("byteOffset", 0)
        side = Image.open(io.BytesIO(binary[start:start + view["byteLength"]])).size[0]
        out.append((side, side * num / den))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rho", type=float, default=512.0, help="--texel-density, px per metre")
    ap.add_argument("--samples", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="keep the outputs here")
    args = ap.parse_args()
    folder = args.out or Path(tempfile.mkdtemp(prefix="woodbake-density-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"--texel-density {args.rho:g} --samples {args.samples}, default --max-resolution (4096)")
    print("| asset | surface | textures | mean density, read back (per texture) | summary min / p5 / mean | wall s |")
    print("|---|---|---|---|---|---|")
    for name, src in assets(folder).items():
        out = src.with_name(src.stem + "_wood.glb")
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "bake", str(src), "-o", str(out), "--texel-density", str(args.rho),
                            "--samples", str(args.samples), "--json", "-q"], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            print(f"| {name} | failed: {r.stderr.strip()} |")
            continue
        s = json.loads(r.stdout)
        area = float(trimesh.load(src, force="mesh").area)
        pages = read_back(out)
        per = ", ".join(f"{d:.1f}" for _, d in pages)
        td = s["texel_density"]
        print(f"| {name} | {area:.3g} m² | {len(pages)} × {pages[0][0]}² | {per} | "
              f"{td['min']:.1f} / {td['p5']:.1f} / {td['mean']:.1f} | {wall:.1f} |")


if __name__ == "__main__":
    main()
