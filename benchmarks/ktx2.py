"""KTX2 against PNG: the vase baked with default settings as png and as ktx2, per texture the file
sizes, the KTX2 decoded by the Basis Universal transcoder that three.js ships against its PNG
fallback (PSNR), the GPU memory of every mip level as RGBA8 and transcoded (BC7, BC1), and the
whole bake's wall time and peak RSS, each the median of REPEATS runs alternated (docs/pbr.md#ktx2).

    python benchmarks/ktx2.py [-r 2048] [REPEATS]      # needs `npm ci` in tests/js (the transcoder)
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DECODE = ROOT / "tests" / "js" / "ktx2_decode.mjs"


def bake(tf: str, out: Path, resolution: int) -> tuple[float, float, dict]:
    """(wall s, peak RSS MB, summary timings) of one bake in its own process."""
    cmd = ["/usr/bin/time", "-f", "%e %M", sys.executable, "-m", "bake", str(ROOT / "examples" / "vase.obj"),
           "-o", str(out), "-r", str(resolution), "--texture-format", tf, "--json", "-q"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=out.parent)
    wall, rss = proc.stderr.strip().splitlines()[-1].split()
    return float(wall), float(rss) / 1024, json.loads(proc.stdout)["timings"]


def textures(path: Path, tmp: Path) -> list[dict]:
    """Per texture of a KTX2 GLB: PNG and KTX2 bytes, the decoded KTX2's PSNR against the PNG, GPU bytes."""
    from bake.mesh.gltf import read_doc  # lazy: after the argument parsing (a --help needs no numba)
    doc, binary = read_doc(path)

    def view(image):
        v = doc["bufferViews"][image["bufferView"]]
        return bytes(binary[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]])

    names = {doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"]: "base colour",
             doc["materials"][0]["pbrMetallicRoughness"]["metallicRoughnessTexture"]["index"]: "roughness",
             doc["materials"][0]["normalTexture"]["index"]: "normal"}
    rows = []
    for t, tex in enumerate(doc["textures"]):
        png, ktx2 = view(doc["images"][tex["source"]]), view(doc["images"][tex["extensions"]["KHR_texture_basisu"]["source"]])
        (tmp / f"{t}.ktx2").write_bytes(ktx2)
        out = subprocess.run(["node", str(DECODE), str(tmp / f"{t}.ktx2"), str(tmp / f"{t}")], capture_output=True,
                             text=True, check=True, cwd=DECODE.parent)
        info = json.loads(out.stdout)
        w, h = info["sizes"][0]
        got = np.fromfile(tmp / f"{t}.0.rgba", np.uint8).reshape(h, w, 4)[..., :3].astype(float)
        want = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float)
        ch = slice(1, 2) if names.get(t) == "roughness" else slice(0, 3)   # metallicRoughness: G is roughness
        mse = float(np.mean((got[..., ch] - want[..., ch]) ** 2))
        rows.append({"texture": names.get(t, str(t)), "png_mb": len(png) / 1e6, "ktx2_mb": len(ktx2) / 1e6,
                     "psnr_db": 10 * np.log10(255.0 ** 2 / mse) if mse > 0 else float("inf"),
                     "rgba8_mb": info["gpu_bytes"]["rgba8"] / 1e6, "bc7_mb": info["gpu_bytes"]["bc7"] / 1e6,
                     "bc1_mb": info["gpu_bytes"]["bc1"] / 1e6, "uastc": info["uastc"]})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("repeats", nargs="?", type=int, default=3)
    ap.add_argument("-r", "--resolution", type=int, default=2048)
    args = ap.parse_args()
    runs = {"png": [], "ktx2": []}
    with tempfile.TemporaryDirectory(prefix="woodbake-ktx2-bench-") as tmp:
        tmp = Path(tmp)
        for _ in range(args.repeats):
            for tf in runs:
                runs[tf].append(bake(tf, tmp / f"vase_{tf}.glb", args.resolution))
        rows = textures(tmp / "vase_ktx2.glb", tmp)
        sizes = {tf: (tmp / f"vase_{tf}.glb").stat().st_size / 1e6 for tf in runs}
    print(f"vase, {args.resolution}², default maps; medians of {args.repeats} alternated runs")
    for tf, rs in runs.items():
        print(f"  {tf:5s} wall {statistics.median(r[0] for r in rs):6.2f} s  export "
              f"{statistics.median(r[2]['export_s'] for r in rs):6.2f} s  peak RSS "
              f"{statistics.median(r[1] for r in rs):5.0f} MB  GLB {sizes[tf]:.2f} MB")
    print(f"  {'texture':12s} {'PNG MB':>7s} {'KTX2 MB':>8s} {'PSNR dB':>8s} {'RGBA8 MB':>9s} {'BC7 MB':>7s} {'BC1 MB':>7s}")
    for r in rows:
        print(f"  {r['texture']:12s} {r['png_mb']:7.2f} {r['ktx2_mb']:8.2f} {r['psnr_db']:8.1f} {r['rgba8_mb']:9.1f} "
              f"{r['bc7_mb']:7.1f} {r['bc1_mb']:7.1f}")
    gpu = sum(r["bc7_mb"] if r["uastc"] else r["bc1_mb"] for r in rows)
    rgba = sum(r["rgba8_mb"] for r in rows)
    print(f"  GPU memory: {gpu:.1f} MB (UASTC as BC7, ETC1S as BC1) against {rgba:.1f} MB RGBA8: {gpu / rgba:.2f}")


if __name__ == "__main__":
    main()
