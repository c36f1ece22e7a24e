"""woodbake: specimen-based wood solid textures baked into UV textures.

The method is Jiang, Zhang, Xue, "Wood Solid Texturing Based on Specimens" (2006):
a photo of a log cut through its centre line is revolved into a 3D solid texture
(eq. 1-5), the object is placed in it (eq. 6) and the specimen enlarged when the
object does not fit (eq. 7). This package bakes that solid texture into a mesh's
UV atlas so any viewer shows it.
"""

import errno
import hashlib
import importlib
import os
import shutil
import sys
import time
import warnings
from pathlib import Path

__version__ = "0.1.0"

# numba's pedantic SSA check (NumbaIRAssumptionWarning, "please report") fires while compiling the bake
# kernel's inlined encoders on a cold cache: harmless, and it broke the one-line contract of stderr
warnings.filterwarnings("ignore", module=r"numba\.core\.ssa")


KERNEL_CACHE_BYTES = 48 << 20   # one source version's compiled kernels take ~28 MB: room asked before compiling


def _room_for_kernels(folder: Path) -> None:
    """Raise OSError when a cold kernel folder cannot take the kernels about to be compiled: a full disk
    would otherwise let mkdir pass and fail every save, so every run would compile for minutes. Space is
    reserved (posix_fallocate, no data written) and freed at once; a warm folder is not probed."""
    if next(folder.glob("*/*.nbi"), None) is not None:
        return
    probe = folder / f".room-{os.getpid()}.part"
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        try:
            os.posix_fallocate(fd, 0, KERNEL_CACHE_BYTES)
        except (AttributeError, OSError) as exc:   # no fallocate on this OS or file system: a page written
            if getattr(exc, "errno", None) not in (None, errno.EOPNOTSUPP, errno.EINVAL):
                raise
            os.write(fd, b"\0" * 4096)
    finally:
        os.close(fd)
        os.unlink(probe)


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache on the whole package's source.

    numba checks only the defining file's timestamp, but our kernels inline functions from
    other modules (wood, raster, prefilter, colour): an edit there would silently reuse a
    stale compiled kernel. One cache folder per source hash makes any edit recompile.
    """

    if os.environ.get("WOODBAKE_NUMBA_CACHE") == "off":
        # nothing reused: a cache folder of this process's own (numba's default would be __pycache__
        # beside the sources, keyed on file times alone), removed at exit
        import atexit  # lazy: only with the cache off
        import tempfile  # lazy: only with the cache off
        folder = tempfile.mkdtemp(prefix="woodbake-numba-")
        atexit.register(shutil.rmtree, folder, True)
        os.environ["NUMBA_CACHE_DIR"] = folder
        if "numba" in sys.modules:
            sys.modules["numba"].config.CACHE_DIR = folder
        return
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for src in sorted(here.rglob("*.py")):
        digest.update(str(src.relative_to(here)).encode())
        digest.update(src.read_bytes())
    # Under the user's NUMBA_CACHE_DIR when set (remembered, so re-imports do not nest), else ~/.cache.
    base_env = os.environ.get("WOODBAKE_NUMBA_BASE") or os.environ.get("NUMBA_CACHE_DIR")
    base = Path(base_env) if base_env else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "woodbake" / "numba"
    os.environ["WOODBAKE_NUMBA_BASE"] = str(base)
    folder = base / digest.hexdigest()[:16]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _room_for_kernels(folder)

        for old in base.iterdir():  # caches of other source versions unused for a week are dead weight
            if old != folder and old.is_dir() and len(old.name) == 16 and time.time() - old.stat().st_mtime > 7 * 86400:

                shutil.rmtree(old, ignore_errors=True)
        os.utime(folder)
    except OSError as exc:   # unwritable home: never numba's default (__pycache__ inside the installed package)
        import tempfile  # lazy: only without a writable cache folder
        folder = Path(tempfile.gettempdir()) / f"woodbake-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}" \
            / digest.hexdigest()[:16]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            return
        os.environ["WOODBAKE_CACHE_NOTE"] = (f"the kernel cache folder {base} cannot be written "
                                             f"({exc.strerror or exc}): using {folder} instead")
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # numba already configured itself: tell it directly
        sys.modules["numba"].config.CACHE_DIR = str(folder)


_numba_cache_dir()


# The Python API (see README "Pipelines"), imported on first use so `import bake` stays light
# and pool workers can size numba's threads before the kernels load.
_API = {
    "BakeOptions": "options", "BakeResult": "pipeline", "bake_mesh": "pipeline", "bake_file": "pipeline",
    "bake_batch": "app.batch", "expand_inputs": "app.batch", "plan_outputs": "app.batch",
    "load_settings": "app.config", "Settings": "app.config",
    "WoodbakeError": "errors", "UsageError": "errors",
}
__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:

        value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
