"""Calls run side by side in forked children (several xatlas packings at once, one per core).

Each child computes one call, sends its pickled result through a pipe and leaves with os._exit, so
nothing it holds is destroyed (xatlas's Atlas destructor was seen to deadlock: bake.atlas.pack,
`pack_xatlas_isolated`). A child that has not answered by the deadline is killed. Results come back
in the order of the calls, each ("ok", value) or ("error", text).
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import time

from bake.children import die_with_parent
from bake.files import signals_deferred


def run_forked(calls, timeout: float) -> list:
    """[(fn, args, kwargs), ...] -> [("ok", value) | ("error", text), ...], all children at once.
    Without fork (Windows), the calls run one after another in this process."""
    if not hasattr(os, "fork"):
        out = []
        for fn, args, kw in calls:
            try:
                out.append(("ok", fn(*args, **kw)))
            except Exception as exc:  # noqa: BLE001 - reported like a child's error
                out.append(("error", f"{type(exc).__name__}: {exc}"))
        return out
    kids = []
    parent = os.getpid()
    for fn, args, kw in calls:
        r, w = os.pipe()
        with signals_deferred():   # an interrupt now: the parent's, after the fork
            pid = os.fork()
        if pid == 0:                                   # the child: compute, send, leave without cleanup
            status = 1
            try:
                die_with_parent()
                if os.getppid() != parent:             # the parent died before the request took effect
                    os._exit(1)
                os.close(r)
                try:
                    data = pickle.dumps(("ok", fn(*args, **kw)))
                except BaseException as exc:           # noqa: BLE001 - carried to the parent as text
                    data = pickle.dumps(("error", f"{type(exc).__name__}: {exc}"))
                with os.fdopen(w, "wb") as f:
                    f.write(data)
                status = 0
            finally:
                os._exit(status)
        os.close(w)
        kids.append((pid, r))
    deadline = time.monotonic() + timeout
    chunks = {r: [] for _pid, r in kids}
    open_fds = {r for _pid, r in kids}
    while open_fds:
        left = deadline - time.monotonic()
        ready = select.select(list(open_fds), [], [], max(left, 0))[0] if left > 0 else []
        if not ready:
            break
        for r in ready:
            chunk = os.read(r, 1 << 20)
            if chunk:
                chunks[r].append(chunk)
            else:
                open_fds.discard(r)
    out = []
    for pid, r in kids:
        if r in open_fds:                              # no answer in time
            os.kill(pid, signal.SIGKILL)
        os.close(r)
        os.waitpid(pid, 0)
        if r in open_fds:
            out.append(("error", f"no answer within {timeout:g} s"))
        elif chunks[r]:
            try:
                out.append(pickle.loads(b"".join(chunks[r])))
            except Exception as exc:  # noqa: BLE001 - a truncated answer
                out.append(("error", f"unreadable answer: {exc}"))
        else:
            out.append(("error", "the child died"))
    return out
