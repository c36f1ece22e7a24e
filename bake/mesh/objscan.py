"""A compiled scan of a plain triangle OBJ (bake.mesh.objfast's subset: `v`, `vn`, `f a b c` or
`f a//a b//b c//c`, comments, blank lines) in one pass over its bytes: ~50x faster than the regular
expressions it replaces on a 53 MB file. Numbers are read exactly: a decimal of at most 15 significant
digits and an exponent within +-22 is m * 10^e or m / 10^-e of two exact doubles, one correctly
rounded operation, so it equals strtod's (numpy's) parse bit for bit; anything else (longer
mantissas, nan, odd signs) answers FALLBACK and the caller parses the file the slow, sure way."""

from __future__ import annotations

import os

import numpy as np
from numba import njit

OK, NOT_PLAIN, FALLBACK = 0, 1, 2
_POW10 = np.array([10.0 ** k for k in range(23)])   # exact doubles 1e0 .. 1e22


@njit(cache=True)
def _number(buf, i, n, pow10):
    """(value, next index, ok) of the float token at i (ending at a space or a newline)."""
    neg = False
    if i < n and (buf[i] == 45 or buf[i] == 43):        # - +
        neg = buf[i] == 45
        i += 1
    m = 0
    digits = 0       # significant digits kept in m
    scale = 0        # decimal exponent of m
    seen = 0
    while i < n and 48 <= buf[i] <= 57:
        if m > 0 or buf[i] != 48:
            digits += 1
        m = m * 10 + (buf[i] - 48)
        seen += 1
        i += 1
        if digits > 15:
            return 0.0, i, False
    if i < n and buf[i] == 46:                          # .
        i += 1
        while i < n and 48 <= buf[i] <= 57:
            if m > 0 or buf[i] != 48:
                digits += 1
            m = m * 10 + (buf[i] - 48)
            scale -= 1
            seen += 1
            i += 1
            if digits > 15:
                return 0.0, i, False
    if seen == 0:
        return 0.0, i, False
    if i < n and (buf[i] == 101 or buf[i] == 69):      # e E
        i += 1
        eneg = False
        if i < n and (buf[i] == 45 or buf[i] == 43):
            eneg = buf[i] == 45
            i += 1
        e = 0
        ed = 0
        while i < n and 48 <= buf[i] <= 57:
            e = e * 10 + (buf[i] - 48)
            ed += 1
            i += 1
            if ed > 4:
                return 0.0, i, False
        if ed == 0:
            return 0.0, i, False
        scale += -e if eneg else e
    if i < n and buf[i] != 32 and buf[i] != 10:
        return 0.0, i, False
    if m == 0:
        v = 0.0
    elif scale >= 0:
        if scale > 22:
            return 0.0, i, False
        v = float(m) * pow10[scale]
    else:
        if scale < -22:
            return 0.0, i, False
        v = float(m) / pow10[-scale]
    return (-v if neg else v), i, True


@njit(cache=True)
def _int(buf, i, n):
    """(value, next index, digits) of the unsigned integer at i."""
    v = 0
    d = 0
    while i < n and 48 <= buf[i] <= 57:
        v = v * 10 + (buf[i] - 48)
        d += 1
        i += 1
        if d > 17:
            return v, i, 0
    return v, i, d


@njit(cache=True)
def _triple(buf, i, n, pow10, out, at):
    """Three numbers separated by single blanks up to the end of the line, from buf[i] into out[at:at + 3]:
    (index after the line, OK / NOT_PLAIN: another layout / FALLBACK: a number this scan cannot read)."""
    for k in range(3):
        x, i, ok = _number(buf, i, n, pow10)
        if not ok:
            return i, FALLBACK
        out[at + k] = x
        if k < 2:
            if i >= n or buf[i] != 32:
                return i, NOT_PLAIN
            i += 1
    if i < n and buf[i] != 10:
        return i, NOT_PLAIN
    return i + 1, OK


@njit(cache=True)
def scan(buf, pow10):
    """(status, vertices (V*3,), normals (N*3,), faces (F*3,) one-based, face mode 0 plain / 1 a//a)."""
    n = buf.shape[0]
    nl = 0
    for i in range(n):
        if buf[i] == 10:
            nl += 1
    cap = nl + 1
    vs = np.empty(3 * cap)
    ns = np.empty(3 * cap)
    fs = np.empty(3 * cap, np.int64)
    nv = 0
    nn = 0
    nf = 0
    mode = -1
    i = 0
    while i < n:
        c = buf[i]
        if c == 10:                                     # blank line
            i += 1
            continue
        if c == 35:                                     # comment
            while i < n and buf[i] != 10:
                i += 1
            i += 1
            continue
        if c == 118 and i + 1 < n and buf[i + 1] == 32:            # "v "
            i, status = _triple(buf, i + 2, n, pow10, vs, 3 * nv)
            if status != OK:
                return status, vs[:0], ns[:0], fs[:0], mode
            nv += 1
            continue
        if c == 118 and i + 2 < n and buf[i + 1] == 110 and buf[i + 2] == 32:   # "vn "
            i, status = _triple(buf, i + 3, n, pow10, ns, 3 * nn)
            if status != OK:
                return status, vs[:0], ns[:0], fs[:0], mode
            nn += 1
            continue
        if c == 102 and i + 1 < n and buf[i + 1] == 32:            # "f "
            i += 2
            for k in range(3):
                a, i, d = _int(buf, i, n)
                if d == 0:
                    return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
                m = 0
                if i + 1 < n and buf[i] == 47 and buf[i + 1] == 47:    # a//a
                    b, i, d = _int(buf, i + 2, n)
                    if d == 0 or b != a:
                        return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
                    m = 1
                if mode < 0:
                    mode = m
                elif mode != m:
                    return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
                fs[3 * nf + k] = a
                if k < 2:
                    if i >= n or buf[i] != 32:
                        return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
                    i += 1
            if i < n and buf[i] != 10:
                return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
            nf += 1
            i += 1
            continue
        return NOT_PLAIN, vs[:0], ns[:0], fs[:0], mode
    return OK, vs[:3 * nv], ns[:3 * nn], fs[:3 * nf], mode


def scan_obj(data: bytes):
    """`scan` of an OBJ's bytes, normalised as objfast does (stripped, CRLF as LF); None for FALLBACK
    or NOT_PLAIN (the caller decides), else (vertices (V, 3), normals (N, 3), faces (F, 3) one-based,
    same-index normals)."""
    text = data.strip().replace(b"\r\n", b"\n")
    if not text.isascii() or b"\\" in text or b"\r" in text or b"\t" in text:
        return None
    status, v, nrm, f, mode = scan(np.frombuffer(text + b"\n", np.uint8), _POW10)
    if status != OK:
        return status
    return v.reshape(-1, 3), nrm.reshape(-1, 3), f.reshape(-1, 3), mode == 1


_LAST: dict = {}   # scan_file's one entry: the file last scanned, by its identity


def scan_file(path) -> tuple[bytes, object]:
    """(the bytes of the OBJ at `path`, their `scan_obj`), scanned once per file: the checks before
    loading (bake.mesh.sanity, bake.mesh.refs) and the loader (bake.mesh.objfast) share it, where each
    read and scanned a 53 MB file again. Keyed by the file's device, inode, size and modification time;
    `forget` drops it."""
    st = os.stat(path)
    key = (os.path.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    if _LAST.get("key") != key:
        with open(path, "rb") as fh:
            data = fh.read()
        _LAST.clear()
        _LAST.update(key=key, value=(data, scan_obj(data)))
    return _LAST["value"]


def forget() -> None:
    """Drop `scan_file`'s entry (its bytes and arrays), once the mesh is loaded."""
    _LAST.clear()
