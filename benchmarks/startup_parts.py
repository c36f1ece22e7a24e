"""The small start-up items, each timed in fresh processes (median of --runs):

    python benchmarks/startup_parts.py [--runs 5]

- specimen: the kernels' four-channel specimen of the default specimen built in memory
  (`pbr.prepare_pbr_specimen(pixels, cached_latewood(pixels))`, what every bake did) against
  `specimen.library.cached_prepared` (mapped from the cache; the content hash included);
- numba: numba's scan of the installed packages for extensions (`entrypoints.init_all`) and the
  import of cffi its typing registry makes, which the woodbake program skips (app.startup.light_numba_start);
- deflate: the PNG deflate of a baked 2048² colour texture (examples/vase.obj, 1 sample) on one
  thread, zlib at level 6 against ISA-L at level 2 (bake.export.png.codec), with the sizes.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SPECIMEN = r"""
import json, time
from bake.specimen import library as sp
from bake.texture.pbr import prepare_pbr_specimen
s = sp.load(None)
t0 = time.perf_counter(); a = prepare_pbr_specimen(s.pixels, sp.cached_latewood(s.pixels)); t1 = time.perf_counter()
del a
b = sp.cached_prepared(s.pixels); t2 = time.perf_counter()
print(json.dumps({"built": t1 - t0, "mapped": t2 - t1}))
"""

NUMBA = r"""
import json, time
import numba
from numba.core import entrypoints
t0 = time.perf_counter(); entrypoints.init_all(); t1 = time.perf_counter()
try:
    import cffi
    cffi.FFI()
except ImportError:
    pass
t2 = time.perf_counter()
print(json.dumps({"extension scan": t1 - t0, "cffi import": t2 - t1}))
"""

DEFLATE = r"""
import json, sys, time, zlib
import numpy as np
from PIL import Image
from bake.export.png import _filtered, codec
img = np.asarray(Image.open(sys.argv[1]).convert("RGB"))
raw = _filtered(img.reshape(img.shape[0], -1)).tobytes()
out = {}
for name, (lib, level) in (("zlib 6", codec(prefer_isal=False)), ("isal 2", codec())):
    t = time.perf_counter(); n = len(lib.compress(raw, level)); out[name] = time.perf_counter() - t
    out[name + " MB"] = n / 1e6
print(json.dumps(out))
"""


def _run(code: str, *args: str) -> dict:
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=tempfile.gettempdir())
    if p.returncode != 0:
        sys.exit(p.stderr.strip()[-400:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ns = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "bake", str(ROOT / "examples" / "vase.obj"), "-o", f"{tmp}/v.obj",
                        "-r", "2048", "--samples", "1", "--maps", "base", "-q"], check=True, cwd=tmp)
        _run(SPECIMEN)                                   # fills the caches once
        for title, code, args in (("specimen", SPECIMEN, ()), ("numba", NUMBA, ()),
                                  ("deflate (one thread)", DEFLATE, (f"{tmp}/v.png",))):
            got = [_run(code, *args) for _ in range(ns.runs)]
            parts = ", ".join(f"{k} {statistics.median(g[k] for g in got) * (1 if k.endswith('MB') else 1000):.1f}"
                              f"{'' if k.endswith('MB') else ' ms'}" for k in got[0])
            print(f"{title}: {parts}  (median of {ns.runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
