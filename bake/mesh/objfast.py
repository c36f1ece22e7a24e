"""A plain triangle OBJ read without trimesh (trimesh's import costs ~0.6 s of a small bake).

`read_obj` takes only the simplest files: `v x y z`, `vn x y z` and `f a b c` lines (every face plain
`a b c`, or every face `a//a b//b c//c` with the normal index equal to the vertex index), comments and
blank lines; anything else (texture coordinates, groups, objects, materials, polygons, negative
indices, odd spacing, a vertex the faces skip) returns None and the caller loads the file with trimesh.
What bake.mesh.load makes of it equals what it makes of `trimesh.load(path, process=False)` for such a
file, bit for bit (the same parsing calls; a file without normals gets bake.mesh.normals.vertex_normals
on either path): tests/mesh/test_objfast.py compares the two.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from bake.mesh.dedupe import duplicate_faces
from bake.mesh.normals import vertex_normals
from bake.mesh.objscan import NOT_PLAIN, scan_file


class _Visual:
    uv = None


class PlainMesh:
    """The trimesh Trimesh attributes bake.mesh.load.from_trimesh reads, for a plain OBJ."""

    plain_obj = True
    visual = _Visual()
    dropped = 0          # exact duplicate faces dropped (bake.mesh.dedupe), counted by the caller

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None):
        self.vertices = vertices
        self.faces = faces
        self._normals = normals
        self.file_normals = normals     # the file's `vn` normals, or None when it has none

    @property
    def vertex_normals(self) -> np.ndarray:
        if self._normals is None:
            self._normals = vertex_normals(self.vertices, self.faces)
        return self._normals


_OTHER = re.compile(r"^(?!v |vn |f |#|$)", re.M)                  # a line of any other kind
_THREE = re.compile(r"(?:[^ \n]+ [^ \n]+ [^ \n]+\n)*")                # rows of exactly three fields
_F_PLAIN = re.compile(r"(?:\d+ \d+ \d+\n)*")                         # a b c
_F_SAME = re.compile(r"(?:(\d+)//\1 (\d+)//\2 (\d+)//\3\n)*")        # a//a b//b c//c


def _rows(lines: list[str]) -> str:
    return "\n".join(lines) + "\n" if lines else ""


def _floats(lines: list[str]) -> np.ndarray:
    """trimesh's parse of v / vn values (obj._parse_vertices: joined, its exponent clean-up, fromstring)."""
    return np.fromstring(" ".join(lines).replace("+e", "e").replace("-e", "e"), sep=" ", dtype=np.float64)


def read_obj(path: str | Path) -> PlainMesh | None:
    """The mesh of a plain triangle OBJ (see the module docstring), or None for trimesh to read."""
    try:
        data, scanned = scan_file(path)   # compiled (bake.mesh.objscan); the regular expressions below when unsure
    except OSError:
        return None
    if scanned == NOT_PLAIN:
        return None
    if isinstance(scanned, tuple):
        v, n, f, fn = scanned
        if not len(v) or not len(f):
            return None
        return _plain(v, f, n if fn else None, fn, len(n))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    text = text.strip().replace("\r\n", "\n")
    if "\\" in text or "\r" in text or "\t" in text or _OTHER.search(text):
        return None
    vl = re.findall(r"^v (.*)$", text, re.M)
    nl = re.findall(r"^vn (.*)$", text, re.M)
    fl = re.findall(r"^f (.*)$", text, re.M)
    if not vl or not fl or not _THREE.fullmatch(_rows(vl)) or not _THREE.fullmatch(_rows(nl)):
        return None
    v = _floats(vl)
    if v.size != 3 * len(vl):
        return None
    v = v.reshape(-1, 3)
    rows = _rows(fl)
    if _F_PLAIN.fullmatch(rows):
        f = np.fromstring(" ".join(fl), sep=" ", dtype=np.int64)
        fn = False
    elif _F_SAME.fullmatch(rows):
        f = np.fromstring(" ".join(fl).replace("/", " "), sep=" ", dtype=np.int64)[::2]
        fn = True
    else:
        return None
    if f.size != 3 * len(fl):
        return None
    n = _floats(nl) if (fn and nl) else np.zeros(0)
    if n.size != 3 * len(nl) and fn:
        return None
    return _plain(v, f.reshape(-1, 3), n.reshape(-1, 3) if fn else None, fn, len(nl))


def _plain(v: np.ndarray, f: np.ndarray, n: np.ndarray | None, fn: bool, n_normals: int) -> PlainMesh | None:
    """The PlainMesh of parsed arrays (faces one-based), or None where trimesh would read it otherwise."""
    if f.min() < 1 or f.max() > len(v):
        return None
    f = f - 1
    normals = None
    if fn:
        top = int(f.max()) + 1
        if n_normals < top or top != len(v) or np.bincount(f.reshape(-1), minlength=top).min() == 0:
            return None   # trimesh would drop vertices or normals here: leave it to trimesh
        normals = n[:top]
    elif n_normals or np.bincount(f.reshape(-1), minlength=len(v)).min() == 0:
        return None   # normals the faces do not name, or a vertex no face uses (trimesh drops it)
    dup = duplicate_faces(f, len(v))          # before the normals: 10M copies of a face cost 40 s there
    mesh = PlainMesh(v, f[~dup] if dup.any() else f, normals)
    mesh.dropped = int(dup.sum())
    return mesh


_NEG = re.compile(rb"^f[ \t][^\n]*?(?<![\d.eE+-])-\d", re.M)   # a face line with a negative (relative) index


def absolute_indices(data: bytes) -> bytes | None:
    """An OBJ's text with its negative (relative) face indices made absolute (-1: the latest `v`,
    `vt` or `vn` before the line), or None when it has none (trimesh misreads relative indices)."""
    if not _NEG.search(data):
        return None
    counts = {b"v": 0, b"vt": 0, b"vn": 0}
    kinds = (b"v", b"vt", b"vn")
    out = []
    for line in data.split(b"\n"):
        head = line.split(None, 1)[0] if line.strip() else b""
        if head in counts:
            counts[head] += 1
        elif head in (b"f", b"l", b"p"):
            parts = line.split()
            for i in range(1, len(parts)):
                refs = parts[i].split(b"/")
                for k, r in enumerate(refs[:3]):
                    if r.startswith(b"-") and r[1:].isdigit():
                        refs[k] = str(counts[kinds[k]] + 1 + int(r)).encode()
                parts[i] = b"/".join(refs)
            line = b" ".join(parts)
        out.append(line)
    return b"\n".join(out)
