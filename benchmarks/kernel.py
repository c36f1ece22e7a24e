"""The bake stage's time on one mesh for the four kinds of bake (point samples or --filter box, colour
alone or the default PBR maps), alternated with another checkout when asked.

    python benchmarks/kernel.py [--repeats 3] [--res 2048] [--samples 16] [--against CHECKOUT]

Bakes the generated 20k-face icosphere of `woodbake bench` in-process (one warm-up bake per kind, then
`--repeats` more) and prints the median of the summary's bake_s (the kernel pass with its set-up: the
PBR frames and relief, the prefilter's tables) and the samples evaluated per second of it. With
`--against` (a git worktree of another commit: `git worktree add /tmp/old COMMIT`) each round runs
that checkout and this one in turn, in fresh processes, and the ratios are printed: the machine's
noise then falls on both alike.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

KINDS = {"point, colour": dict(filter="none", maps="base"), "box, colour": dict(filter="box", maps="base"),
         "point, PBR": dict(filter="none"), "box, PBR (default)": dict()}


def _one_round(res: int, samples: int, repeats: int) -> dict:
    """This process's bakes: {kind: [bake_s...]}, and the samples evaluated per kind."""
    from bake.app.bench import make_mesh
    from bake.options import BakeOptions
    from bake.pipeline import bake_file
    folder = Path(tempfile.mkdtemp(prefix="woodbake-kernel-"))
    mesh = make_mesh("20k", folder)
    out = {}
    for kind, kw in KINDS.items():
        times = []
        for _ in range(repeats + 1):
            s = bake_file(str(mesh), str(folder / "out.glb"), BakeOptions(resolution=res, samples=samples, **kw))
            times.append(s["timings"]["bake_s"])
        out[kind] = {"bake_s": times[1:], "samples": s["samples_evaluated"]}
    return out


def _spawn(root: str, res: int, samples: int, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": root}
    proc = subprocess.run([sys.executable, __file__, "--child", "--res", str(res), "--samples", str(samples),
                           "--repeats", str(repeats)], capture_output=True, text=True, env=env, cwd=root)
    if proc.returncode != 0:
        raise SystemExit(f"benchmarks/kernel.py: the bake in {root} failed: {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--res", type=int, default=2048)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--against", help="another checkout (a git worktree) to alternate with")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(_one_round(a.res, a.samples, 1)))
        return
    here = str(Path(__file__).resolve().parents[1])
    sides = {"this": here} if not a.against else {"other": str(Path(a.against).resolve()), "this": here}
    runs: dict = {side: {kind: [] for kind in KINDS} for side in sides}
    samples = {}
    for _ in range(a.repeats):
        for side, root in sides.items():
            for kind, r in _spawn(root, a.res, a.samples, 1).items():
                runs[side][kind] += r["bake_s"]
                samples[kind] = r["samples"]
    print(f"20k-face icosphere, {a.res}²/{a.samples}, bake_s medians of {a.repeats} "
          f"({'alternated with ' + sides['other'] if a.against else 'this checkout'})")
    base = {side: statistics.median(runs[side]["point, colour"]) for side in sides}
    for kind in KINDS:
        cells = []
        for side in sides:
            t = statistics.median(runs[side][kind])
            cells.append(f"{side} {t:.3f} s ({samples[kind] / t / 1e6:.1f} M samples/s, {t / base[side]:.2f}x point colour)")
        if a.against:
            cells.append(f"this / other {statistics.median(runs['this'][kind]) / statistics.median(runs['other'][kind]):.2f}")
        print(f"  {kind:20s} " + "; ".join(cells))


if __name__ == "__main__":
    main()
