"""The Dask engine of `bake.app.batch`: a batch baked on a Dask cluster (`--engine dask`, `--scheduler`).

This module is only imported when a batch asks for it: Dask is an optional dependency
(`pip install woodbake[dask]`), so `import bake` and the local engine never need it. Everything
Dask-specific (client, cluster, plugin, futures, KilledWorker) lives here; `bake.app.batch` plans the
batch (output names, --skip-existing, sidecars, the report) and calls `DaskEngine.run` exactly as
it calls the local pool.

Without a shared filesystem (the default), each task carries the asset's bytes (the mesh file and
the files it refers to: OBJ mtllib and its maps, glTF buffer and image uris); a specimen image
given by path travels once per worker in a worker plugin (cached on the worker's disk by sha256).
The worker writes them into a temporary folder, bakes there with `bake.pipeline.bake_file`, and
returns the output files' bytes and the summary; the client maps the worker's paths back to its
own and writes the files atomically (`bake.files`), so outputs, sidecars and the report are those
of a local batch. With `shared_fs` the worker reads and writes the client's paths directly.

A worker that dies mid-asset (SIGKILL, out of memory) loses nothing: the scheduler reruns the
asset elsewhere; an asset that kills `distributed.scheduler.allowed-failures` + 1 workers fails
alone (KilledWorker, one line). Outputs are written by the client only after an asset finished,
so Ctrl-C (which cancels every future) leaves no partial output.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import hashlib
import inspect
import logging
import os
import shutil
import sys
import tempfile
import time
import uuid
import warnings
from pathlib import Path

from bake import __version__
from bake.app.jobs import run_asset
from bake.children import cpu_count
from bake.errors import UsageError, WoodbakeError
from bake.files import write_bytes_atomic
from bake.mesh import refs as refs_mod
from bake.specimen import library as specimen_mod

try:   # optional dependency: the one-line error below says how to get it
    import distributed
    from distributed import Client, LocalCluster, WorkerPlugin
except ImportError as _exc:  # pragma: no cover - exercised by installs without dask
    distributed = None
    _IMPORT_ERROR = _exc
    WorkerPlugin = object

MISSING = "--engine dask needs Dask: pip install 'woodbake[dask]' (or pip install 'dask[distributed]')"
KILLED = ("it killed Dask workers repeatedly (killed, out of memory or a crash; KilledWorker after "
          "distributed.scheduler.allowed-failures): try a smaller --resolution or --samples, or workers with more memory")


# ------------------------------------------------------------------ what an asset needs on a worker

def _referenced(path: Path, data: bytes, allow_outside: bool = False) -> list[Path]:
    """The files `path` refers to that a worker needs and may have (OBJ: mtllib and the maps of each .mtl;
    glTF: buffers and images by uri): only those inside the mesh's folder, regular files
    (`bake.mesh.refs`), unless `allow_outside`. Missing ones are the loader's business, as in a local bake."""
    return refs_mod.shipped(path, data, allow_outside)


def asset_payload(input_path: str, allow_outside: bool = False) -> dict:
    """{relative path: bytes} of the mesh and its referenced files, laid out relative to their
    common folder, and the mesh's relative path."""
    src = Path(input_path)
    data = src.read_bytes()
    files = [src.resolve()] + [p.resolve() for p in _referenced(src, data, allow_outside)]
    root = Path(os.path.commonpath([str(p.parent) for p in files]))
    payload = {str(p.relative_to(root)): (data if i == 0 else p.read_bytes()) for i, p in enumerate(files)}
    return {"files": payload, "mesh": str(files[0].relative_to(root)), "root": str(root)}


def _sha256_file(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def specimen_spec(options) -> dict:
    """How the worker finds the specimen: a catalogue name it resolves itself (checked by hash), or
    an image path whose bytes travel once per worker (the plugin)."""

    try:
        entry = specimen_mod.resolve(options.specimen)
    except WoodbakeError:   # an unknown name: every asset fails with the local bake's own line
        return {"kind": "missing", "client_path": None}
    path = entry.get("path")
    digest = _sha256_file(path) if path and os.path.isfile(path) else None
    if entry.get("name") is not None:
        return {"kind": "name", "name": entry["name"], "sha256": digest, "client_path": path}
    if digest is None:   # a missing file: let the worker fail the way a local bake does
        return {"kind": "missing", "client_path": path}
    return {"kind": "file", "sha256": digest, "filename": Path(path).name, "client_path": path}


def _specimen_cache(digest: str, filename: str) -> Path:
    return Path(tempfile.gettempdir()) / "woodbake-dask-specimens" / digest / filename


class SpecimenPlugin(WorkerPlugin):
    """Puts a specimen image on every worker once (also on workers that join or restart later),
    in a per-host cache folder named by its sha256."""

    idempotent = True

    def __init__(self, digest: str, filename: str, data: bytes):
        self.digest, self.filename, self.data = digest, filename, data

    def setup(self, worker=None):
        target = _specimen_cache(self.digest, self.filename)
        if not target.is_file() or _sha256_file(str(target)) != self.digest:
            target.parent.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(target, self.data)


# ------------------------------------------------------------------ on the worker

def _test_hooks(name: str) -> None:
    """Test-only failure injection, read from the worker's environment (never set by woodbake):
    WOODBAKE_TEST_POISON=<file name> kills the worker process on that asset every time;
    WOODBAKE_TEST_STALL=<file name>:<pid file> makes the first attempt at that asset write the
    worker's pid there and sleep, so a test can SIGKILL the worker mid-asset."""
    if os.environ.get("WOODBAKE_TEST_POISON") == name:
        os._exit(70)
    stall = os.environ.get("WOODBAKE_TEST_STALL", "")
    if stall.partition(":")[0] == name:
        pid_file = Path(stall.partition(":")[2])
        if not pid_file.exists():
            pid_file.write_text(str(os.getpid()))
            time.sleep(120)


def _numba_threads(hosts: dict) -> int:
    """Threads per asset from this worker's own cores: cores // (assets at once on this host)."""
    worker = distributed.get_worker()
    host = worker.address.rsplit(":", 1)[0]
    at_once = max(1, hosts.get(host, worker.state.nthreads))
    threads = max(1, cpu_count() // at_once)
    try:
        import numba  # on the worker, after NUMBA_NUM_THREADS is set
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))   # per calling thread
    except Exception:   # numba's pool sized otherwise: correctness does not depend on it
        pass
    return threads


def _replace_strings(obj, pairs):
    if isinstance(obj, str):
        for old, new in pairs:
            if old and old in obj:
                obj = obj.replace(old, new)
        return obj
    if isinstance(obj, dict):
        return {k: _replace_strings(v, pairs) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_replace_strings(v, pairs) for v in obj]
    return obj


_EXIT_HOOKED = False


def _exit_quietly_at_shutdown() -> None:
    """Once per worker process: silence library warnings (numba's, while it compiles) and, at
    interpreter exit, after the worker has closed, skip the interpreter's final teardown. Libraries used from the worker's task thread (not its main
    thread) can abort in their destructors there ("malloc_consolidate(): unaligned fastbin chunk"),
    after all work is done; nothing is lost by not running them."""
    global _EXIT_HOOKED
    if _EXIT_HOOKED:
        return
    _EXIT_HOOKED = True
    if not os.environ.get("WOODBAKE_DEBUG"):   # as the woodbake program (bake.app.cli): library warnings are not the user's business
        warnings.simplefilter("ignore")

    def _quit():
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(0)

    atexit.register(_quit)


def bake_remote(index: int, input_path: str, output: str, options, payload, spec: dict, hosts: dict,
                version: str) -> dict:
    """One asset on a worker. `payload` None: shared filesystem (paths used directly). Returns the
    record of `bake.app.jobs.run_asset`, with `worker`, and (no shared filesystem) `files`:
    {output file name: bytes}; paths in it are still the worker's (`_to_client` maps them)."""

    worker = distributed.get_worker().address
    _exit_quietly_at_shutdown()
    threads = _numba_threads(hosts)
    _test_hooks(Path(input_path).name)
    if version != __version__:
        return {"index": index, "input": input_path, "outputs": [], "status": "failed", "exit_code": 1,
                "error": f"the Dask worker {worker} has woodbake {__version__}, this client {version}: "
                         "install the same version on every worker", "seconds": 0.0, "summary": None,
                "worker": worker}
    worker_spec = None
    if spec["kind"] == "file":
        worker_spec = str(_specimen_cache(spec["sha256"], spec["filename"]))
        if not os.path.isfile(worker_spec):   # the plugin runs on every worker before its tasks
            return {"index": index, "input": input_path, "outputs": [], "status": "failed", "exit_code": 1,
                    "error": f"the specimen did not reach the Dask worker {worker}: rerun the batch",
                    "seconds": 0.0, "summary": None, "worker": worker}
        options = dataclasses.replace(options, specimen=worker_spec)
    elif spec["kind"] == "name" and spec.get("sha256"):
        try:
            p = specimen_mod.resolve(spec["name"]).get("path")
            ok = p and os.path.isfile(p) and _sha256_file(p) == spec["sha256"]
        except WoodbakeError:
            ok = False
        if not ok:
            return {"index": index, "input": input_path, "outputs": [], "status": "failed", "exit_code": 1,
                    "error": f"specimen {spec['name']!r} is missing or different on the Dask worker {worker}: "
                             "install the same catalogue there, or pass the specimen as an image path",
                    "seconds": 0.0, "summary": None, "worker": worker}
    if payload is None:   # shared filesystem
        rec = run_asset(index, input_path, output, options)
        rec.update(worker=worker, threads=threads)
        return rec
    tmp = Path(tempfile.mkdtemp(prefix="woodbake-asset-"))
    try:
        src_root, out_dir = tmp / "in", tmp / "out"
        for rel, data in payload["files"].items():
            p = src_root / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        out_dir.mkdir()
        w_input = src_root / payload["mesh"]
        rec = run_asset(index, str(w_input), str(out_dir / Path(output).name), options)
        rec["files"] = {p.name: p.read_bytes() for p in sorted(out_dir.iterdir()) if p.is_file()}
        rec["worker_paths"] = {"input": str(w_input), "root": str(src_root), "out": str(out_dir),
                               "specimen": worker_spec}
        rec.update(worker=worker, threads=threads)
        return rec
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ on the client

def _to_client(rec: dict, input_path: str, output: str, options, spec: dict, client_root: str) -> dict:
    """The worker's record with the client's paths, its files written atomically beside `output`."""
    wp = rec.pop("worker_paths", None)
    files = rec.pop("files", None)
    rec["input"] = input_path
    if wp is None:
        return rec
    out_dir = Path(output).parent
    pairs = [(wp["input"], input_path), (wp["out"], str(out_dir)), (wp["root"], client_root)]
    summary = rec.get("summary")
    outputs = [str(out_dir / Path(o).name) for o in rec["outputs"]]
    rec["outputs"] = outputs
    if summary is not None:
        summary["outputs"] = list(outputs)
        if isinstance(summary.get("specimen"), dict) and spec["kind"] in ("name", "file"):
            summary["specimen"]["path"] = spec["client_path"]   # the worker's copy or its install
        if wp.get("specimen"):
            summary.get("options", {})["specimen"] = options.specimen
            pairs.insert(0, (wp["specimen"], spec["client_path"]))
    rec = _replace_strings(rec, pairs)
    if rec["status"] == "baked":
        main = Path(output).name
        try:   # side files first, the main output last (its mtime vouches for the set)
            for name in sorted(files, key=lambda n: n == main):
                write_bytes_atomic(out_dir / name, files[name])
        except (OSError, WoodbakeError) as exc:
            rec.update(status="failed", summary=None, outputs=[], exit_code=1,
                       error=str(exc) if isinstance(exc, WoodbakeError) else f"{exc.strerror or exc}")
    return rec


def _failed(task, error: str) -> dict:
    return {"index": task[0], "input": task[1], "outputs": [], "status": "failed", "error": error,
            "exit_code": 1, "seconds": 0.0, "summary": None, "worker": None}


class DaskEngine:
    """Runs a batch's tasks on a Dask cluster: `scheduler` an address (tcp://HOST:8786), or None for a
    LocalCluster of `jobs` worker processes (one thread each, 127.0.0.1, no dashboard unless asked)."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, jobs: int | None = None, shared_fs: bool = False,
                 dashboard: bool = False, connect_timeout: float = 5.0, worker_timeout: float | None = None):
        if distributed is None:
            raise UsageError(MISSING)
        self.scheduler, self.jobs, self.shared_fs, self.dashboard = scheduler, jobs, shared_fs, dashboard
        if worker_timeout is None:   # WOODBAKE_DASK_WAIT: how long a cluster may have no workers (default 60 s)
            worker_timeout = float(os.environ.get("WOODBAKE_DASK_WAIT") or 60.0)
        self.connect_timeout, self.worker_timeout = connect_timeout, worker_timeout
        self.info: dict = {"engine": "dask", "scheduler": scheduler, "workers": None, "startup_s": None}
        self.threads = 1
        self.slots = 1

    def _connect(self):
        """A Client of `self.scheduler`, within a bounded wait: an address that is no Dask scheduler (an
        HTTP server answers but never speaks Dask), an unroutable one, or a dead one is one line."""
        import threading  # lazy: the bounded connect only
        got: dict = {}

        def connect():
            try:
                got["client"] = Client(self.scheduler, timeout=self.connect_timeout)
            except BaseException as exc:   # noqa: BLE001 - handed to the caller below
                got["error"] = exc

        thread = threading.Thread(target=connect, name="woodbake-dask-connect", daemon=True)   # never joined at exit
        thread.start()
        thread.join(self.connect_timeout + 5.0)
        if "client" in got:
            return got["client"]
        exc = got.get("error")
        if exc is None:
            raise WoodbakeError(f"the address {self.scheduler} did not answer as a Dask scheduler within "
                                f"{self.connect_timeout + 5.0:g} s: check the address (tcp://HOST:8786) and that "
                                "`dask scheduler` runs there")
        if not isinstance(exc, Exception):   # KeyboardInterrupt, SystemExit
            raise exc
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        if isinstance(exc, (OSError, TimeoutError, ValueError, MemoryError)):
            raise WoodbakeError(f"cannot reach the Dask scheduler {self.scheduler} ({first[:160]}): "
                                "start one with `dask scheduler` and check the address")
        raise WoodbakeError(f"the address {self.scheduler} is not a Dask scheduler ({type(exc).__name__}: "
                            f"{first[:120]}): check the address")

    @contextlib.contextmanager
    def _client(self, n_tasks: int):
        t0 = time.perf_counter()
        if not os.environ.get("WOODBAKE_DEBUG"):   # Dask's own tracebacks of a lost scheduler: not the user's lines
            names = [n for n in list(logging.root.manager.loggerDict) if n.startswith(("distributed", "tornado"))]
            for name in ["distributed", "distributed.client", "tornado", "asyncio", *names]:
                logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        with contextlib.ExitStack() as stack:
            if self.scheduler is None:
                n = max(1, min(self.jobs or cpu_count(), max(n_tasks, 1)))
                stack.enter_context(warnings.catch_warnings())
                warnings.filterwarnings("ignore", message="Port .* is already in use")   # the HTTP port, no dashboard
                cluster = stack.enter_context(LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=":8787" if self.dashboard else None, silence_logs=50))
                client = stack.enter_context(Client(cluster))
                self.info["scheduler"] = cluster.scheduler_address
            else:
                client = stack.enter_context(self._connect())
                try:
                    client.wait_for_workers(1, timeout=self.worker_timeout)
                except (TimeoutError, OSError):
                    raise WoodbakeError(f"no Dask workers joined {self.scheduler} in {self.worker_timeout:g} s: "
                                        f"start some with `dask worker {self.scheduler} --nthreads 1`") from None
            self.info["startup_s"] = round(time.perf_counter() - t0, 4)
            yield client

    def run(self, tasks: list[tuple], options, finish) -> None:
        """Bake `tasks` (index, input, output), calling `finish(record)` as each asset completes."""
        if not tasks:
            self.info["workers"] = 0
            return
        spec = specimen_spec(options)
        with self._client(len(tasks)) as client:
            workers = client.scheduler_info(n_workers=-1)["workers"] if _takes_n_workers(client) \
                else client.scheduler_info()["workers"]
            hosts: dict[str, int] = {}
            for addr, w in workers.items():
                host = addr.rsplit(":", 1)[0]
                hosts[host] = hosts.get(host, 0) + int(w.get("nthreads", 1))
            self.info["workers"] = len(workers)
            self.slots = sum(int(w.get("nthreads", 1)) for w in workers.values()) or 1
            if spec["kind"] == "file" and not self.shared_fs:
                client.register_plugin(SpecimenPlugin(spec["sha256"], spec["filename"],
                                                      Path(spec["client_path"]).read_bytes()),
                                       name=f"woodbake-specimen-{spec['sha256'][:16]}")
            run_spec = {"kind": "shared"} if self.shared_fs else spec
            futures, roots, threads = {}, {}, []
            try:
                for task in tasks:
                    i, src, dst = task
                    try:
                        payload = None if self.shared_fs else asset_payload(src, options.allow_outside_refs)
                        if payload is not None:
                            roots[i] = payload.pop("root")
                    except OSError as exc:
                        finish(_failed(task, f"{exc.strerror or exc}{': ' + exc.filename if exc.filename else ''}"))
                        continue
                    fut = client.submit(bake_remote, i, src, dst, options, payload, run_spec, hosts, __version__,
                                        key=f"woodbake-asset-{i}-{uuid.uuid4().hex}", pure=False)
                    futures[fut] = task
                for fut in self._completed(client, futures, finish):
                    task = futures.pop(fut)
                    try:
                        rec = fut.result()
                    except distributed.KilledWorker:
                        finish(_failed(task, KILLED))
                        continue
                    except Exception as exc:   # lost connection, cancelled by the cluster: one line
                        first = (str(exc).strip().splitlines() or [""])[0]
                        finish(_failed(task, f"the Dask cluster lost it ({type(exc).__name__}: {first[:160]})"))
                        continue
                    threads.append(rec.pop("threads", 1))
                    finish(_to_client(rec, task[1], task[2], options, spec, roots.get(task[0], "")))
            except BaseException:   # Ctrl-C or a bug: cancel everything; nothing is half-written
                with contextlib.suppress(Exception):
                    client.cancel(list(futures), force=True)
                raise
            finally:
                self.threads = min(threads) if threads else 1


    def _completed(self, client, futures: dict, finish):
        """The futures as they complete, within a bounded wait: when the cluster has had no worker for
        `worker_timeout` s, or the scheduler has not answered for that long, every asset still out fails
        with one line saying so (and the batch's report is written as usual)."""
        pending = set(futures)
        quiet_since = None
        while pending:
            try:
                done, pending = distributed.wait(list(pending), timeout=2.0, return_when="FIRST_COMPLETED")
            except distributed.TimeoutError:
                done = set()
            except Exception:   # noqa: BLE001 - the scheduler went away mid-wait
                done = set()
            pending = set(pending)
            for fut in done:
                yield fut
            if done:
                quiet_since = None
                continue
            problem = self._health(client)
            if problem is None:
                quiet_since = None
                continue
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since >= self.worker_timeout:
                with contextlib.suppress(Exception):
                    client.cancel(list(pending), force=True)
                for fut in list(pending):
                    finish(_failed(futures.pop(fut), f"{problem} for {self.worker_timeout:g} s: not baked; "
                                                     "rerun the batch when the cluster is back"))
                return

    def _health(self, client) -> str | None:
        """None when the scheduler answers and has workers, else what is wrong."""
        try:
            info = _within(lambda: client.scheduler_info(n_workers=-1) if _takes_n_workers(client)
                           else client.scheduler_info(), 10.0)
            if client.status not in ("running", "connecting"):
                raise OSError(client.status)
        except Exception:   # noqa: BLE001 - no answer in 10 s counts as none
            return f"the Dask scheduler {self.info.get('scheduler')} stopped answering"
        if not info.get("workers"):
            return f"the Dask cluster at {self.info.get('scheduler')} has had no workers"
        return None


def _within(call, seconds: float):
    """`call()`'s value, or TimeoutError when it has not returned in `seconds` (a scheduler that
    accepts but stalls would otherwise hold a synchronous Client call for ever)."""
    import threading  # lazy: the bounded health check only
    got: dict = {}

    def run():
        try:
            got["value"] = call()
        except BaseException as exc:   # noqa: BLE001 - handed to the caller below
            got["error"] = exc

    thread = threading.Thread(target=run, name="woodbake-dask-health", daemon=True)   # never joined at exit
    thread.start()
    thread.join(seconds)
    if "error" in got:
        raise got["error"]
    if "value" not in got:
        raise TimeoutError(f"no answer in {seconds:g} s")
    return got["value"]


def _takes_n_workers(client) -> bool:
    return "n_workers" in inspect.signature(client.scheduler_info).parameters
