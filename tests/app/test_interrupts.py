"""Interrupts and kills that cannot lie: an output set is replaced whole or not at all (an interrupt that
a library swallows still stops the run before anything is renamed), --skip-existing trusts only a sidecar
that vouches for the outputs' bytes, stale temporary files go, and a killed batch leaves no workers.
benchmarks/interrupts.py sends signals at random moments; these are the deterministic cases."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import ROOT, tetra_obj, woodbake_subprocess

from bake import files as files_mod

TINY = ["-r", "32", "--samples", "1", "--padding", "2"]


@pytest.fixture
def interrupted(monkeypatch):
    monkeypatch.setattr(files_mod, "_INTERRUPTED", [signal.SIGINT])


def test_an_interrupted_set_replaces_nothing(tmp_path, interrupted):
    old = {tmp_path / "m.obj": b"old obj", tmp_path / "m.png": b"old png"}
    for p, data in old.items():
        p.write_bytes(data)
    with pytest.raises(KeyboardInterrupt):
        files_mod.write_set_atomic({tmp_path / "m.png": b"new png", tmp_path / "m.mtl": b"new",
                                    tmp_path / "m.obj": b"new obj"}, last=tmp_path / "m.obj")
    assert {p: p.read_bytes() for p in old} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.obj", "m.png"]   # no m.mtl, no .part


def test_a_swallowed_interrupt_still_stops_the_obj_export(tmp_path, monkeypatch):
    """trimesh's OBJ writer catches every exception around its UV block: an interrupt there used to give an
    OBJ without UVs and exit 0. Held during the writer, the signal is delivered after it: nothing written."""
    import trimesh

    from bake.export import asset

    real = trimesh.exchange.obj.export_obj

    def swallowing(*a, **k):
        try:
            os.kill(os.getpid(), signal.SIGINT)   # Ctrl-C inside the library...
            time.sleep(0.05)
        except BaseException:   # ...which swallows it (as `except:` does)
            pass
        return real(*a, **k)
    monkeypatch.setattr(trimesh.exchange.obj, "export_obj", swallowing)
    mesh = trimesh.creation.box()
    mesh.visual = trimesh.visual.TextureVisuals(uv=mesh.vertices[:, :2])
    with pytest.raises(KeyboardInterrupt):
        asset.export(mesh, None, tmp_path / "m.obj", png=b"png")
    assert list(tmp_path.iterdir()) == []


def _bake(mesh, out, *extra):
    proc = woodbake_subprocess(mesh, "-o", out, *TINY, "-q", *extra)
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.mark.parametrize("suffix,replaced", [(".glb", ".glb"), (".obj", ".png")])
def test_skip_existing_trusts_only_what_the_sidecar_vouches_for(tmp_path, suffix, replaced):
    """The bake with other options was killed after replacing an output, before its sidecar: the next
    --skip-existing with the first options must bake again and end with the set those options make."""
    mesh = tetra_obj(tmp_path / "t.obj")
    out = tmp_path / f"m{suffix}"
    _bake(mesh, out, "--tilt", "0", "--skip-existing")
    first = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name.startswith("m")}
    other = tmp_path / "other"
    other.mkdir()
    _bake(mesh, other / f"m{suffix}", "--tilt", "20")
    victim = f"m{replaced}"
    assert (other / victim).read_bytes() != first[victim]
    os.replace(other / victim, tmp_path / victim)   # what the killed re-bake left: one file replaced
    st = (tmp_path / victim).stat()
    os.utime(tmp_path / victim, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    proc = _bake(mesh, out, "--tilt", "0", "--skip-existing", "--json")
    assert '"status": "skipped"' not in proc.stdout
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.name.startswith("m")} == first
    proc = woodbake_subprocess(mesh, "-o", out, *TINY, "--tilt", "0", "--skip-existing")
    assert "up to date" in proc.stderr, proc.stderr   # and now, vouched for, it is skipped


def test_stale_temporary_files_are_cleaned(tmp_path):
    mesh = tetra_obj(tmp_path / "t.obj")
    stale, fresh = tmp_path / ".m.obj.ab12.part.obj", tmp_path / ".m.png.cd34.part.png"
    stale.write_bytes(b"left by a killed run")
    fresh.write_bytes(b"a live writer's")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    _bake(mesh, tmp_path / "m.obj")
    assert not stale.exists() and fresh.exists()


def _descendants(pgid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                if int(stat[stat.rindex(")") + 2:].split()[2]) == pgid and int(d.name) != pgid:
                    out.append(int(d.name))
            except (OSError, ValueError):
                pass
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_sigkill_of_a_batch_parent_leaves_no_workers(tmp_path):
    for i in range(4):
        tetra_obj(tmp_path / f"a{i}.obj")
    proc = subprocess.Popen([sys.executable, "-m", "bake", *[tmp_path / f"a{i}.obj" for i in range(4)], "-o",
                             tmp_path / "out", "-r", "512", "--samples", "16", "-j", "2", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 120
    while len(_descendants(proc.pid)) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)   # until the workers have started
    assert proc.poll() is None, "the batch ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 5
    while _descendants(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _descendants(proc.pid)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"{len(left)} processes outlived the batch's parent by 5 s"


_WAITS = r"""
import os, signal, sys, threading, time
from bake.files import interrupt
signal.signal(signal.SIGINT, interrupt)
sys.path.insert(0, sys.argv[1])
state = []
try:
    if sys.argv[2] == "import":
        import slowmod   # sends itself SIGINT halfway through its own import
        state.append(slowmod.DONE)
    else:
        import numba
        @numba.njit(cache=False)
        def f(x):
            return x * 2 + 1
        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
        state.append(f(20) == 41)   # the compile (~0.5 s) is interrupted 0.05 s in
    time.sleep(2.0)
    print("not raised", state)
except KeyboardInterrupt:
    print("raised after", state)
except BaseException as exc:
    print("failed", type(exc).__name__, exc)
"""


@pytest.mark.parametrize("where", ["import", "numba compile"])
def test_an_interrupt_inside_an_import_or_a_kernel_compile_waits_for_it(tmp_path, where):
    """SIGINT that lands inside an import or numba's compile/cache load is raised once it is done (an import
    cut short aborts the process on a native extension; numba's dispatcher gave 'returned a result with
    an exception set', or crashed later), not lost: the run still stops, within RETRY_S of the import."""
    (tmp_path / "slowmod.py").write_text("import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\n"
                                         "time.sleep(0.3)\nDONE = True\n")
    proc = subprocess.run([sys.executable, "-c", _WAITS, str(tmp_path), where.split()[0]], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.strip() == "raised after [True]", (proc.stdout, proc.stderr)


def test_a_forked_child_does_not_inherit_a_held_interrupt():
    """An interrupt held across a fork (bake.atlas.forked, the ahead-compile child) is the parent's: the
    child gets the default actions and nothing re-raised, so it never runs on through the parent's code."""
    code = ("import os, signal\nfrom bake.files import interrupt, signals_deferred\n"
            "signal.signal(signal.SIGINT, interrupt)\n"
            "try:\n"
            "    with signals_deferred():\n"
            "        os.kill(os.getpid(), signal.SIGINT)\n"
            "        pid = os.fork()\n"
            "    if pid == 0:\n"
            "        print('child ran on', signal.getsignal(signal.SIGINT) == signal.SIG_DFL, flush=True)\n"
            "        os._exit(0)\n"
            "    os.waitpid(pid, 0)\n"
            "    print('parent not raised', flush=True)\n"
            "except KeyboardInterrupt:\n"
            "    os.waitpid(pid, 0)\n"
            "    print('parent raised', flush=True)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert sorted(proc.stdout.split("\n")[:2]) == ["child ran on True", "parent raised"], (proc.stdout, proc.stderr)
