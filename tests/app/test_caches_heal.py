"""Caches that heal: any kernel-cache or specimen-cache file truncated, emptied or garbled, the bake
succeeds with the same bytes (the entry rebuilt); a cache folder that cannot be written is moved aside
with one note; the compile notice comes exactly when the bake kernel is not in this install's cache.
The kernel cache is a copy of this source version's (no test compiles from nothing)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from helpers import tetra_obj, woodbake_subprocess

from bake.app import kernel_cache
from bake.app.progress import COMPILE_NOTICE
from bake.specimen import cache as cache_mod

TINY = ["-r", "32", "--samples", "1", "--padding", "2", "-q"]


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "zero":
        path.write_bytes(b"\0" * len(data))
    else:   # garble: flip bytes in the middle, same size
        mid = len(data) // 2
        path.write_bytes(data[:mid] + bytes(b ^ 0x5A for b in data[mid:mid + 64]) + data[mid + 64:])


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A copy of this source version's kernel cache (made by a bake if need be), as NUMBA_CACHE_DIR."""
    tmp = tmp_path_factory.mktemp("warm")
    proc = woodbake_subprocess(tetra_obj(tmp / "t.obj"), "-o", tmp / "t.glb", *TINY)
    assert proc.returncode == 0, proc.stderr
    src = Path(os.environ["NUMBA_CACHE_DIR"])
    assert kernel_cache.kernels_cached(), "the bake left no kernel in the cache"
    return src


def _copy_cache(src: Path, tmp: Path) -> Path:
    base = tmp / "numba"
    shutil.copytree(src, base / src.name)
    return base


def _this_install(folder: Path, pattern: str) -> list[Path]:
    """The cache files of this checkout's sources (numba keeps a folder per source folder, so another
    checkout of the same sources has its own files beside them)."""
    from numba.core import caching   # only for numba's own cache layout

    import bake
    mine = {caching._CacheLocator.get_suitable_cache_subpath(str(p)) for p in Path(bake.__file__).parent.rglob("*.py")}
    return sorted(p for p in folder.rglob(pattern) if p.parent.name in mine)


def test_damaged_kernel_cache_heals(warm_cache, tmp_path):
    base = _copy_cache(warm_cache, tmp_path)
    env = {"NUMBA_CACHE_DIR": str(base), "WOODBAKE_NUMBA_BASE": str(base)}
    mesh = tetra_obj(tmp_path / "t.obj")
    ok = woodbake_subprocess(mesh, "-o", tmp_path / "a.glb", *TINY, env=env)
    assert ok.returncode == 0 and ok.stderr == "", ok.stderr   # a warm cache: no notice
    indexes, datas = _this_install(base / warm_cache.name, "*.nbi"), _this_install(base / warm_cache.name, "*.nbc")
    small = [p for p in indexes if "bake_tiles" not in p.name][:3] + [p for p in datas if "bake_tiles" not in p.name][:1]
    for p, how in zip(small, ("truncate", "empty", "zero", "garble")):
        _damage(p, how)
    tiles = next(p for p in indexes if "bake.bake_tiles" in p.name)
    _damage(tiles, "truncate")
    proc = woodbake_subprocess(mesh, "-o", tmp_path / "b.glb", *TINY[:-1], env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines()[0] == COMPILE_NOTICE, proc.stderr   # a miss: the notice
    assert (tmp_path / "b.glb").read_bytes() == (tmp_path / "a.glb").read_bytes()
    again = woodbake_subprocess(mesh, "-o", tmp_path / "c.glb", *TINY, env=env)   # rebuilt: warm again
    assert again.returncode == 0 and again.stderr == "", again.stderr


@pytest.mark.parametrize("how", ["truncate", "empty", "zero", "garble"])
def test_damaged_specimen_cache_heals(tmp_path, monkeypatch, how):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    rng = np.random.default_rng(1)
    from PIL import Image
    Image.fromarray((rng.random((64, 32, 3)) * 255).astype(np.uint8)).save(tmp_path / "s.png")
    first = cache_mod.cached_linear(str(tmp_path / "s.png")).copy()
    files = list((tmp_path / "xdg" / "woodbake" / "specimens").glob("*.npy"))
    assert len(files) == 1
    _damage(files[0], how)
    cache_mod.forget_file_hashes()
    again = cache_mod.cached_linear(str(tmp_path / "s.png"))
    assert np.array_equal(again, first)
    cache_mod.forget_file_hashes()
    assert np.array_equal(cache_mod.cached_linear(str(tmp_path / "s.png")), first)   # rebuilt and whole


def test_unwritable_cache_folder_is_moved_aside_with_one_note(warm_cache, tmp_path):
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("a file where the cache folder would be")
    uid = os.getuid()
    import tempfile
    aside = Path(tempfile.gettempdir()) / f"woodbake-numba-{uid}"
    if not (aside / warm_cache.name).exists():   # what the fallback would compile: a copy of the warm one
        shutil.copytree(warm_cache, aside / warm_cache.name, dirs_exist_ok=True)
    env = {"XDG_CACHE_HOME": str(not_a_folder), "NUMBA_CACHE_DIR": "", "WOODBAKE_NUMBA_BASE": ""}
    proc = woodbake_subprocess(tetra_obj(tmp_path / "t.obj"), "-o", tmp_path / "t.glb", *TINY[:-1], env=env)
    assert proc.returncode == 0, proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: note:")]
    assert notes and all("cannot be written" in n and "instead" in n for n in notes), proc.stderr
    assert len(notes) <= 2, notes   # one for the kernels, one for the specimens at most
    assert (tmp_path / "t.glb").is_file()
    assert not list(Path(__file__).resolve().parents[2].joinpath("bake").rglob("__pycache__/*.nbi"))


def test_compile_notice_tells_a_miss(warm_cache, tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(_copy_cache(warm_cache, tmp_path) / warm_cache.name))
    assert kernel_cache.kernels_cached()
    from numba.core import caching   # the index this install reads (another checkout's may sit beside it)
    sub = caching._CacheLocator.get_suitable_cache_subpath(kernel_cache._origin("bake.texture.bake"))
    tiles = next((Path(os.environ["NUMBA_CACHE_DIR"]) / sub).glob("bake.bake_tiles*.nbi"))
    whole = tiles.read_bytes()
    for how in ("truncate", "zero", "empty"):
        _damage(tiles, how)
        assert not kernel_cache.kernels_cached(), how   # a damaged index compiles: the notice must come
        tiles.write_bytes(whole)
    assert kernel_cache.kernels_cached()
    data = next(tiles.parent.glob("bake.bake_tiles*.nbc"))
    data.unlink()
    assert not kernel_cache.kernels_cached()   # an index whose data file is gone: a miss too
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    assert not kernel_cache.kernels_cached()
    # another install's cache (a different source folder) does not count either
    other = tmp_path / "other" / warm_cache.name
    for p in Path(warm_cache).rglob("bake.bake_tiles*.nbi"):
        target = other / ("texture_" + "0" * 40) / p.name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(p, target)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(other))
    assert not kernel_cache.kernels_cached()


def test_a_full_disk_under_a_cold_kernel_cache_moves_it_aside(tmp_path):
    """mkdir passes on a full disk, so a cold kernel folder is asked for room (fallocate) first: without
    it every save fails and every run compiles for a minute. ENOSPC from the probe: the folder aside."""
    code = ("import errno, os\n"
            "def full(fd, off, n): raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "os.posix_fallocate = full\n"
            "import bake\n"
            "print(os.environ['NUMBA_CACHE_DIR']); print(os.environ.get('WOODBAKE_CACHE_NOTE', ''))\n")
    base = tmp_path / "cold"
    env = {**os.environ, "WOODBAKE_NUMBA_BASE": str(base), "NUMBA_CACHE_DIR": "", "WOODBAKE_CACHE_NOTE": "",
           "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    folder, note = out.splitlines()
    assert not folder.startswith(str(base)) and "woodbake-numba-" in folder, out
    assert "cannot be written (No space left on device)" in note, out
    assert not list(base.rglob("*.part")), "the probe was left behind"
    env["WOODBAKE_NUMBA_BASE"] = str(tmp_path / "roomy")   # room: the folder is used, the probe gone
    out = subprocess.run([sys.executable, "-c", code.replace("os.posix_fallocate = full\n", "")], env=env,
                         capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[0].startswith(str(tmp_path / "roomy")) and not list((tmp_path / "roomy").rglob("*.part"))
