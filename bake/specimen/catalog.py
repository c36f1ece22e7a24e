"""The specimen catalogue: the bundled specimens (package data) and the user's own library
($WOODBAKE_SPECIMENS), each a folder of images and a catalog.json; finding a specimen by name or
path, listing it, and adding a photo to the user library."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from bake.errors import UsageError, WoodbakeError
from bake.files import dumps_json, finite_or_none
from bake.specimen.centreline import detect_centre_u
from bake.specimen.image import image_size, read_image, to_linear

CATALOG_NAME = "catalog.json"
KINDS = ("radial", "disc")
_PACKAGE_DIR = Path(__file__).resolve().parents[1]   # bake/


def bundled_dir() -> Path:
    """Where the bundled specimens are: `bake/specimens` inside an installed package (wheel or
    sdist install, package data of `bake.specimens`), else the top-level `specimens/` folder of a
    source checkout or editable install (the package's parent holds pyproject.toml)."""

    packaged = Path(str(resources.files("bake").joinpath("specimens")))
    if (packaged / CATALOG_NAME).is_file():
        return packaged
    checkout = _PACKAGE_DIR.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / "specimens" / CATALOG_NAME).is_file():
        return checkout / "specimens"
    return packaged


BUNDLED_DIR = bundled_dir()


def user_library_dir() -> Path:
    """The user's specimen folder: $WOODBAKE_SPECIMENS, else the XDG data directory."""
    env = os.environ.get("WOODBAKE_SPECIMENS")
    if env:
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "woodbake" / "specimens"


def read_catalog(folder: Path) -> list[dict]:
    """Entries of a library folder's catalogue (empty when it has none)."""
    path = Path(folder) / CATALOG_NAME
    if not path.is_file():
        return []
    try:
        entries = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise WoodbakeError(f"specimen catalogue {path} is unreadable ({exc}): fix or delete it") from None
    for e in entries:
        e["path"] = str((Path(folder) / e["file"]).resolve())
    return entries


def catalog() -> list[dict]:
    """Bundled then user specimens; the first bundled entry is the default."""
    bundled = [dict(e, source="bundled") for e in read_catalog(BUNDLED_DIR)]
    user = [dict(e, source="user") for e in read_catalog(user_library_dir())]
    return bundled + user


def default_specimen_name() -> str:
    """The name of the first bundled specimen, the one a bake uses when none is named."""
    entries = read_catalog(BUNDLED_DIR)
    if not entries:
        raise WoodbakeError(f"no bundled specimens in {BUNDLED_DIR}: the installation is incomplete (reinstall "
                            "woodbake; in a source checkout run `python -m bake.specimen.procedural --all`)")
    return entries[0]["name"]


def resolve(name_or_path: str | None) -> dict:
    """Catalogue entry for a specimen name, or a bare entry for an image path."""
    if name_or_path is None:
        name_or_path = default_specimen_name()
    for e in catalog():
        if e["name"] == name_or_path:
            return e
    p = Path(name_or_path)
    if p.exists() or p.suffix:
        return {"name": None, "path": str(p), "kind": None, "centre_u": None, "width_m": None}   # kind: unknown
    names = ", ".join(e["name"] for e in catalog()) or "none"
    raise UsageError(f"unknown specimen {name_or_path!r}: pass an image path or one of: {names}")


def entry_summary(e: dict) -> dict:
    """A catalogue entry as `woodbake specimens list --json` prints it (image size read from the file header)."""
    w, h = image_size(e["path"])
    out = {"name": e["name"], "path": e["path"], "kind": e.get("kind", "radial"), "width_px": w, "height_px": h,
           "centre_u": e.get("centre_u"), "width_m": e.get("width_m"), "label": e.get("label"),
           "description": e.get("description"), "source": e.get("source")}
    for k in ("centre_detected", "centre_confidence", "pith", "pith_detected"):
        if k in e:
            out[k] = e[k]
    return finite_or_none(out)


def _replace_from(folder: Path, prefix: str, suffix: str, write) -> Path:
    """A temporary file in `folder` filled by `write(path)`, made readable (0644) and renamed to what
    `write` returns; the temporary file never stays behind."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=suffix)
    os.close(fd)
    try:
        dst = write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return dst


def _measured_entry(px: np.ndarray, is_linear: bool, entry: dict, centre_u: float | None,
                    pith: tuple[float, float] | None) -> None:
    """Fill in `entry`'s centre line (radial) or pith (disc): the given one if it lies in the image,
    else detected now."""
    h, w = px.shape[:2]
    if entry["kind"] == "radial":
        if centre_u is None:
            cu, conf = detect_centre_u(np.sqrt(np.clip(to_linear(px, is_linear), 0, None)))
            entry.update(centre_u=round(float(cu), 2), centre_detected=True, centre_confidence=round(conf, 3))
        else:
            if not 0 < centre_u < w:
                raise UsageError(f"--centre-u {centre_u:g} lies outside the {w} px wide image")
            entry["centre_u"] = float(centre_u)
    elif pith is None:
        from bake.specimen.disc import detect_pith  # lazy: the disc code only for end-grain photos (start-up of every bake)
        x, y, _conf = detect_pith(px)
        entry.update(pith=[round(x, 1), round(y, 1)], pith_detected=True)
    else:
        if not (0 <= pith[0] < w and 0 <= pith[1] < h):
            raise UsageError(f"--pith {pith[0]:g},{pith[1]:g} lies outside the {w}x{h} px image")
        entry["pith"] = [float(pith[0]), float(pith[1])]


def add_specimen(path: str | os.PathLike, name: str, width_m: float | None = None, centre_u: float | None = None,
                 kind: str = "radial", pith: tuple[float, float] | None = None, label: str | None = None,
                 description: str | None = None) -> dict:
    """Copy an image into the user library (atomically) and add its catalogue entry; returns the entry.

    A radial specimen without `centre_u` gets its centre line detected now, a disc without `pith` its pith.
    """

    if not name or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise UsageError(f"specimen name {name!r} is not allowed: use letters, digits, '_', '-', '.'")
    if kind not in KINDS:
        raise UsageError(f"--kind {kind!r} is unknown: use radial or disc")
    if width_m is not None and not (width_m > 0 and np.isfinite(width_m)):
        raise UsageError(f"--width-m {width_m} must be a positive number of metres")
    if any(e["name"] == name for e in catalog()):
        raise UsageError(f"a specimen named {name!r} already exists: choose another --name")
    px, is_linear = read_image(path)          # refuses unreadable / CMYK images with one line
    entry = {"name": name, "file": "", "label": label or name, "kind": kind,
             "centre_u": None, "width_m": width_m, "description": description or f"added from {Path(path).name}"}
    _measured_entry(px, is_linear, entry, centre_u, pith)
    folder = user_library_dir()
    folder.mkdir(parents=True, exist_ok=True)
    entry["file"] = name + Path(path).suffix.lower()
    entries = [{k: v for k, v in e.items() if k != "path"} for e in read_catalog(folder)]
    entries.append(entry)

    def copy(tmp):
        shutil.copyfile(path, tmp)
        return folder / entry["file"]

    def write_catalog(tmp):
        Path(tmp).write_text(dumps_json(finite_or_none(entries)) + "\n")
        return folder / CATALOG_NAME

    dst = _replace_from(folder, ".add-", Path(path).suffix, copy)
    _replace_from(folder, ".catalog-", ".json", write_catalog)
    return dict(entry, path=str(dst.resolve()), source="user")
