"""Area-sampling benchmark: N x N supersamples with and without the specimen prefilter,
against a brute-force reference (32 x 32 point samples per texel, no prefilter).

Cases (synthetic, built in a temp folder): a 2 x 2 flat quad with its own UVs and a generated
specimen, placed so a texel covers `px_per_texel` specimen px.

- ``endgrain``: the quad is a cross-section through the pith (rings are circles; r = 0 inside;
  the perturbation bends the rings), the hardest case for the footprint.
- ``flatsawn``: the quad is a board cut off the axis and tilted (cathedral arches; anisotropic
  footprints).

Each is run with fine rings (2-3 px apart: aliasing) and broad rings (24-36 px apart: no
aliasing). PSNR is of the 8-bit sRGB texture over covered texels, against the reference.

    python benchmarks/aliasing.py                 # full table + timing (resolution 128)
    python benchmarks/aliasing.py --quick         # resolution 64, fewer repeats
    python benchmarks/aliasing.py --picture docs/area_sampling.png
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bake.mesh import load as mesh_mod  # noqa: E402
from bake.colour import linear_to_srgb  # noqa: E402
from bake.pipeline import bake_mesh  # noqa: E402
from bake.options import BakeOptions
from bake.wood.prefilter import DEFAULT_FILTER, FILTERS  # noqa: E402

QUAD_UNITS = 2.0        # the quad is 2 x 2 mesh units
REFERENCE_SAMPLES = 1024


def ring_specimen(path: Path, width: int, height: int, period: tuple[float, float], seed: int = 8) -> Path:
    """A radial specimen (sRGB PNG) with rings whose spacing runs from period[0] px at the pith to
    period[1] px at the bark, sharp latewood, a wobble along v and fine pore noise; the two halves
    differ in tint, so the eq. 3 blend matters."""
    from PIL import Image

    rng = np.random.default_rng(seed)
    uc = width / 2.0
    u = (np.arange(width) + 0.5)[None, :]
    v = (np.arange(height) + 0.5)[:, None]
    rho = np.abs(u - uc) + 1.5 * np.sin(2 * np.pi * v / 157.0) + 0.8 * np.sin(2 * np.pi * v / 41.0 + 1.0)
    rho = np.maximum(rho, 0.0)
    p0, p1 = period
    k = (p1 - p0) / uc                                   # period(rho) = p0 + k rho
    phase = np.log1p(k * rho / p0) / k if k > 0 else rho / p0   # integral of d rho / period
    late = (0.5 + 0.5 * np.cos(2 * np.pi * phase)) ** 3
    side = (u > uc).astype(float)
    base = np.stack([0.78 - 0.05 * side + 0 * v, 0.58 + 0 * u + 0 * v, 0.36 + 0.05 * side + 0 * v], axis=-1)
    dark = np.array([0.42, 0.25, 0.12])
    img = base * (1 - late[..., None]) + dark * late[..., None]
    img = img + rng.normal(0.0, 0.02, img.shape[:2])[..., None]
    img = np.clip(img, 0, 1)[::-1]                       # row 0 = top of the image
    Image.fromarray(np.round(img * 255).astype(np.uint8), "RGB").save(path)
    return path


def quad_obj(path: Path, plane: str) -> Path:
    """A 2 x 2 quad with UVs: plane "xy" (normal z) or "xz" (normal y), split into 8 triangles."""
    n = 3
    t = np.linspace(-1.0, 1.0, n)
    vs, vts, fs = [], [], []
    for j in range(n):
        for i in range(n):
            a, b = t[i], t[j]
            vs.append((a, b, 0.0) if plane == "xy" else (a, 0.0, b))
            vts.append(((a + 1) / 2, (b + 1) / 2))
    for j in range(n - 1):
        for i in range(n - 1):
            k = j * n + i + 1
            fs += [(k, k + 1, k + n + 1), (k, k + n + 1, k + n)]
    lines = [f"v {x} {y} {z}" for x, y, z in vs] + [f"vt {a} {b}" for a, b in vts]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in fs]
    path.write_text("\n".join(lines) + "\n")
    return path


CASES = {
    # name: (quad plane, placement)
    "endgrain": ("xy", dict(axis="z")),
    "flatsawn": ("xz", dict(axis="z", offset=(0.35, 0.55), tilt=25.0, spin=10.0)),
}
CONTENT = {"aliasing": (2.0, 3.0), "smooth": (24.0, 36.0)}


class Case:
    """One geometry + specimen + resolution; bakes with any samples / filter; caches the mesh."""

    def __init__(self, folder: Path, geometry: str, content: str, resolution: int, px_per_texel: float = 8.0):
        plane, placement = CASES[geometry]
        self.name = f"{geometry}/{content}"
        self.resolution = resolution
        s = px_per_texel * resolution / QUAD_UNITS               # specimen px per mesh unit
        reach = QUAD_UNITS * s * (math.sqrt(2) / 2 + 0.6)        # radius the quad (plus offset) reaches
        width = int(math.ceil(2 * reach / 16) * 16)
        # end grain sits at z = 0 (v = h_s / 2): a short specimen is enough there
        height = 64 if plane == "xy" else int(math.ceil((QUAD_UNITS * s * 1.1 + 16) / 16) * 16)
        tag = f"{geometry}_{content}_{resolution}"
        self.specimen = ring_specimen(folder / f"{tag}.png", width, height, CONTENT[content])
        self.mesh_path = quad_obj(folder / f"{tag}.obj", plane)
        self.mesh = mesh_mod.load(self.mesh_path)
        self.base = dict(specimen=str(self.specimen), specimen_width=width / s, resolution=resolution,
                         uv="auto", padding=2, mode="perturbed", **placement)

    def bake(self, samples: int, filt: str):
        """(texture uint8 sRGB, mask, bake seconds)."""
        opts = BakeOptions(samples=samples, filter=filt, **self.base)
        res = bake_mesh(self.mesh, opts, ".obj")
        return res.texture, res.mask, res.summary["timings"]["bake_s"]


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    d = a[mask].astype(np.float64) - b[mask].astype(np.float64)
    mse = float(np.mean(d * d))
    return float("inf") if mse == 0 else 10 * math.log10(255.0 ** 2 / mse)


def rms(a, b, mask) -> float:
    d = a[mask].astype(np.float64) - b[mask].astype(np.float64)
    return float(np.sqrt(np.mean(d * d)))


def measure(case: Case, samples=(1, 4, 16, 64), filters=None) -> dict:
    """PSNR / RMS (8-bit sRGB, covered texels) against the reference for each samples x filter."""
    filters = filters or FILTERS
    ref, mask, _ = case.bake(REFERENCE_SAMPLES, "none")
    covered = mask == 1
    out = {"case": case.name, "resolution": case.resolution, "psnr": {}, "rms": {}}
    for f in filters:
        out["psnr"][f] = {}
        out["rms"][f] = {}
        for n in samples:
            tex, m, _ = case.bake(n, f)
            out["psnr"][f][n] = round(psnr(tex, ref, covered), 2)
            out["rms"][f][n] = round(rms(tex, ref, covered), 3)
    return out


def timing(case: Case, filters, repeats: int = 5, samples: int = 16) -> dict:
    """Median bake seconds (bake_s: prefilter build + kernel) per filter at `samples`, repeats
    interleaved so every filter sees the same machine load; ratios to `none`."""
    times = {f: [] for f in filters}
    for _ in range(repeats):
        for f in filters:
            times[f].append(case.bake(samples, f)[2])
    med = {f: statistics.median(v) for f, v in times.items()}
    return {"case": case.name, "resolution": case.resolution, "samples": samples, "time_s": med,
            "ratio": {f: round(med[f] / med["none"], 3) for f in filters}}


def picture(path: Path, resolution: int = 128) -> Path:
    """The aliasing end-grain case: plain 16 samples | default prefilter 16 samples | reference."""
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        case = Case(Path(tmp), "endgrain", "aliasing", resolution)
        plain = case.bake(16, "none")[0]
        filt = case.bake(16, DEFAULT_FILTER)[0]
        ref = case.bake(REFERENCE_SAMPLES, "none")[0]
    gap = np.full((resolution, 4, 3), 255, np.uint8)
    row = np.concatenate([plain, gap, filt, gap, ref], axis=1)
    big = Image.fromarray(row).resize((row.shape[1] * 2, row.shape[0] * 2), Image.NEAREST)
    path.parent.mkdir(parents=True, exist_ok=True)
    big.save(path, optimize=True)
    return path


def table(results: list[dict]) -> str:
    lines = []
    for r in results:
        filters = list(r["psnr"])
        lines.append(f"\n{r['case']} (resolution {r['resolution']}, PSNR dB vs 32x32 reference)")
        lines.append("samples | " + " | ".join(f"{f:>9}" for f in filters))
        for n in r["psnr"][filters[0]]:
            lines.append(f"{n:>7} | " + " | ".join(f"{r['psnr'][f][n]:9.2f}" for f in filters))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="resolution 64, 3 timing repeats")
    ap.add_argument("--resolution", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--filters", default=",".join(FILTERS))
    ap.add_argument("--cases", default="endgrain/aliasing,endgrain/smooth,flatsawn/aliasing,flatsawn/smooth")
    ap.add_argument("--time-resolution", type=int, default=None,
                    help="resolution of the timing bakes (the aliasing cases, 8 specimen px per texel)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--picture", type=Path, default=None, help="write the README picture here and stop")
    args = ap.parse_args(argv)
    if args.picture:
        print(picture(args.picture))
        return 0
    res = args.resolution or (64 if args.quick else 128)
    repeats = args.repeats or (3 if args.quick else 7)
    filters = args.filters.split(",")
    if "none" not in filters:
        filters.insert(0, "none")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        Case(Path(tmp), "endgrain", "smooth", 16).bake(16, filters[-1])   # compile outside the timings
        for name in args.cases.split(","):
            geometry, content = name.split("/")
            results.append(measure(Case(Path(tmp), geometry, content, res), filters=filters))
            if not args.json:
                print(table(results[-1:]), flush=True)
        tres = args.time_resolution or (256 if args.quick else 512)
        t = []
        for geometry in ("endgrain", "flatsawn"):
            t.append(timing(Case(Path(tmp), geometry, "aliasing", tres), filters, repeats))
            if not args.json:
                print(f"\nbake time at 16 samples, {geometry}/aliasing at {tres}^2 (median of {repeats}, "
                      "ratio to none): " + ", ".join(f"{f} {t[-1]['time_s'][f]:.3f} s ({t[-1]['ratio'][f]:.2f}x)"
                                                    for f in filters), flush=True)
    if args.json:
        print(json.dumps({"quality": results, "timing": t}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
