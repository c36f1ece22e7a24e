"""The warm floor: whole-process wall time of the smallest bake, and where it goes.

    python benchmarks/floor.py [--runs 7] [--extra "--maps base"] [--against CHECKOUT] [MESH]

Default MESH is examples/box.obj; each run is `python -m bake MESH -r 256 --samples 1 -q -o OUT` (plus
EXTRA) in a fresh process with a warm numba cache (one unmeasured run first). Prints the median wall and
CPU (user + sys) seconds of the plain runs, then the median of instrumented runs split into phases:

    interpreter   `python -c pass` (the interpreter and site start-up alone)
    imports       `import bake.app.cli` (bake and what it imports at module level)
    kernel load   numba loading compiled kernels from its cache (every load_overload; the first one
                  also sets up numba's CPU target)
    stages        the bake's own --json timings (total_s) less the kernel loads inside them
    rest          process wall minus all of the above (click, exit, the unwrap's packing child ...)

The load average and whether Python may write bytecode (PYTHONDONTWRITEBYTECODE: without .pyc files
every bake module is compiled from source on each start) are printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import json, sys, time
t0 = time.perf_counter()
import bake.app.cli as cli
t1 = time.perf_counter()
import numba.core.caching as caching
loads = []
_orig = caching.Cache.load_overload
def _timed(self, *a, **k):
    s = time.perf_counter()
    try:
        return _orig(self, *a, **k)
    finally:
        loads.append(time.perf_counter() - s)
caching.Cache.load_overload = _timed
import io, contextlib
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        cli.main(sys.argv[1:])
    except SystemExit:
        pass
t2 = time.perf_counter()
summary = json.loads(out.getvalue())
print(json.dumps({"imports": t1 - t0, "run": t2 - t1, "loads": loads, "timings": summary["timings"]}))
"""


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(cmd, env, cwd) -> tuple[float, float, subprocess.CompletedProcess]:
    c0, t0 = _cpu_children(), time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    if p.returncode != 0:
        sys.exit(f"floor: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return wall, cpu, p


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="?", default="examples/box.obj")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--extra", default="", help="more woodbake arguments, one string (e.g. \"--maps base\")")
    ap.add_argument("--against", metavar="CHECKOUT", help="another checkout (e.g. a git worktree of an older "
                    "commit): its plain runs alternate with this one's; both medians and their ratio are printed")
    ns = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    other = dict(os.environ, PYTHONPATH=str(Path(ns.against).resolve())) if ns.against else None
    with tempfile.TemporaryDirectory() as tmp:
        # run from the temporary folder: `python -m bake` puts the working folder first on sys.path,
        # so from a checkout it would import that checkout whatever PYTHONPATH says
        mesh = str((ROOT / ns.mesh) if not Path(ns.mesh).is_absolute() else Path(ns.mesh))
        args = [mesh, "-r", "256", "--samples", "1", "-q", "-o", str(Path(tmp) / "floor.glb"),
                *shlex.split(ns.extra)]
        plain = [sys.executable, "-m", "bake", *args]
        probe = [sys.executable, "-c", PROBE, *args, "--json"]
        _timed(plain, env, tmp)                                     # warm: compile or load once, unmeasured
        if other is not None:
            _timed(plain, other, tmp)
        walls, cpus, phases, against = [], [], [], []
        for _ in range(ns.runs):                               # plain and instrumented runs alternate
            w, c, _p = _timed(plain, env, tmp)
            walls.append(w)
            cpus.append(c)
            if other is not None:
                against.append(_timed(plain, other, tmp)[0])
            wi, _c, p = _timed(probe, env, tmp)
            interp, _c2, _p2 = _timed([sys.executable, "-c", "pass"], env, tmp)
            got = json.loads(p.stdout.strip().splitlines()[-1])
            kernel = sum(got["loads"])
            stages = got["timings"]["total_s"] - kernel
            phases.append({"interpreter": interp, "imports": got["imports"], "kernel load": kernel,
                           "stages": stages, "rest": wi - interp - got["imports"] - kernel - stages,
                           "process": wi, "kernels": len(got["loads"]),
                           **{k: v for k, v in got["timings"].items() if k != "total_s"}})
    load = os.getloadavg()
    med = {k: statistics.median(p[k] for p in phases) for k in phases[0]}
    shown = ["woodbake", ns.mesh, *args[1:]]
    shown[shown.index("-o") + 1] = "OUT"
    print(f"warm floor: {' '.join(shown)}")
    print(f"  {ns.runs} runs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs, "
          f"bytecode cache {'off (PYTHONDONTWRITEBYTECODE)' if os.environ.get('PYTHONDONTWRITEBYTECODE') else 'on'}")
    print(f"  wall median {statistics.median(walls):.3f} s (min {min(walls):.3f}), "
          f"CPU median {statistics.median(cpus):.3f} s")
    if against:
        print(f"  against {ns.against}: wall median {statistics.median(against):.3f} s (min {min(against):.3f}), "
              f"ratio of medians {statistics.median(walls) / statistics.median(against):.3f}")
    print(f"  instrumented process median {med['process']:.3f} s:")
    for k in ("interpreter", "imports", "kernel load", "stages", "rest"):
        extra = f" ({int(med['kernels'])} kernels)" if k == "kernel load" else ""
        print(f"    {k:<12} {med[k]:.3f} s{extra}")
    print("  stages (--json timings, kernel loads included): " + ", ".join(
        f"{k[:-2]} {med[k]:.3f}" for k in ("load_s", "specimen_s", "repair_s", "unwrap_s", "raster_s", "bake_s",
                                            "pad_s", "encode_s", "export_s")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
