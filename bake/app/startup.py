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


class LightBlasCheck:
    """A one-shot import hook: while numba.np.arraymath runs its module code, numba.np.linalg.ensure_blas
    claims BLAS without importing scipy.linalg. arraymath only records at import whether
    BLAS is there (for np.dot and friends in compiled code, which woodbake's kernels do not use) and
    that import costs ~0.15 s CPU of every process that loads a kernel; scipy is a dependency, so the
    answer is the same. Compiled code that does use BLAS calls the real ensure_blas, restored at once."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name != "numba.np.arraymath" or os.environ.get("WOODBAKE_LIGHT_BLAS") == "off":
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not LightBlasCheck]
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = _ClaimBlas(spec.loader)
        return spec


class _ClaimBlas:
    """The loader of numba.np.arraymath with ensure_blas a no-op while the module code runs."""

    def __init__(self, loader):
        self.loader = loader

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        linalg = importlib.import_module("numba.np.linalg")
        real = linalg.ensure_blas
        linalg.ensure_blas = lambda: None
        try:
            self.loader.exec_module(module)
        finally:
            linalg.ensure_blas = real


def light_numba_start() -> None:
    """The program's numba set-up: no CFFI support (`NoCffiForNumba`) and no scan of the installed
    packages for numba extensions (numba.core.entrypoints, 16 ms of the first kernel load; woodbake's
    kernels use none). WOODBAKE_LIGHT_NUMBA=off keeps numba's own start."""
    if "numba.np.arraymath" not in sys.modules and os.environ.get("WOODBAKE_LIGHT_BLAS") != "off":
        sys.meta_path.insert(0, LightBlasCheck)
    if os.environ.get("WOODBAKE_LIGHT_NUMBA") == "off" or "numba.core.typing.cffi_utils" in sys.modules:
        return
    sys.meta_path.insert(0, NoCffiForNumba)
    after_import("numba.core.entrypoints", _no_extension_scan)


def _no_extension_scan(entrypoints) -> None:
    entrypoints._already_initialized = True


def after_import(name: str, then) -> None:
    """`then(module)` once module `name` is imported: at once if it is, else by a one-shot import hook
    (so the program does not import numba before a verb needs it: `woodbake --version` imports none)."""
    if name in sys.modules:
        then(sys.modules[name])
        return
    sys.meta_path.insert(0, _AfterImport(name, then))


class _AfterImport:
    """The import hook of `after_import`: finds `name`'s spec, wraps its loader to call `then` after it."""

    def __init__(self, name, then):
        self.name, self.then = name, then

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = _ThenLoader(spec.loader, self.then)
        return spec


class _ThenLoader:
    def __init__(self, loader, then):
        self.loader, self.then = loader, then

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        self.loader.exec_module(module)
        self.then(module)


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
