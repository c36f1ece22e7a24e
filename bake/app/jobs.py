"""One asset as a batch runs it, on this machine or a Dask worker: a bake whose every failure is a
record (a one-line error and its exit code)."""

from __future__ import annotations

import os
import time

from bake.errors import WoodbakeError


def worker_terminated(signum, frame):
    raise KeyboardInterrupt   # unwinds bake.files.atomic_path: no temporary file stays behind


_OOM_FIX = {   # stage -> what uses the memory there, and the fix
    "load": "the mesh file: simplify it or split it", "boards": "the mesh: simplify it", "repair": "the mesh: "
    "simplify it, or pass --no-repair", "unwrap": "the mesh's unwrap: simplify it, or give it UVs (--uv keep)",
    "specimen": "the specimen image: scale it down", "enlarge": "the enlarged specimen: pass --specimen-width larger",
}


def out_of_memory(stage: str | None) -> str:
    """The one line of a MemoryError, with the advice that fits the stage it came from."""
    if stage in _OOM_FIX:
        return f"out of memory in the {stage} stage ({_OOM_FIX[stage]}), or bake with fewer --jobs"
    where = f" in the {stage} stage" if stage else ""
    return f"out of memory{where}: use a smaller --resolution or --samples, or fewer --jobs"


def run_asset(index: int, input_path: str, output: str, options, texel_progress=None) -> dict:
    """Bake one asset; every failure becomes a record (one-line error and its exit code)."""
    # heavy (numba kernels): imported when the first asset runs, so a pool worker has sized numba's
    # thread pool (batch._init_worker) before the kernels load
    from bake.app.ahead import CompileAhead
    from bake.pipeline import bake_file  # as above
    from bake.app import kernel_cache  # as above (numba's caching module)

    kernel_cache.harden()   # a damaged cache entry is a miss, an unwritable cache only a cost

    t0 = time.perf_counter()
    rec = {"index": index, "input": input_path, "outputs": [], "status": "failed", "error": None,
           "exit_code": 0, "seconds": 0.0, "summary": None}
    try:
        with CompileAhead() as ahead:   # a first run compiles the kernels on the second core meanwhile
            rec["summary"] = bake_file(input_path, output, options, progress=texel_progress, watch=ahead)
        rec["outputs"] = list(rec["summary"]["outputs"])
        rec["status"] = "baked"
    except WoodbakeError as exc:
        rec["error"], rec["exit_code"] = str(exc), exc.exit_code
    except MemoryError as exc:
        rec["error"], rec["exit_code"] = out_of_memory(getattr(exc, "woodbake_stage", None)), 1
    except OSError as exc:
        rec["error"] = f"{exc.strerror or exc}{': ' + exc.filename if getattr(exc, 'filename', None) else ''}"
        rec["exit_code"] = 1
    except Exception as exc:  # a bug: still one line, the batch goes on
        import multiprocessing  # lazy: only to tell a pool worker from the main process, on a bug
        if os.environ.get("WOODBAKE_DEBUG") and multiprocessing.parent_process() is None:
            raise
        first = (str(exc).strip().splitlines() or [""])[0]
        stage = getattr(exc, "woodbake_stage", None)   # the pipeline stage it came from
        where = f" in the {stage} stage" if stage else ""
        rec["error"] = f"internal error{where} ({type(exc).__name__}: {first[:200]}); please report it"
        rec["exit_code"] = 1
    rec["seconds"] = round(time.perf_counter() - t0, 4)
    return rec
