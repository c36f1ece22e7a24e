"""The files a mesh refers to (an OBJ's mtllib and its maps, a glTF's buffer and image uris), and
which of them stay inside the mesh's folder.

Assets are untrusted: a reference that is a URL, an absolute path, a path leading out of the mesh's
folder (`..`, a symlink) or no regular file (a device, a FIFO) is never read, on any engine, unless the
user passes --allow-outside-refs (URLs and non-regular files are never read even then). The loader and
the Dask client (`bake.app.dask`) both ask `scan`; `note` is the one line that says what was left out.
"""

from __future__ import annotations

import json
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from bake.errors import WoodbakeError
from bake.mesh.objscan import scan_file

NOTE_MARK = "outside the mesh's folder"   # in the note's text: bake.app.progress shows such notes
_OBJ_REF = re.compile(r"^[ \t]*mtllib[ \t]+(.+?)[ \t]*$", re.M)
_MTL_MAP = re.compile(r"^[ \t]*(map_\w+|bump|disp|decal|refl|norm)[ \t]+(?:-\S+[ \t]+(?:\S+[ \t]+)*?)?(\S[^\r\n]*?)[ \t]*$",
                      re.M | re.I)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:")   # http:, file:, ... (one letter: a Windows drive)
MAX_MTL_BYTES = 16 << 20                            # an MTL larger than this is not a material file


@dataclass(frozen=True)
class Ref:
    """One reference of a mesh: its kind (mtllib, map_Kd, buffer, image), the name as written, the file
    it names (None for a URL) and, when it is not to be read, why (else None)."""

    kind: str
    name: str
    path: Path | None
    refused: str | None = None

    @property
    def readable(self) -> bool:
        return self.refused is None and self.path is not None and self.path.is_file()


def _judge(base: Path, name: str, allow_outside: bool, folder: Path | None = None) -> tuple[Path | None, str | None]:
    """(the file `name` names relative to `base`, why it may not be read or None): it must stay in
    `folder` (default `base`), the mesh's folder."""
    if _SCHEME.match(name) and not re.match(r"^[A-Za-z]:[\\/]", name):
        return None, "a URL"
    raw = Path(name.replace("\\", "/")) if not os.path.isabs(name) else Path(name)
    absolute = raw.is_absolute() or name.startswith(("\\", "/")) or re.match(r"^[A-Za-z]:", name) is not None
    root = (folder or base).resolve()
    try:
        path = (base.resolve() / raw).resolve()
    except (OSError, RuntimeError, ValueError):   # a symlink loop, a NUL byte
        return None, "not a readable path"
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode):
        return path, "not a regular file (a device or a pipe)"
    if absolute and not path.is_relative_to(root):
        return path, None if allow_outside else "an absolute path outside the mesh's folder"
    if not path.is_relative_to(root):
        return path, None if allow_outside else "a path leading outside the mesh's folder"
    return path, None


def _obj_refs(path: Path, text: str, allow_outside: bool) -> list[Ref]:
    refs: list[Ref] = []
    folder = path.parent
    for line in _OBJ_REF.findall(text):
        names = [line] if (folder / line).is_file() else line.split()   # a name with spaces, else several names
        for name in names:
            target, why = _judge(folder, name, allow_outside)
            ref = Ref("mtllib", name, target, why)
            if ref in refs:
                continue
            refs.append(ref)
            if not ref.readable:
                continue
            with open(target, "rb") as fh:
                mtl = fh.read(MAX_MTL_BYTES).decode("utf-8", "replace")
            for kind, tex in _MTL_MAP.findall(mtl):
                tex = tex.strip()
                cands = [tex] + ([tex.split()[-1]] if len(tex.split()) > 1 else [])
                for cand in cands:   # the whole rest of the line, else its last word (after options)
                    t_path, t_why = _judge(target.parent, cand, allow_outside, folder)
                    r = Ref(kind, cand, t_path, t_why)
                    if r.readable or cand == cands[-1]:
                        if r not in refs:
                            refs.append(r)
                        break
    return refs


def _gltf_refs(path: Path, doc: dict, allow_outside: bool) -> list[Ref]:
    refs: list[Ref] = []
    for kind in ("buffers", "images"):
        items = doc.get(kind, []) if isinstance(doc, dict) else []
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if not isinstance(uri, str) or uri.startswith("data:"):
                continue
            target, why = _judge(path.parent, unquote(uri), allow_outside)
            ref = Ref(kind[:-1], uri, target, why)
            if ref not in refs:
                refs.append(ref)
    return refs


def _gltf_doc(path: Path, data: bytes) -> dict | None:
    """The JSON of a .gltf or a .glb (its first chunk), or None when it does not parse (the loader says so)."""
    try:
        if data[:4] == b"glTF":
            n = int.from_bytes(data[12:16], "little")
            return json.loads(data[20:20 + n].decode("utf-8"))
        return json.loads(data.decode("utf-8-sig"))
    except (ValueError, UnicodeDecodeError):
        return None


def scan(path: str | os.PathLike, data: bytes | None = None, allow_outside: bool = False) -> list[Ref]:
    """Every file reference of the mesh file `path` (its bytes `data`, read when None), judged."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".gltf", ".glb"):
        return []
    if data is None and suffix == ".obj":
        data, scanned = scan_file(path)
        if isinstance(scanned, tuple):
            return []            # a plain OBJ (bake.mesh.objscan): v, vn and f lines only, no mtllib
    if data is None:
        data = path.read_bytes()
    if suffix == ".obj":
        return _obj_refs(path, data.decode("utf-8", "replace"), allow_outside)
    doc = _gltf_doc(path, data)
    return _gltf_refs(path, doc, allow_outside) if isinstance(doc, dict) else []


def _quoted(name: str) -> str:
    return repr(name) if any(c in name for c in " \n\r\t") else name


def note(refs: list[Ref]) -> str | None:
    """The one line that names the references not read (None when every one was fine)."""
    bad = [r for r in refs if r.refused is not None and r.kind != "buffer"]
    if not bad:
        return None
    listed = ", ".join(f"{r.kind} {_quoted(r.name)} ({r.refused})" for r in bad[:4])
    more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
    return (f"ignored {len(bad)} file reference{'s' if len(bad) > 1 else ''} {NOTE_MARK} or unsafe (not read): "
            f"{listed}{more}: put the files beside the mesh, or pass --allow-outside-refs to read them")


def check(path: str | os.PathLike, allow_outside: bool = False) -> tuple[list[Ref], str | None]:
    """(the references of `path`, the note of those not read); a glTF buffer that may not be read is
    an error (the geometry is in it): one line naming it and the fix."""
    path = Path(path)
    refs = scan(path, allow_outside=allow_outside)
    for r in refs:
        if r.kind == "buffer" and r.refused is not None:
            hint = "" if r.refused == "a URL" or r.refused.startswith("not ") else \
                ", or pass --allow-outside-refs to read it"
            raise WoodbakeError(f"mesh {path}: its buffer uri {_quoted(r.name)} is {r.refused}: not read: put the "
                                f"buffer beside the mesh{hint}")
    return refs, note(refs)


def shipped(path: str | os.PathLike, data: bytes, allow_outside: bool = False) -> list[Path]:
    """The files a Dask worker needs beside the mesh: the readable references, and nothing else."""
    out: list[Path] = []
    for r in scan(path, data, allow_outside):
        if r.readable and r.path not in out:
            out.append(r.path)
    return out
