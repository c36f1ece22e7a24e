"""Batches on a Dask cluster: a real scheduler and two workers started with the `dask`
CLI on 127.0.0.1 give the bytes and the report of `--jobs 1`; a worker SIGKILLed mid-asset loses
nothing; an asset that kills its worker every time fails alone; a LocalCluster gets the files an
OBJ refers to and a specimen image by path, without a shared filesystem."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from helpers import ROOT, SHARED, tetra_obj

pytest.importorskip("distributed")

from bake import BakeOptions

from bake import bake_batch  # noqa: E402
from bake.app.dask import MISSING  # noqa: E402

FAST = ["-r", "64", "--samples", "1", "--padding", "2"]
FAST_OPTS = dict(resolution=64, samples=1, padding=2)
TIMING = ("engine", "scheduler", "jobs", "threads_per_job", "workers", "startup_s")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker`s (one thread each) on 127.0.0.1; the workers carry the
    test-only hooks of bake.app.dask._test_hooks. allowed-failures 1: a second death gives up."""
    tmp = tmp_path_factory.mktemp("dask")
    sched_file = tmp / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
           "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0",
           "WOODBAKE_TEST_POISON": "poison.obj", "WOODBAKE_TEST_STALL": f"stall.obj:{tmp / 'stall.pid'}",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                 "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp / "workers")],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        yield {"address": address, "stall_pid": tmp / "stall.pid"}
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


def _comparable(report: dict, out: Path) -> dict:
    """The report less timing, engine and worker fields, with the output folder as OUT."""
    r = json.loads(json.dumps(report).replace(str(out), "OUT"))
    for k in TIMING:
        r.pop(k, None)
    r["totals"].pop("wall_s")
    r["totals"].pop("asset_seconds")
    for a in r["assets"]:
        a.pop("seconds")
        a.pop("worker")
        if a["summary"]:
            a["summary"].pop("timings")
            for k in ("charting_s", "packing_s"):     # the unwrap's split, also seconds
                a["summary"]["atlas"].pop(k, None)
    return r


def _batch_inputs(tmp: Path) -> list[Path]:
    files = [ROOT / "examples" / n for n in ("box.obj", "sphere.obj", "torus.obj")]
    files += [p for p in (SHARED / "meshes" / "spot.obj", SHARED / "meshes" / "Duck.glb") if p.exists()]
    (tmp / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")   # fails alone, the same line
    return files + [tetra_obj(tmp / "chair.obj"), tmp / "broken.glb"]


def test_dask_cli_matches_jobs_1_bytes_and_report(cluster, tmp_path):
    inputs = _batch_inputs(tmp_path)
    one = bake_batch(inputs, tmp_path / "one", BakeOptions(**FAST_OPTS, random_placement=True, seed=5), jobs=1)
    proc = subprocess.run([sys.executable, "-m", "bake.app.cli", *map(str, inputs), "-o", tmp_path / "dask", *FAST,
                           "--random-placement", "--seed", "5", "--scheduler", cluster["address"],
                           "--report", tmp_path / "dask.json", "--skip-existing"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: error:")]
    assert len(errors) == 1 and "broken.glb" in errors[0], proc.stderr
    dask = json.loads((tmp_path / "dask.json").read_text())
    assert dask["engine"] == "dask" and dask["scheduler"] == cluster["address"] and one["engine"] == "local"
    assert [a["status"] for a in dask["assets"]].count("failed") == 1
    assert dask["workers"] == 2 and all(a["worker"].startswith("tcp://127.0.0.1:") for a in dask["assets"])
    assert all(a["seconds"] > 0 for a in dask["assets"] if a["status"] == "baked")
    assert _comparable(dask, tmp_path / "dask") == _comparable(one, tmp_path / "one")
    names = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "dask").iterdir() if not p.name.startswith("."))
    for n in names:
        assert (tmp_path / "dask" / n).read_bytes() == (tmp_path / "one" / n).read_bytes(), n
    # --shared-fs: the workers read and write the paths themselves, the same bytes.
    shared = bake_batch(inputs, tmp_path / "shared", BakeOptions(**FAST_OPTS, random_placement=True, seed=5),
                        scheduler=cluster["address"], shared_fs=True)
    assert _comparable(shared, tmp_path / "shared") == _comparable(one, tmp_path / "one")
    for n in names:
        assert (tmp_path / "shared" / n).read_bytes() == (tmp_path / "one" / n).read_bytes(), n
    # --skip-existing works the same: the sidecars the client wrote vouch for every asset.
    again = bake_batch(inputs, tmp_path / "dask", BakeOptions(**FAST_OPTS, random_placement=True, seed=5),
                       skip_existing=True, scheduler=cluster["address"])
    assert [a["status"] for a in again["assets"]] == ["skipped"] * (len(inputs) - 1) + ["failed"]


def test_worker_sigkilled_mid_asset_loses_nothing(cluster, tmp_path):
    inputs = [tetra_obj(tmp_path / n) for n in ("stall.obj", "a.obj", "b.obj", "c.obj")]
    pid_file = cluster["stall_pid"]

    def killer():
        for _ in range(600):
            if pid_file.exists() and pid_file.read_text():
                os.kill(int(pid_file.read_text()), signal.SIGKILL)   # the worker, mid-asset
                return
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    report = bake_batch(inputs, tmp_path / "out", BakeOptions(**FAST_OPTS), scheduler=cluster["address"])
    t.join(1)
    assert pid_file.exists(), "the stall hook never ran"
    assert [a["status"] for a in report["assets"]] == ["baked"] * 4, report["assets"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a_wood.glb", "b_wood.glb", "c_wood.glb",
                                                                     "stall_wood.glb"]


def test_poisoned_asset_fails_alone(cluster, tmp_path):
    inputs = [tetra_obj(tmp_path / n) for n in ("poison.obj", "good.obj")]
    proc = subprocess.run([sys.executable, "-m", "bake.app.cli", *map(str, inputs), "-o", tmp_path / "out", *FAST,
                           "--scheduler", cluster["address"], "--report", tmp_path / "r.json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: error:")]
    assert len(errors) == 1 and "poison.obj" in errors[0] and "killed Dask workers" in errors[0], proc.stderr
    status = {Path(a["input"]).name: a["status"] for a in json.loads((tmp_path / "r.json").read_text())["assets"]}
    assert status == {"poison.obj": "failed", "good.obj": "baked"}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["good_wood.glb"]


def _local_and_dask(cluster, cwd, *args):
    out = []
    for extra in ([], ["--scheduler", cluster["address"]]):
        proc = subprocess.run([sys.executable, "-m", "bake.app.cli", *map(str, args), *FAST, *extra], cwd=cwd,
                              capture_output=True, text=True, timeout=120,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
        out.append((proc.returncode, [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: error:")]))
    return out


@pytest.mark.parametrize("case", ["output_is_input", "mesh_fifo", "specimen_fifo", "mesh_missing"])
def test_the_client_checks_its_own_paths_as_the_local_engine_does(cluster, tmp_path, case):
    """A worker bakes copies, so only the client can see that the output is the input (a Dask bake used to
    overwrite it), that a mesh or specimen is a FIFO (the client hung reading it) or missing: the same exit
    status and line as the local engine, before any work, the input untouched."""
    mesh = tetra_obj(tmp_path / "in.obj")
    before = mesh.read_bytes()
    args = {"output_is_input": ["in.obj", "-o", "in.obj"], "mesh_missing": ["nothere.obj"],
            "mesh_fifo": ["pipe.obj"], "specimen_fifo": ["in.obj", "-s", "spec.png", "-o", "o.glb"]}[case]
    if case == "mesh_fifo":
        os.mkfifo(tmp_path / "pipe.obj")
    if case == "specimen_fifo":
        os.mkfifo(tmp_path / "spec.png")
    local, dask = _local_and_dask(cluster, tmp_path, *args)
    assert local == dask and local[0] == 2 and len(local[1]) == 1, (local, dask)
    assert mesh.read_bytes() == before and not list(tmp_path.glob("*.glb"))


def test_local_cluster_sends_referenced_files_and_specimen(tmp_path):
    """No shared filesystem: an OBJ whose .mtl and texture sit in a sibling folder, and a specimen
    image by path, reach a LocalCluster worker; outputs, summary paths and bytes match --jobs 1."""
    src = tmp_path / "src" / "meshes"
    src.mkdir(parents=True)
    (tmp_path / "src" / "mat").mkdir()
    shutil.copy(ROOT / "specimens" / sorted(p.name for p in (ROOT / "specimens").glob("*.png"))[0],
                tmp_path / "my specimen.png")
    (tmp_path / "src" / "mat" / "t.png").write_bytes((tmp_path / "my specimen.png").read_bytes())
    (tmp_path / "src" / "mat" / "m.mtl").write_text("newmtl wood\nmap_Kd t.png\n")
    text = (ROOT / "examples" / "box.obj").read_text()
    (src / "crate.obj").write_text("mtllib ../mat/m.mtl\nusemtl wood\n" + text)
    opts = BakeOptions(**FAST_OPTS, specimen=str(tmp_path / "my specimen.png"))
    one = bake_batch([src / "crate.obj"], tmp_path / "one", opts, jobs=1, fmt="obj")
    proc = subprocess.run([sys.executable, "-m", "bake.app.cli", str(src), "-o", tmp_path / "dask", *FAST, "-s",
                           tmp_path / "my specimen.png", "--format", "obj", "--engine", "dask", "-j", "1",
                           "--report", tmp_path / "dask.json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "malloc" not in proc.stderr, proc.stderr   # workers exit quietly
    dask = json.loads((tmp_path / "dask.json").read_text())
    assert dask["workers"] == 1
    assert dask["engine"] == "dask" and dask["scheduler"].startswith("tcp://127.0.0.1:")
    assert dask["assets"][0]["status"] == "baked", dask["assets"][0]["error"]
    assert dask["assets"][0]["summary"]["specimen"]["path"] == one["assets"][0]["summary"]["specimen"]["path"]
    assert _comparable(dask, tmp_path / "dask") == _comparable(one, tmp_path / "one")
    for p in (tmp_path / "one").iterdir():
        assert (tmp_path / "dask" / p.name).read_bytes() == p.read_bytes(), p.name


def test_unreachable_scheduler_is_one_line(tmp_path):
    box = ROOT / "examples" / "box.obj"
    proc = subprocess.run([sys.executable, "-m", "bake.app.cli", box, box.with_name("sphere.obj"), "-o", tmp_path, *FAST,
                           "--scheduler", "tcp://127.0.0.1:9"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("woodbake: error: cannot reach the Dask scheduler"), proc.stderr
    code = ("import sys; sys.modules['distributed'] = None; from bake.app.cli import main; "
            f"main([{str(box)!r}, {str(box.with_name('sphere.obj'))!r}, '-o', {str(tmp_path)!r}, '--engine', 'dask'])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip() == f"woodbake: error: {MISSING}", proc.stderr
    for flags in (["--shared-fs"], ["--dashboard"], ["--engine", "local", "--scheduler", "tcp://127.0.0.1:9"]):
        proc = subprocess.run([sys.executable, "-m", "bake.app.cli", box, *flags], capture_output=True, text=True,
                              cwd=tmp_path)
        assert proc.returncode == 2 and "dask" in proc.stderr.lower(), (flags, proc.stderr)
        assert not list(tmp_path.glob("*.glb"))


def test_ctrl_c_cancels_and_leaves_no_partial_outputs(tmp_path):
    """SIGINT while a LocalCluster worker bakes (stalled by the test hook): exit 130 at once, the
    finished assets' outputs complete, nothing else written, and the worker processes gone."""
    src = tmp_path / "src"
    src.mkdir()
    inputs = [tetra_obj(src / n) for n in ("a.obj", "b.obj", "stall.obj")]
    pid_file = tmp_path / "stall.pid"
    env = {**os.environ, "WOODBAKE_TEST_STALL": f"stall.obj:{pid_file}"}
    proc = subprocess.Popen([sys.executable, "-m", "bake.app.cli", *map(str, inputs), "-o", tmp_path / "out", *FAST,
                             "--engine", "dask", "-j", "1"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    for _ in range(1200):
        if pid_file.exists() and pid_file.read_text():
            break
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    left = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert "stall_wood.glb" not in left and not [n for n in left if ".part" in n], left
    pid = int(pid_file.read_text())
    for _ in range(200):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail("the stalled worker outlived the interrupted batch")


def _wait_for(condition, seconds: float, proc: subprocess.Popen):
    """Poll `condition` until it is truthy (returned), `seconds` pass or `proc` exits (None)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        got = condition()
        if got:
            return got
        if proc.poll() is not None:
            return condition() or None
        time.sleep(0.05)
    return None


@pytest.mark.parametrize("victim", ["workers", "scheduler"])
def test_lost_cluster_is_one_line_and_a_report(tmp_path, victim):
    """Every worker SIGKILLed mid-batch, or the scheduler: the assets still out fail with one line each
    within WOODBAKE_DASK_WAIT, the finished ones stand, the report says which (no Dask traceback)."""
    log = tmp_path / "scheduler.log"   # a file, not a pipe: a scheduler never blocks on a log nobody reads
    with log.open("w") as sink:
        procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                   "--port", "0", "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=sink)]
    batch = None
    try:
        address = _wait_for(lambda: re.search(r"Scheduler at:\s+(tcp://\S+)", log.read_text()), 120, procs[0])
        assert address, "the scheduler did not start:\n" + log.read_text()
        address = address.group(1)
        pid_file = tmp_path / "stall.pid"
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-nanny", "--no-dashboard"],
                                      env={**os.environ, "WOODBAKE_TEST_STALL": f"stall.obj:{pid_file}"},
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        # The batch's own wait for workers is WOODBAKE_DASK_WAIT (5 s): start it once the worker is in.
        assert _wait_for(lambda: "Register worker" in log.read_text(), 120, procs[1]), \
            "the worker did not join:\n" + log.read_text()
        src = tmp_path / "src"
        src.mkdir()
        for n in ("a.obj", "stall.obj"):
            tetra_obj(src / n)
        batch = subprocess.Popen([sys.executable, "-m", "bake.app.cli", src, "-o", tmp_path / "out", *FAST,
                                  "--scheduler", address, "--report", tmp_path / "r.json"],
                                 env={**os.environ, "WOODBAKE_DASK_WAIT": "5"}, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        if not _wait_for(lambda: pid_file.exists() and pid_file.read_text(), 240, batch):
            batch.kill()
            pytest.fail("the stalling asset never started:\n" + batch.communicate()[1])
        # a.obj ran before stall.obj on the one worker thread: the kill comes once the client has written it
        if not _wait_for(lambda: list((tmp_path / "out").glob("a*.glb")), 240, batch):
            batch.kill()
            pytest.fail("the first asset was never written:\n" + batch.communicate()[1])
        os.kill(int(pid_file.read_text()) if victim == "workers" else procs[0].pid, signal.SIGKILL)
        try:
            _, err = batch.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            batch.kill()
            pytest.fail("the batch did not end within 120 s of the kill:\n" + batch.communicate()[1])
    finally:
        for p in procs + ([batch] if batch is not None else []):
            p.kill()
    assert batch.returncode == 1, err
    errors = [ln for ln in err.splitlines() if "error" in ln.lower()]
    assert len(errors) == 1 and "stall.obj" in errors[0] and "not baked" in errors[0], err
    assert "Traceback" not in err and "distributed" not in err, err
    report = json.loads((tmp_path / "r.json").read_text())
    assert {Path(a["input"]).name: a["status"] for a in report["assets"]} == {"a.obj": "baked", "stall.obj": "failed"}


def test_an_address_that_is_no_scheduler_is_one_line(tmp_path):
    """An HTTP server (it accepts and never speaks Dask) given as scheduler: one line, bounded wait."""
    import http.server
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        box = ROOT / "examples" / "box.obj"
        proc = subprocess.run([sys.executable, "-m", "bake.app.cli", box, box.with_name("sphere.obj"), "-o",
                               tmp_path, *FAST, "--scheduler", f"tcp://127.0.0.1:{server.server_address[1]}"],
                              capture_output=True, text=True, timeout=120)
    finally:
        server.shutdown()
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Dask scheduler" in lines[0], proc.stderr
    assert not list(tmp_path.glob("*.glb"))
