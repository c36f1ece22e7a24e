"""Where a cold first bake's compile time goes: numba's compile CPU per jitted function.

    python benchmarks/compile_time.py [MESH]        # default examples/vase.obj, default options

Runs one bake in this process with numba's on-disk cache off (WOODBAKE_NUMBA_CACHE=off, so every
kernel compiles) and prints the process CPU of the bake and the compile CPU per function, largest
first (numba's `numba:compile` events; times nest: a kernel's figure includes what it inlines and
the functions it compiles on the way).
"""

from __future__ import annotations

import collections
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ["WOODBAKE_NUMBA_CACHE"] = "off"

from numba.core import event  # noqa: E402  (after the cache switch: bake reads it at import)

TIMES: collections.Counter = collections.Counter()


class _Compiles(event.Listener):
    def __init__(self):
        self.start = {}

    def on_start(self, ev):
        self.start[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.process_time()

    def on_end(self, ev):
        d = ev.data["dispatcher"]
        t0 = self.start.pop((id(d), str(ev.data["args"])), time.process_time())
        TIMES[f"{d.py_func.__module__}.{d.py_func.__qualname__}"] += time.process_time() - t0


def main(mesh: str) -> None:
    event.register("numba:compile", _Compiles())
    from bake.options import BakeOptions
    from bake.pipeline import bake_file

    with tempfile.TemporaryDirectory() as tmp:
        t = time.process_time()
        bake_file(Path(mesh), Path(tmp) / "out.glb", BakeOptions())
        print(f"bake CPU {time.process_time() - t:.1f} s (cold: every kernel compiled)")
    for name, sec in TIMES.most_common(15):
        print(f"{sec:7.2f} s  {name}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "examples/vase.obj")
