"""The woodbake program's own start and end (not the library's): a lighter numba set-up and an exit
without the interpreter's teardown. A program that imports bake keeps numba and its exit as they are."""

from __future__ import annotations

import atexit
import contextlib
import importlib
import importlib.util
import os
import sys


class NoCffiForNumba:
    """A one-shot import hook: while numba's typing registry (numba.core.typing.cffi_utils) runs its
    module code, `import cffi` fails, so numba sets up without CFFI support (11 ms of the first kernel
    load; woodbake's kernels call no CFFI functions). cffi itself stays importable afterwards."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        mod = sys.modules.get("numba.core.typing.cffi_utils")
        if mod is None:                        # numba's target set-up has not reached it yet
            return None
        if not hasattr(mod, "SUPPORTED"):      # its module code is running: its `import cffi` fails
            if name == "cffi":
                raise ImportError("cffi is not offered to numba in the woodbake program")
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not NoCffiForNumba]   # done: one shot
        return None


def on_import(name: str, run) -> bool:
    """Run module `name`'s code as `run(module, execute)` (`execute(module)` runs it) when it is first
    imported, by a one-shot import hook; False (nothing hooked) when it is imported already. So the
    program sets numba up without importing it before a verb needs it (`woodbake --version` imports none)."""
    if name in sys.modules:
        return False
    sys.meta_path.insert(0, _OnImport(name, run))
    return True


class _OnImport:
    """The import hook of `on_import`: `name`'s spec with its loader wrapped, then the hook is gone."""

    def __init__(self, name, run):
        self.name, self.run = name, run

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = _WrappedLoader(spec.loader, self.run)
        return spec


class _WrappedLoader:
    def __init__(self, loader, run):
        self.loader, self.run = loader, run

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        self.run(module, self.loader.exec_module)


def _claim_blas(module, execute) -> None:
    """numba.np.arraymath's module code with numba.np.linalg.ensure_blas claiming BLAS without importing
    scipy.linalg. arraymath only records at import whether BLAS is there (for np.dot and friends in
    compiled code, which woodbake's kernels do not use) and that import costs ~0.15 s CPU of every
    process that loads a kernel; scipy is a dependency, so the answer is the same. Compiled code that
    does use BLAS calls the real ensure_blas, restored at once."""
    linalg = importlib.import_module("numba.np.linalg")
    real = linalg.ensure_blas
    linalg.ensure_blas = lambda: None
    try:
        execute(module)
    finally:
        linalg.ensure_blas = real


def _no_extension_scan(module, execute) -> None:
    """numba.core.entrypoints marked as having scanned the installed packages for numba extensions."""
    execute(module)
    module._already_initialized = True


def light_numba_start() -> None:
    """The program's numba set-up: BLAS claimed without scipy (`_claim_blas`; WOODBAKE_LIGHT_BLAS=off keeps
    numba's check), no CFFI support (`NoCffiForNumba`) and no scan of the installed packages for numba
    extensions (numba.core.entrypoints, 16 ms of the first kernel load; woodbake's kernels use none).
    WOODBAKE_LIGHT_NUMBA=off keeps numba's own start."""
    if os.environ.get("WOODBAKE_LIGHT_BLAS") != "off":
        on_import("numba.np.arraymath", _claim_blas)
    if os.environ.get("WOODBAKE_LIGHT_NUMBA") == "off" or "numba.core.typing.cffi_utils" in sys.modules:
        return
    sys.meta_path.insert(0, NoCffiForNumba)
    if not on_import("numba.core.entrypoints", _no_extension_scan):
        sys.modules["numba.core.entrypoints"]._already_initialized = True


def quick_exit(code: int) -> None:
    """Flush, run the exit handlers, and end the process without the interpreter's teardown."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):   # a closed pipe (woodbake ... | head) is not an error here
            stream.flush()
    atexit._run_exitfuncs()
    os._exit(code)


def run_program(entry) -> None:
    """Run `entry()` as the woodbake program: numba's light start, then, once stdout and stderr are
    flushed and the exit handlers have run, os._exit with the exit status. Every file is written
    (atomically) by then, and the interpreter's shutdown (module teardown, collecting numba's and
    llvmlite's object graphs, OpenImageIO's leak report) is 0.1-0.35 s of every run that writes
    nothing. Not after a Dask batch: its clusters close from finalizers, so the process ends as usual."""
    light_numba_start()
    try:
        entry()
        code = 0
    except SystemExit as exc:
        if "distributed" in sys.modules:
            raise
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
        if isinstance(exc.code, str):
            sys.stderr.write(exc.code + "\n")
    if "distributed" not in sys.modules:
        quick_exit(code)
