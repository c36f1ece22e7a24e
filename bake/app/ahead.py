"""A first run's compile time shared between two cores: while this process unwraps and rasterises, a
forked child bakes one face of the same mesh and so compiles the texture stage's kernels into numba's
cache; the bake stage waits for it and then loads them. A program-only trick: a pipeline `Watch`.

The child bakes one face of the repaired mesh (all its vertices, so the placement, scale and eq. 7
decision are the same; its own UVs, at AHEAD_RESOLUTION^2), stops after the bake stage and throws
the result away. Nothing starts with the kernels cached, on one core, off Linux (fork is unsafe on
macOS), with other threads in this process (a lock they hold would stay held in the child), in a
pool worker (its siblings use the other cores) or with WOODBAKE_COMPILE_AHEAD=off
(=always: even when cached, for tests).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from dataclasses import replace

import numpy as np

from bake.files import signals_deferred
from bake.mesh import load as mesh_mod
from bake.options import BakeOptions
from bake.pipeline.run import MESH_STAGES, run_stages
from bake.app.kernel_cache import kernels_cached
from bake.texture.pad import fill_empty

AHEAD_RESOLUTION = 64   # the child's texture: the kernels' types do not depend on its size
AHEAD_WAIT_S = 300.0     # longest wait for the child (its tile kernel compiles in 15-40 s)


class CompileAhead:
    """The compile-ahead as a pipeline Watch: forks after the repair stage, waits before the bake
    stage; `stop` (also on leaving a `with` block) ends a child the bake no longer needs, once."""

    def __init__(self):
        self.pid: int | None = None

    def started(self, stage: str, values: dict) -> None:
        if stage == "bake":
            self.wait()

    def finished(self, stage: str, values: dict) -> None:
        if stage == "repair" and self.pid is None:
            self.pid = start(values["mesh"], values["options"])

    def __enter__(self) -> "CompileAhead":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def wait(self) -> None:
        """Compile the push-pull kernels here (a 4^2 fill of the bake's types), then wait for the child;
        past AHEAD_WAIT_S (stuck) it is stopped and this process compiles what it needs itself."""
        if self.pid is None:
            return
        fill_empty(np.zeros((4, 4, 3), np.uint8), np.eye(4, dtype=np.uint8))
        deadline = time.monotonic() + AHEAD_WAIT_S
        while time.monotonic() < deadline:
            try:
                if os.waitpid(self.pid, os.WNOHANG)[0]:
                    self.pid = None
                    return
            except ChildProcessError:
                self.pid = None
                return
            time.sleep(0.02)
        self.stop()

    def stop(self) -> None:
        """Stop the child if it still runs (the bake failed before needing it) and reap it."""
        if self.pid is None:
            return
        pid, self.pid = self.pid, None
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
            os.waitpid(pid, 0)


def wanted(mesh: mesh_mod.MeshData) -> bool:
    """Whether a compile-ahead child would help here (see the module's docstring)."""
    mode = os.environ.get("WOODBAKE_COMPILE_AHEAD", "auto")   # auto | off | always (tests: even when cached)
    mp = sys.modules.get("multiprocessing")
    if mode == "off" or not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2 or len(mesh.faces) == 0:
        return False
    return mode == "always" or not (kernels_cached() or threading.active_count() > 1
                                    or (mp is not None and mp.parent_process() is not None))


def start(mesh: mesh_mod.MeshData, options: BakeOptions) -> int | None:
    """Fork the child that bakes one face of `mesh` with `options`; its pid, or None (nothing started)."""
    if not wanted(mesh):
        return None
    uv = np.zeros((len(mesh.vertices), 2))
    uv[mesh.faces[0]] = ((0.1, 0.1), (0.9, 0.1), (0.1, 0.9))
    one = mesh_mod.MeshData(mesh.vertices, mesh.faces[:1], mesh.normals, uv, mesh.name)
    tiny = replace(options, resolution=AHEAD_RESOLUTION, padding=min(options.padding, 8), uv="keep", repair=False,
                   per_part=False)
    try:
        with signals_deferred():   # an interrupt now: the parent's, after the fork
            pid = os.fork()
    except OSError:
        return None
    if pid:
        return pid
    try:   # the child: quiet, no files, and out without the interpreter's teardown
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        run_stages(MESH_STAGES, {"loaded": one, "options": tiny, "suffix": ".obj", "progress": None, "key": None},
                   until="bake")
    finally:
        os._exit(0)
