"""Atomic file output: write to a temporary name in the target folder, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import WoodbakeError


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
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def probe_writable(folder: str | os.PathLike) -> None:
    """Create and remove a temporary file in `folder`: refuse an unwritable output before any work."""
    folder = Path(folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".woodbake-probe.", suffix=".part", dir=folder)
    except OSError as exc:
        raise WoodbakeError(f"output folder {folder} is not writable ({exc.strerror or exc}): choose another -o") from None
    os.close(fd)
    os.unlink(tmp)


def write_bytes_atomic(target: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `target` atomically."""
    with atomic_path(target) as tmp:
        Path(tmp).write_bytes(data)
