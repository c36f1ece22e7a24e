"""Many assets in one call: input expansion, output naming, parallel jobs, skip-existing, the run report.

`bake_batch` is the library entry the CLI calls for every bake (one asset is a batch of one).
Each asset is baked by `bake.pipeline.bake_file`, in this process (one job) or in a pool of
'spawn' worker processes (numba's threads and fork do not mix); a failing asset becomes a
`failed` record and the others still complete. Nothing here imports numba at module level, so
a worker can size numba's thread pool before the kernels load.
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import hashlib
import json
import os
import signal
import time
from collections import Counter, deque
from pathlib import Path

from bake import __version__
from bake.app.jobs import run_asset, worker_terminated
from bake.children import cpu_count, die_with_parent
from bake.errors import UsageError, WoodbakeError
from bake.export.asset import OUTPUT_FORMATS, check_side_files, side_files
from bake.files import (check_input_file, clean_stale_parts, dumps_json, finite_or_none, probe_writable,
                        write_json_atomic)
from bake.mesh.load import MESH_SUFFIXES
from bake.options import BakeOptions
from bake.pipeline.run import check_asset
from bake.texture.pbr import parse_maps
from bake.specimen import library as specimen_mod

SIDECAR_SUFFIX = ".woodbake.json"
REPORT_FORMAT = 1


# ---------------------------------------------------------------- inputs and outputs

def options_hash(options) -> str:
    """sha256 of the options and the woodbake version: what --skip-existing compares."""
    data = {"version": __version__, **dataclasses.asdict(options)}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=list).encode()).hexdigest()


def expand_inputs(paths) -> tuple[list[Path], bool]:
    """Mesh files of `paths` (files, folders, glob patterns), in order, without duplicates.

    A folder gives its mesh files (not recursive, sorted by name); a pattern that is not an
    existing path is expanded as a glob. A missing file is kept: it fails as an asset.
    Returns (files, batch) where batch tells whether a folder or pattern was given.
    """
    out, seen, batch = [], set(), False
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            batch = True
            found = sorted((q for q in p.iterdir() if q.suffix.lower() in MESH_SUFFIXES and q.is_file()),
                           key=lambda q: q.name)
            if not found:
                raise UsageError(f"folder {p} holds no meshes ({', '.join(MESH_SUFFIXES)}): pass mesh files "
                                 "or a folder of them (folders are not searched recursively; use 'DIR/**/*.obj')")
        elif not p.exists() and glob.has_magic(str(raw)):
            batch = True
            found = sorted(Path(q) for q in glob.glob(str(raw), recursive=True)
                           if Path(q).is_file() and Path(q).suffix.lower() in MESH_SUFFIXES)
            if not found:
                raise UsageError(f"pattern {raw} matches no meshes: check the pattern (quote it so the shell "
                                 "does not expand it)")
        else:
            found = [p]
        for q in found:
            k = os.path.abspath(q)
            if k not in seen:
                seen.add(k)
                out.append(q)
    if not out:
        raise UsageError("no meshes given")
    return out, batch or len(out) > 1


def plan_outputs(inputs: list[Path], output=None, fmt: str | None = None) -> list[Path]:
    """One output per input. `output`: a file (one input only), a folder (created if missing), or
    None (the current folder). Names are `<stem>_wood.<fmt>`; stems that clash get the input's
    type (`a_obj_wood.glb`, `a_ply_wood.glb`), then a counter (`a_wood_2.glb`) in input order."""
    if fmt is not None and fmt not in OUTPUT_FORMATS:
        raise UsageError(f"--format {fmt!r} is unknown: use glb, gltf or obj")
    output = Path(output) if output is not None else None
    if output is not None and output.suffix and not output.is_dir():   # a file name
        if len(inputs) > 1:
            raise UsageError(f"-o {output} must be a folder when baking {len(inputs)} meshes")
        if fmt is not None and output.suffix.lower() != f".{fmt}":
            raise UsageError(f"-o {output} and --format {fmt} disagree: give one of them")
        return [output]
    folder = output if output is not None else Path.cwd()
    ext = fmt or "glb"
    stems = [p.stem for p in inputs]
    clash = Counter(s.lower() for s in stems)
    names = [f"{s}_{p.suffix.lstrip('.').lower()}_wood" if clash[s.lower()] > 1 else f"{s}_wood"
             for s, p in zip(stems, inputs)]
    used, final = Counter(), []
    for n in names:
        used[n.lower()] += 1
        final.append(n if used[n.lower()] == 1 else f"{n}_{used[n.lower()]}")
    return [folder / f"{n}.{ext}" for n in final]


def sidecar_path(output: Path) -> Path:
    """`.<output name>.woodbake.json` beside the output: the options hash --skip-existing checks."""
    output = Path(output)
    return output.parent / f".{output.name}{SIDECAR_SUFFIX}"


def specimen_file(options) -> Path | None:
    """The specimen's file (given by path, or a library specimen's), None for an unknown name (the specimen
    stage's own line). One that is no regular file (a FIFO, a device) is refused here, before any work and
    on every engine (the Dask engine ships regular files only, so a worker would say 'not found')."""
    try:
        p = specimen_mod.resolve(options.specimen).get("path")
    except WoodbakeError:
        return None
    if not p:
        return None
    check_input_file(p, "specimen")
    return Path(p) if Path(p).is_file() else None


def _file_digest(path) -> dict:
    """{size, sha256} of a file: what a sidecar vouches for."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return {"size": size, "sha256": h.hexdigest()}


def up_to_date(input_path: Path, output: Path, digest: str, extra_inputs=()) -> dict | None:
    """The stored summary when the sidecar vouches for `output` and its side files: baked with the same
    options hash, each file still the bytes the sidecar names (size and sha256, so an output replaced by
    a bake with other options that was killed before its sidecar is not trusted), newer than the inputs;
    else None."""
    side = sidecar_path(output)
    try:
        data = json.loads(side.read_text())
        if data.get("options_hash") != digest or data.get("woodbake") != __version__:
            return None
        outs = [Path(o) for o in data["outputs"]]
        files = data["files"]
        if not outs or os.path.abspath(outs[0]) != os.path.abspath(output) or sorted(files) != sorted(map(str, outs)):
            return None
        oldest = min(o.stat().st_mtime_ns for o in outs)
        newest_in = max(Path(p).stat().st_mtime_ns for p in (input_path, *extra_inputs))
        if oldest <= newest_in:
            return None
        for o in outs:
            want = files[str(o)]
            if o.stat().st_size != want["size"] or _file_digest(o) != want:
                return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return data.get("summary")


def _write_sidecar(output: Path, digest: str, record: dict) -> None:
    """The record --skip-existing trusts, written atomically after the outputs: the options (and their
    hash), the outputs and the size and sha256 of each."""
    data = {"woodbake": __version__, "options_hash": digest, "input": record["input"],
            "outputs": record["outputs"], "files": {str(o): _file_digest(o) for o in record["outputs"]},
            "summary": record["summary"]}
    write_json_atomic(sidecar_path(output), finite_or_none(data), indent=1)


# ---------------------------------------------------------------- one asset, anywhere

def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def _init_worker(threads: int) -> None:
    """Pool worker start: size numba's (and BLAS's) thread pools so jobs x threads ~ cores.

    Ctrl-C is the parent's to handle (it stops the workers), so workers ignore SIGINT.
    """

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, worker_terminated)   # the parent stops a worker: its temporary files go
    die_with_parent()
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    try:
        import numba  # numba: after NUMBA_NUM_THREADS is set, so the pool is sized by it
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    except Exception:  # numba missing or its pool already sized: correctness does not depend on it
        pass


@contextlib.contextmanager
def _env(**values):
    """Set environment variables for the children started inside the block (spawn copies os.environ)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update({k: str(v) for k, v in values.items()})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


DIED = ("the worker process died while baking it (killed, out of memory or a crash): "
        "try a smaller --resolution, fewer --jobs, or bake it alone to see more")


def _run_pool(tasks: list[tuple], options, jobs: int, threads: int, finish) -> None:
    """Run `tasks` (index, input, output) on `jobs` spawn workers, calling `finish(record)` per asset.

    At most `jobs` assets are in flight. When a worker dies the pool breaks: the assets in
    flight are retried one at a time in a fresh pool, and one that breaks it again fails.
    """
    import multiprocessing  # lazy: a pool only for a batch (~15 ms of imports a single bake does not need)
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait  # lazy: as above
    from concurrent.futures.process import BrokenProcessPool  # lazy: as above

    ctx = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    suspects: dict[int, int] = {}   # asset index -> pool breaks it was in flight for

    def broke(task) -> None:
        n = suspects[task[0]] = suspects.get(task[0], 0) + 1
        if n > 1:
            suspects.pop(task[0])
            finish(_died(task))
        else:
            pending.appendleft(task)

    pool = None
    try:
        while pending:
            with _env(NUMBA_NUM_THREADS=threads, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads):
                pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                                           initargs=(threads,))
            inflight: dict = {}
            broken = False
            while (pending or inflight) and not broken:
                limit = 1 if suspects else jobs   # after a break, suspects run alone
                while pending and len(inflight) < limit:
                    task = pending.popleft()
                    with _env(NUMBA_NUM_THREADS=threads, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads):
                        inflight[pool.submit(run_asset, *task, options)] = task
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = inflight.pop(fut)
                    try:
                        rec = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        broke(task)
                        continue
                    suspects.pop(task[0], None)
                    finish(rec)
            for fut, task in inflight.items():   # the pool broke: the others in flight went with it
                try:
                    finish(fut.result())
                except BrokenProcessPool:
                    broke(task)
            pool.shutdown(wait=True)
            pool = None
    except BaseException:
        if pool is not None:
            procs = list(getattr(pool, "_processes", {}).values())
            for proc in procs:   # an interrupted batch stops now, not after the assets in flight
                with contextlib.suppress(Exception):
                    proc.terminate()   # unwinds a write in progress (its temporary file goes)
            deadline = time.monotonic() + 0.5
            for proc in procs:
                with contextlib.suppress(Exception):
                    proc.join(max(0.0, deadline - time.monotonic()))
                    if proc.is_alive():   # inside a kernel: it cannot unwind before the next tile
                        proc.kill()
                        proc.join(0.5)
            pool.shutdown(wait=False, cancel_futures=True)
        raise


def _died(task) -> dict:
    return {"index": task[0], "input": task[1], "outputs": [], "status": "failed", "error": DIED,
            "exit_code": 1, "seconds": 0.0, "summary": None}


# ---------------------------------------------------------------- engines

ENGINES = ("local", "dask")


class LocalEngine:
    """Today's engine: this process (one job) or a pool of `spawn` worker processes.

    An engine has `run(tasks, options, finish)` (tasks are (index, input, output); `finish(record)`
    per asset, as it completes) and `describe()` (the engine's fields of the run report); the
    planning (output names, --skip-existing, sidecars, the report) is `bake_batch`'s, shared by all.
    """

    name = "local"

    def __init__(self, jobs: int | None = None, texel_progress=None):
        self.requested, self.texel_progress = jobs, texel_progress
        self.cores = cpu_count()
        self.jobs, self.threads = 1, self.cores

    def run(self, tasks, options, finish) -> None:
        self.jobs = max(1, min(self.requested or self.cores, len(tasks) or 1))
        self.threads = max(1, self.cores // self.jobs)
        if self.jobs == 1:
            for task in sorted(tasks):   # input order in this process
                finish(run_asset(*task, options, self.texel_progress))
        else:
            _run_pool(tasks, options, self.jobs, self.threads, finish)

    def describe(self) -> dict:
        return {"engine": "local", "scheduler": None, "jobs": self.jobs,
                "threads_per_job": self.threads if self.jobs > 1 else self.cores}


class _DaskRunner:
    """`bake.app.dask.DaskEngine` behind the engine interface (imported only when used)."""

    name = "dask"

    def __init__(self, **kw):
        try:
            # optional: Dask (pip install 'woodbake[dask]'), only for --engine dask
            from bake.app.dask import DaskEngine
        except ImportError:   # pragma: no cover - bake.app.dask itself guards the dask import
            raise UsageError("--engine dask needs Dask: pip install 'woodbake[dask]'") from None
        self.engine = DaskEngine(**kw)

    def run(self, tasks, options, finish) -> None:
        self.engine.run(tasks, options, finish)

    def describe(self) -> dict:
        info = self.engine.info
        return {"engine": "dask", "scheduler": info["scheduler"], "jobs": self.engine.slots,
                "threads_per_job": self.engine.threads, "workers": info["workers"], "startup_s": info["startup_s"]}


def make_engine(engine: str = "local", *, jobs=None, scheduler=None, shared_fs=False, dashboard=False,
                texel_progress=None):
    """The engine object `bake_batch` runs its tasks on."""
    if engine == "dask":
        return _DaskRunner(scheduler=scheduler, jobs=jobs, shared_fs=shared_fs, dashboard=dashboard)
    return LocalEngine(jobs, texel_progress)


def choose_engine(engine: str | None, scheduler: str | None = None, *, shared_fs=False, dashboard=False) -> str:
    """The engine the command line's flags ask for: dask with a --scheduler, else --engine (local by
    default); UsageError for flags that contradict it."""
    if scheduler is not None and engine == "local":
        raise UsageError("--scheduler runs the batch on Dask: drop --engine local (or the --scheduler)")
    engine = "dask" if scheduler is not None else (engine or "local")
    if (shared_fs or dashboard) and engine != "dask":
        raise UsageError(f"--{'shared-fs' if shared_fs else 'dashboard'} only applies to --engine dask "
                         "(or --scheduler)")
    return engine


def check_report(report, files=(), targets=()) -> None:
    """Refuse, before any work, a --report that is a folder, lies in a missing or unwritable folder, or
    is one of the batch's inputs or outputs."""
    report = Path(report)
    if report.is_dir():
        raise UsageError(f"--report {report} is a folder: name a file (e.g. {report / 'report.json'})")
    folder = report.parent if str(report.parent) else Path(".")
    if not folder.is_dir():
        raise UsageError(f"--report folder {folder} does not exist: create it or choose another --report")
    for other in (*files, *targets):
        if report.resolve() == Path(other).resolve():
            raise UsageError(f"--report {report} would overwrite {other}: choose another --report")
    probe_writable(folder, "--report")


def check_outputs(files, targets, options, report=None) -> None:
    """Every path a batch will write, checked before any work (usage mistakes, exit 2): the side files of
    each OBJ output (none may overwrite a file woodbake did not write) and the report."""
    maps = parse_maps(options.maps, options.finish)
    for dst in targets:
        check_side_files(Path(dst), options.texture_format, maps)
    if report is not None:
        check_report(report, files, targets)


def failure(record: dict) -> WoodbakeError:
    """A failed asset's record as the error it was: its one-line message and exit code."""
    err = WoodbakeError(record["error"])
    err.exit_code = record["exit_code"] or 1
    return err


# ---------------------------------------------------------------- the batch

def bake_batch(inputs, output=None, options=None, *, jobs: int | None = None, fmt: str | None = None,
               skip_existing: bool = False, report: str | os.PathLike | None = None,
               on_asset=None, texel_progress=None, engine: str = "local", scheduler: str | None = None,
               shared_fs: bool = False, dashboard: bool = False) -> dict:
    """Bake every mesh of `inputs` (files, folders, glob patterns) and return the run report.

    output: a file (one input), a folder, or None (current folder); fmt: glb (default), gltf
    or obj for generated names; jobs: worker processes (None = CPU count; 1 = this process);
    skip_existing: keep assets whose outputs are newer than their inputs (mesh and specimen
    file) and were baked with the same options; report: also write the report there (JSON);
    on_asset(record, done, total): called as each asset finishes; texel_progress(done, total):
    per-texel progress, only when the assets are baked in this process. engine: `local` (this
    process or the `jobs` pool) or `dask` (a Dask cluster: `scheduler` an address, or None for a
    LocalCluster of `jobs` workers; `shared_fs`: workers read and write the paths directly;
    `dashboard`: the LocalCluster's dashboard on :8787); a `scheduler` implies `dask`.

    Failures never raise: each is a `failed` record with its one-line `error`. Bad options
    and inputs raise UsageError before any work starts.
    """

    t_start = time.perf_counter()
    options = (options or BakeOptions()).validate()
    if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
        raise UsageError(f"--jobs {jobs} must be a positive whole number")
    if scheduler is not None:
        engine = "dask"
    if engine not in ENGINES:
        raise UsageError(f"--engine {engine!r} is unknown: use local or dask")
    if shared_fs and engine != "dask":
        raise UsageError("--shared-fs only applies to --engine dask (or --scheduler)")
    files, _ = expand_inputs([inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs))
    targets = plan_outputs(files, output, fmt)
    if output is not None and targets[0].parent == Path(output):
        Path(output).mkdir(parents=True, exist_ok=True)
    check_outputs(files, targets, options, report)   # every output path, before any work
    maps = parse_maps(options.maps, options.finish)
    clean_stale_parts([p for t in targets for p in (t, *side_files(t, options.texture_format, maps), sidecar_path(t))]
                      + ([report] if report is not None else []))   # what killed runs left
    digest = options_hash(options)
    spec_file = specimen_file(options)
    extra = (spec_file,) if spec_file else ()
    total = len(files)
    records: list[dict | None] = [None] * total
    done = 0

    def finish(rec: dict) -> None:
        nonlocal done
        i = rec.pop("index")
        target = targets[i]
        if rec["summary"] is not None:   # plain JSON values (tuples as lists), the same from every path
            rec["summary"] = json.loads(dumps_json(finite_or_none(rec["summary"])))
        rec.setdefault("worker", None)
        if rec["status"] == "baked" and (skip_existing or sidecar_path(target).exists()):
            try:
                _write_sidecar(target, digest, rec)
            except (OSError, WoodbakeError):
                pass  # the bake stands; the next --skip-existing just bakes again
        records[i] = rec
        done += 1
        if on_asset is not None:
            on_asset(rec, done, total)

    tasks = []
    for i, (src, dst) in enumerate(zip(files, targets)):
        summary = up_to_date(src, dst, digest, extra) if skip_existing else None
        try:   # the paths are this machine's to check, whatever engine bakes (a Dask worker sees copies)
            check_asset(Path(src), Path(dst), options)
        except WoodbakeError as exc:
            finish({"index": i, "input": str(src), "outputs": [], "status": "failed", "error": str(exc),
                    "exit_code": exc.exit_code, "seconds": 0.0, "summary": None})
            continue
        if summary is not None:
            finish({"index": i, "input": str(src), "outputs": list(summary.get("outputs", [str(dst)])),
                    "status": "skipped", "error": None, "exit_code": 0, "seconds": 0.0, "summary": summary})
        else:
            tasks.append((i, str(src), str(dst)))
    runner = make_engine(engine, jobs=jobs, scheduler=scheduler, shared_fs=shared_fs, dashboard=dashboard,
                         texel_progress=texel_progress)
    # biggest files first, so one large asset does not start last and finish alone (records keep input order)
    runner.run(sorted(tasks, key=lambda t: -_size(t[1])) if len(tasks) > 1 else tasks, options, finish)
    status = Counter(r["status"] for r in records)
    result = {
        "woodbake": __version__,
        "report_format": REPORT_FORMAT,
        "options": finite_or_none(dataclasses.asdict(options)),
        "options_hash": digest,
        **runner.describe(),
        "assets": records,
        "totals": {"assets": total, "baked": status["baked"], "skipped": status["skipped"],
                   "failed": status["failed"], "ok": status["failed"] == 0,
                   "asset_seconds": round(sum(r["seconds"] for r in records), 4),
                   "wall_s": round(time.perf_counter() - t_start, 4)},
    }
    if report is not None:
        write_json_atomic(report, result)
    return result
