"""Atomic file output: write to a temporary name in the target folder, then rename."""

from __future__ import annotations

import contextlib
import glob
import json
import math
import os
import signal
import stat
import sys
import tempfile
import threading
import time
from pathlib import Path

from bake.errors import UsageError, WoodbakeError


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike):
    """Yield a temporary path beside `target`; rename it onto `target` only on success.

    A crash or exception leaves no partial file behind and never touches an existing `target`.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise WoodbakeError(f"output folder {folder} does not exist: create it or choose another -o")
    if not os.access(folder, os.W_OK):
        raise WoodbakeError(f"output folder {folder} is not writable: choose another -o")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part" + target.suffix, dir=folder)
    except OSError as exc:
        raise WoodbakeError(f"output folder {folder} is not writable ({exc.strerror or exc}): choose another -o") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual permissions
    try:
        yield Path(tmp)
        with signals_deferred():
            check_interrupt()   # the commit point, as in write_set_atomic
            os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def probe_writable(folder: str | os.PathLike, option: str = "-o") -> None:
    """Create and remove a temporary file in `folder`: refuse an unwritable output before any work."""
    folder = Path(folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".woodbake-probe.", suffix=".part", dir=folder)
    except OSError as exc:
        raise WoodbakeError(f"output folder {folder} is not writable ({exc.strerror or exc}): choose another "
                            f"{option}") from None
    os.close(fd)
    os.unlink(tmp)


_INTERRUPTED = []   # set by `interrupt` (the program's SIGINT / SIGTERM handler): the run is to stop


RETRY_S = 0.05   # an interrupt that lands where it must not be raised is raised this long later
_NATIVE = ("numba", "llvmlite")   # packages whose native code calls back into Python (kernel loads, compiles)


def _unsafe(frame) -> bool:
    """Whether an exception raised at `frame` would land inside native code rather than unwind: an import
    (a native extension's module initialisation cut short aborts the process, nanobind: "Critical nanobind
    error") or numba's dispatcher loading or compiling a kernel ("returned a result with an exception set",
    or a crash later)."""
    roots = tuple(os.path.dirname(m.__file__) + os.sep for m in map(sys.modules.get, _NATIVE)
                  if m is not None and getattr(m, "__file__", None))
    while frame is not None:
        name = frame.f_code.co_filename
        if name.startswith("<frozen importlib._bootstrap") or (roots and name.startswith(roots)):
            return True
        frame = frame.f_back
    return False


def interrupt(signum=None, frame=None):
    """The woodbake program's SIGINT / SIGTERM handler: remember the interrupt (a library's bare `except:`
    may swallow the KeyboardInterrupt; `check_interrupt` at every stage and before any output is renamed
    into place raises it again), then raise it, unless that would land in native code (`_unsafe`): then
    it is raised from a timer (SIGALRM) that comes back every RETRY_S until the stack is clear."""
    if signum != getattr(signal, "SIGALRM", None):
        _INTERRUPTED.append(signum)
    if _unsafe(frame) and hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, interrupt)
        signal.setitimer(signal.ITIMER_REAL, RETRY_S)
        return
    raise KeyboardInterrupt


def work_done() -> None:
    """The program's outputs are all in place: SIGINT / SIGTERM from now on are ignored (the exit status
    is that of the work done), when the program's own handler (`interrupt`) is the one set."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError, OSError):   # not the main thread
            if signal.getsignal(sig) is interrupt:
                signal.signal(sig, signal.SIG_IGN)


def check_interrupt() -> None:
    """Raise KeyboardInterrupt when the run was interrupted, even if the first one was swallowed."""
    if _INTERRUPTED:
        raise KeyboardInterrupt


@contextlib.contextmanager
def signals_deferred():
    """Hold SIGINT and SIGTERM for the duration: one that comes meanwhile is only noted, and its handler
    runs on exit (Python's default SIGINT handler: KeyboardInterrupt there).

    Around code that must not be cut short between two steps (renaming the files of a set) or that
    would swallow the KeyboardInterrupt (a library's `except Exception` does not, but `except:` does).
    Python-level handlers, not a signal mask: another thread (numba's) would take a masked signal and
    the interpreter would still raise in the main thread. Off the main thread: nothing to hold."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list = []
    pid = os.getpid()
    alarm = (signal.SIGALRM,) if hasattr(signal, "SIGALRM") else ()   # the retry of `interrupt`
    sigs = (signal.SIGINT, signal.SIGTERM, *alarm)
    old = {s: signal.getsignal(s) for s in sigs}
    for s in sigs:
        signal.signal(s, lambda signum, frame: came.append((signum, frame)))
    try:
        yield
    finally:
        for s in sigs:
            signal.signal(s, old[s] if os.getpid() == pid else signal.SIG_DFL)
        if came and os.getpid() == pid:   # a forked child starts with the default actions, nothing held
            signum, frame = came[0]
            handler = old[signum]
            if callable(handler):
                handler(signum, frame)
            elif handler == signal.SIG_DFL and signum == signal.SIGINT:
                raise KeyboardInterrupt
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), signum)   # its default action, now


def write_set_atomic(files: dict, last: str | os.PathLike | None = None) -> list[str]:
    """Write the files {path: bytes} as one set: every one to a temporary file beside it first, then all
    renamed with SIGINT / SIGTERM held, `last` (the main output, whose presence vouches for the set) last.
    An interrupt or a failure before the renames leaves every old file as it was and no temporary file."""
    items = [(Path(p), data) for p, data in files.items()]
    if last is not None:
        items.sort(key=lambda it: os.path.abspath(it[0]) == os.path.abspath(last))
    staged: list[tuple[Path, Path]] = []
    try:
        for target, data in items:
            folder = target.parent if str(target.parent) else Path(".")
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part" + target.suffix, dir=folder)
            except OSError as exc:
                raise WoodbakeError(f"output folder {folder} is not writable ({exc.strerror or exc}): choose "
                                    "another -o") from None
            staged.append((Path(tmp), target))
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        with signals_deferred():
            check_interrupt()   # the commit point: interrupted before it, nothing is replaced
            for tmp, target in staged:
                os.replace(tmp, target)
            staged = []
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
    return [str(t) for t, _ in items]


PART_MARK = ".part"


def clean_stale_parts(targets, older_than_s: float = 300.0) -> int:
    """Remove the temporary files (`.<name>.*.part*`) a killed run left beside `targets`, when older than
    `older_than_s` (a live writer's are seconds old); returns how many went."""
    gone, now = 0, time.time()
    for target in targets:
        target = Path(target)
        folder = target.parent if str(target.parent) else Path(".")
        with contextlib.suppress(OSError):
            for q in folder.glob(f".{glob_escape(target.name)}.*{PART_MARK}*"):
                with contextlib.suppress(OSError):
                    if q.is_file() and now - q.stat().st_mtime > older_than_s:
                        q.unlink()
                        gone += 1
    return gone


def glob_escape(name: str) -> str:
    return glob.escape(name)


def write_bytes_atomic(target: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `target` atomically."""
    with atomic_path(target) as tmp:
        Path(tmp).write_bytes(data)


def check_input_file(path: str | os.PathLike, what: str) -> None:
    """Refuse, before reading a byte, an input that is no regular file (a device such as /dev/zero, a FIFO,
    a socket): reading one never ends or never returns. One line naming it."""
    try:
        st = os.stat(path)
    except OSError:
        return   # missing: the caller's own line
    if not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
        kind = "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else \
            "a pipe (FIFO)" if stat.S_ISFIFO(st.st_mode) else "a socket or special file"
        raise UsageError(f"{what} {path} is {kind}, not a regular file: pass a file")


# ----------------------------------------------------------------------------- strict JSON

def finite_or_none(obj):
    """`obj` as plain JSON values: every NaN or infinite float becomes None (JSON null), tuples
    become lists and numpy scalars and arrays Python numbers and lists. Applied where a value
    can be undefined (e.g. a gap between charts when there is one chart), so the writers can be strict."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    tolist = getattr(obj, "tolist", None)   # numpy scalar or array
    if tolist is not None:
        return finite_or_none(tolist())
    return obj


def dumps_json(obj, indent: int | None = 2, **kw) -> str:
    """The one JSON writer of woodbake: strict JSON (`allow_nan=False`: a NaN or infinity is a bug
    to fix at its source, never the invalid tokens NaN / Infinity in a file)."""
    return json.dumps(obj, indent=indent, allow_nan=False, **kw)


def write_json_atomic(target: str | os.PathLike, obj, indent: int | None = 2) -> None:
    """Write `obj` as strict JSON (and a final newline) to `target` atomically."""
    write_bytes_atomic(target, (dumps_json(obj, indent=indent) + "\n").encode())


def available_memory() -> int:
    """MemAvailable in bytes (Linux /proc/meminfo), 0 when unknown: the budgets checked before work."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0
