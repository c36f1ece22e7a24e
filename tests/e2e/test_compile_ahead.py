"""A first run compiles the tile kernel in a forked child while the unwrap runs (bake.app.ahead, a
pipeline Watch the program passes to every bake).

The child must compile exactly the kernel the bake then calls (else the first run compiles it twice),
must not change a byte of the output, and must never outlive the bake, failed or not.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from bake.app import ahead as ahead_mod
from bake.errors import WoodbakeError
from bake.mesh import load as mesh_mod
from bake.options import BakeOptions
from bake.pipeline import bake_mesh
from helpers import ROOT

BOX = ROOT / "examples" / "box.obj"
SMALL = dict(resolution=64, samples=1, padding=4)


@pytest.fixture
def ahead_pids(monkeypatch):
    """The pids of the compile-ahead children started during a test."""
    pids, real = [], ahead_mod.start

    def recording(mesh, options):
        got = real(mesh, options)
        if got is not None:
            pids.append(got)
        return got

    monkeypatch.setattr(ahead_mod, "start", recording)
    return pids


def _bake(mesh, opts):
    """bake_mesh as the program runs it: with the compile-ahead watching."""
    with ahead_mod.CompileAhead() as ahead:
        return bake_mesh(mesh, opts, watch=ahead)


def _reaped(pid: int) -> bool:
    """Whether `pid` is no child of this process any more (waited for; a test worker may have others)."""
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="compile-ahead forks on Linux only")
@pytest.mark.parametrize("maps", ["base", "base,roughness,normal"])
def test_compile_ahead_changes_nothing_and_is_reaped(monkeypatch, maps, ahead_pids):
    mesh = mesh_mod.load(BOX)
    opts = BakeOptions(maps=maps, **SMALL)
    monkeypatch.setenv("WOODBAKE_COMPILE_AHEAD", "off")
    plain = _bake(mesh, opts)
    monkeypatch.setenv("WOODBAKE_COMPILE_AHEAD", "always")
    ahead = _bake(mesh, opts)
    assert np.array_equal(plain.texture, ahead.texture)
    for k, v in (plain.pbr or {}).get("images", {}).items():
        assert (v is None and ahead.pbr["images"][k] is None) or np.array_equal(v, ahead.pbr["images"][k]), k
    assert len(ahead_pids) == 1 and _reaped(ahead_pids[0]), ahead_pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="compile-ahead forks on Linux only")
def test_compile_ahead_child_is_stopped_when_the_bake_fails(monkeypatch, ahead_pids):
    """--uv keep on a mesh without UVs fails after the fork (in the UV decision): the child is killed
    and reaped, and the error is the bake's own."""
    monkeypatch.setenv("WOODBAKE_COMPILE_AHEAD", "always")
    mesh = mesh_mod.load(BOX)
    mesh.uv = None
    with pytest.raises(WoodbakeError, match="no UVs to keep"):
        _bake(mesh, BakeOptions(uv="keep", **SMALL))
    assert len(ahead_pids) == 1 and _reaped(ahead_pids[0]), ahead_pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="compile-ahead forks on Linux only")
def test_first_run_loads_the_tile_kernel_the_child_compiled(tmp_path):
    """Cold cache (a fresh WOODBAKE_NUMBA_BASE), default options: the bake process itself loads the
    tile kernel from the cache and never compiles or saves one (numba's cache log on its stdout; the
    child's output goes to /dev/null), so the child compiled the very signature the bake calls."""
    env = dict(os.environ, WOODBAKE_NUMBA_BASE=str(tmp_path / "numba"), NUMBA_DEBUG_CACHE="1",
               WOODBAKE_COMPILE_AHEAD="auto")
    env.pop("NUMBA_CACHE_DIR", None)
    r = subprocess.run([sys.executable, "-m", "bake", str(BOX), "-o", str(tmp_path / "box.glb"), "-r", "64",
                        "--samples", "4", "-q"], env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    log = [ln for ln in r.stdout.splitlines() if "bake.bake_tiles" in ln]
    assert any("data loaded" in ln for ln in log), log
    assert not any("data saved" in ln for ln in log), log
    assert (tmp_path / "box.glb").stat().st_size > 0
