"""Specimen handling: find, read and prepare the wood photo the solid texture revolves.

A specimen is held once as linear-light float32 RGB with row 0 the BOTTOM row of the image
(specimen space has its origin bottom-left, v up), plus its centre line u_c and, when the
library knows it, its physical width.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from bake.colour import srgb_to_linear
from bake.errors import UsageError, WoodbakeError
from bake.files import dumps_json, finite_or_none, write_bytes_atomic, write_json_atomic
from bake.specimen.centreline import detect_centre_u, flatten_lighting, luminance
from bake.texture.pbr import latewood, prepare_pbr_specimen

CATALOG_NAME = "catalog.json"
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
# Largest enlarged specimen (eq. 7) held in memory: 12 bytes per pixel, about 1.5 GB.
MAX_SPECIMEN_PIXELS = 128 * 1024 * 1024


@dataclass(frozen=True)
class Specimen:
    """A prepared specimen: linear RGB (H, W, 3) float32, row 0 = bottom row."""

    pixels: np.ndarray
    path: str
    name: str | None = None
    centre_u: float | None = None
    width_m: float | None = None
    kind: str = "radial"
    enlarge: float = 1.0
    enlarge_method: str = "none"
    centre_detected: bool = False
    centre_confidence: float | None = None
    shape: np.ndarray | None = None      # disc: tabulated ring shape eta(phi) (bake.specimen.disc); None = sine sum
    pith: tuple[float, float] | None = None
    pith_detected: bool = False
    pith_confidence: float | None = None
    flattened: bool = False
    kind_source: str = "default"         # option | catalogue | default | detected (a disc recognised, bake.specimen.disc)
    kind_note: str | None = None         # one line saying what was recognised, for notes and stderr
    disc_evidence: dict | None = None    # bake.specimen.disc.recognise_disc's features, when it ran

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def uc(self) -> float:
        """Centre line u_c in px: the library's value, else w_s / 2 as the paper assumes."""
        return self.width / 2.0 if self.centre_u is None else float(self.centre_u)

    @property
    def usable_radius(self) -> float:
        """Largest ring radius (px) that both halves of the specimen cover."""
        return min(self.uc, self.width - self.uc)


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
    entries = read_catalog(BUNDLED_DIR)
    if not entries:
        raise WoodbakeError(f"no bundled specimens in {BUNDLED_DIR}: the installation is incomplete (reinstall "
                            "woodbake; in a source checkout run `python -m bake.specimen.procedural --all`)")
    return entries[0]["name"]


@contextlib.contextmanager
def _quiet_stderr():
    """Silence C-level writes to stderr (fd 2) for the duration."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read any image OpenImageIO reads as sRGB-or-linear float RGB, row 0 = TOP.

    Returns (pixels float32 (H, W, 3), is_linear). Greyscale is expanded, alpha dropped,
    CMYK refused.
    """
    path = str(path)
    if os.path.isdir(path):
        raise WoodbakeError(f"specimen {path} is a folder, not an image: pass an image file or a specimen name")
    if not os.path.isfile(path):
        raise WoodbakeError(f"specimen {path} not found: pass an image path or a name from `woodbake specimens list`")
    import OpenImageIO as oiio  # lazy: a bake of a cached specimen (_cached_linear) never decodes an image
    # Alpha is dropped, so ask for the colours as stored: OpenImageIO otherwise associates (multiplies in)
    # the alpha of PNG and TIFF files, darkening the wood wherever the photo is not opaque.
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    with _quiet_stderr():
        inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise WoodbakeError(f"specimen {path} is not a readable image ({oiio.geterror().strip() or 'unknown format'}): "
                            "use a JPEG, PNG, TIFF or EXR")
    try:
        spec = inp.spec()
        nch = spec.nchannels
        cspace = str(spec.getattribute("oiio:ColorSpace") or "")
        jpeg_cs = str(spec.getattribute("jpeg:ColorSpace") or "")
        if "cmyk" in (cspace + jpeg_cs).lower() or [n.upper() for n in spec.channelnames[:4]] == ["C", "M", "Y", "K"]:
            raise WoodbakeError(f"specimen {path} is CMYK: convert it to RGB (e.g. `oiiotool in.jpg --ch R,G,B -o out.png`)")
        if spec.width < 2 or spec.height < 2:
            raise WoodbakeError(f"specimen {path} is {spec.width}x{spec.height} px: a specimen needs at least 2x2 px, "
                                "and a few hundred to show rings")
        # Ask for FLOAT: get_pixels/read_image with UNKNOWN segfaults in some builds. Decoders
        # (libpng, libjpeg) print to fd 2 on corrupt data: keep that off the user's one-line error.
        with _quiet_stderr():
            px = inp.read_image(0, 0, 0, nch, oiio.FLOAT)
        is_float = spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
    finally:
        inp.close()
    if px is None or not isinstance(px, np.ndarray) or px.size == 0:
        raise WoodbakeError(f"specimen {path} could not be decoded (truncated or corrupt?): re-export the image")
    px = np.asarray(px, dtype=np.float32).reshape(spec.height, spec.width, nch)
    if nch in (1, 2):
        px = np.repeat(px[..., :1], 3, axis=2)
    else:
        px = px[..., :3]
    if not np.all(np.isfinite(px)):
        raise WoodbakeError(f"specimen {path} holds NaN or infinite pixels: clean the image")
    linear = is_float or "linear" in cspace.lower()
    return np.ascontiguousarray(px), linear


def to_linear_bottom_up(px: np.ndarray, is_linear: bool) -> np.ndarray:
    """Linear float32 RGB with row 0 = bottom row, as the mapping contract counts j."""
    lin = px if is_linear else srgb_to_linear(np.clip(px, 0.0, 1.0))
    return np.ascontiguousarray(lin[::-1], dtype=np.float32)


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


KINDS = ("radial", "disc")


def has_ring_texture(img: np.ndarray, min_crossings: int = 8) -> bool:
    """Whether an image shows enough stripes across its width for a centre line to be detected:
    the median row of the high-passed luminance changes sign at least `min_crossings` times.
    (A plain or two-tone image has no mirror axis to find; it keeps the paper's w_s / 2.)"""
    from scipy import ndimage  # lazy: scipy.ndimage costs ~0.2 s of start-up to every bake, most never call this

    step = max(1, img.shape[0] // 64)
    rows = luminance(img[::step])
    hp = rows - ndimage.gaussian_filter1d(rows, max(2.0, rows.shape[1] / 48.0), axis=1, mode="reflect")
    tol = 1e-3 * max(float(np.abs(rows).max()), 1e-6)
    sg = np.where(hp > tol, 1, np.where(hp < -tol, -1, 0))
    counts = [int(np.sum(np.diff(r[r != 0]) != 0)) for r in sg]
    return bool(np.median(counts) >= min_crossings)


def _linear_top(px: np.ndarray, is_linear: bool) -> np.ndarray:
    return px if is_linear else srgb_to_linear(np.clip(px, 0.0, 1.0)).astype(np.float32)


DECODED_KEEP = 8   # decoded specimens kept in the cache folder (the most recently used)


def _cache_root() -> Path:
    """woodbake's folder in the user's cache ($XDG_CACHE_HOME or ~/.cache)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")) / "woodbake"


def _cache_folder() -> Path | None:
    """The folder of the arrays kept between runs (decoded specimens, latewood tables); None with
    WOODBAKE_SPECIMEN_CACHE=off."""
    if os.environ.get("WOODBAKE_SPECIMEN_CACHE") == "off":
        return None
    return _cache_root() / "specimens"


_FILE_HASHES: dict = {}   # within one `load`: the file's hash, for each of its cache keys


def _file_hash(path: str):
    """A fresh sha256 of the file's bytes (a copy, to update further): the file is read and hashed once
    per `load` (which empties the table first: a file rewritten between loads is hashed anew), not
    once per cache key made from it (decoded pixels, centre line, disc evidence)."""
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns, st.st_ino)
    if key not in _FILE_HASHES:
        _FILE_HASHES[key] = hashlib.sha256(Path(path).read_bytes())
    return _FILE_HASHES[key].copy()


def _decoded_cache_file(path: str) -> Path | None:
    """Where the decoded linear pixels of the image file `path` are kept between runs (issue 12: decoding
    and linearising a 1024 x 2048 photo is most of a small bake's specimen time): keyed on the file's
    bytes and on this module's and bake/colour.py's source; None without a cache folder, or with
    WOODBAKE_SPECIMEN_CACHE=off."""
    folder = _cache_folder()
    if folder is None:
        return None
    try:
        digest = _file_hash(path)
        digest.update(Path(__file__).read_bytes())
        digest.update(_PACKAGE_DIR.joinpath("colour.py").read_bytes())
    except OSError:
        return None
    return folder / f"{digest.hexdigest()[:32]}.npy"


def _load_npy(cache: Path | None, ok, mapped: bool = False) -> np.ndarray | None:
    """The array kept in `cache` if there is one and `ok(array)` accepts it (marked recently used);
    `mapped`: mapped copy-on-write from the file (pages come from the page cache as they are read)."""
    if cache is not None and cache.is_file():
        with contextlib.suppress(OSError, ValueError):
            arr = np.load(cache, allow_pickle=False, mmap_mode="c" if mapped else None)
            if ok(arr):
                with contextlib.suppress(OSError):
                    os.utime(cache)   # recently used: kept by the pruning of _store_npy
                return np.ascontiguousarray(arr)
    return None


def _store_npy(cache: Path | None, arr: np.ndarray) -> None:
    """Keep `arr` in `cache` (atomically; best effort), then prune the folder to the DECODED_KEEP most
    recently used arrays of each kind (same suffix after the key)."""
    if cache is None:
        return
    with contextlib.suppress(OSError, ValueError):
        cache.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.save(buf, np.ascontiguousarray(arr), allow_pickle=False)
        write_bytes_atomic(cache, buf.getvalue())
        kind = cache.name[32:]
        old = sorted((q for q in cache.parent.glob("*.npy") if q.name[32:] == kind),
                     key=lambda q: q.stat().st_mtime, reverse=True)
        for q in old[DECODED_KEEP:]:
            q.unlink(missing_ok=True)


def _cached_linear(path: str) -> np.ndarray:
    """`_linear_top(*read_image(path))`, remembered per file content in the cache folder (the .npy
    mapped copy-on-write instead of a PNG decode and an sRGB decode of every pixel); the same float32
    values. The file holds the rows bottom-up, as `Specimen.pixels` wants them: the top-down array
    returned is a view of it, so a radial specimen's pixels are the mapped file itself (no 24 MB
    copy per bake)."""
    cache = _decoded_cache_file(path)
    up = _load_npy(cache, lambda a: a.dtype == np.float32 and a.ndim == 3 and a.shape[2] == 3
                   and min(a.shape[:2]) >= 2, mapped=True)
    if up is None:
        lin = np.asarray(_linear_top(*read_image(path)), np.float32)
        _store_npy(cache, np.ascontiguousarray(lin[::-1]))
        return lin
    return up[::-1]


def _pixels_cache_file(pixels: np.ndarray, kind: str, *sources: tuple[str, ...]) -> Path | None:
    """Where an array made from `pixels` (C-contiguous float32) is kept: keyed on their bytes, their
    shape and the package sources that make it; None without a cache folder."""
    folder = _cache_folder()
    if folder is None:
        return None
    digest = hashlib.sha1(pixels.data, usedforsecurity=False)
    digest.update(str(pixels.shape).encode())
    try:
        for parts in sources:
            digest.update(_PACKAGE_DIR.joinpath(*parts).read_bytes())
    except OSError:
        return None
    return folder / f"{digest.hexdigest()[:32]}-{kind}.npy"


def cached_latewood(pixels: np.ndarray) -> np.ndarray:
    """texture.pbr.latewood(pixels), remembered in the cache folder keyed on the pixels' bytes and
    pbr.py's source (issue 15/12: the transfer costs 0.1-0.3 s of every PBR bake; hashing and
    reading it back ~20 ms); the same float32 values."""
    pixels = np.ascontiguousarray(pixels, np.float32)
    cache = _pixels_cache_file(pixels, "latewood", ("texture", "pbr.py"))
    lw = _load_npy(cache, lambda a: a.dtype == np.float32 and a.shape == pixels.shape[:2])
    if lw is None:
        lw = latewood(pixels)
        _store_npy(cache, lw)
    return lw


def cached_prepared(pixels: np.ndarray) -> np.ndarray:
    """The specimen as the bake kernels read it, texture.pbr.prepare_pbr_specimen(pixels,
    cached_latewood(pixels)): (H+3, W+3, 4) float32, L in the 4th channel (the colour's taps read
    the first three). Kept in the cache folder keyed on the pixels' bytes and the sources of pbr.py
    and wood/model.py, and mapped from the file copy-on-write: a bake no longer allocates and fills
    34 MB for a 1024 x 2048 specimen (45 -> 21 ms with the hash, benchmarks/startup_parts.py). The same float32 values."""
    pixels = np.ascontiguousarray(pixels, np.float32)
    cache = _pixels_cache_file(pixels, "prepared", ("texture", "pbr.py"), ("wood", "model.py"))
    h, w = pixels.shape[:2]
    spec4 = _load_npy(cache, lambda a: a.dtype == np.float32 and a.shape == (h + 3, w + 3, 4), mapped=True)
    if spec4 is None:
        spec4 = prepare_pbr_specimen(pixels, cached_latewood(pixels))
        _store_npy(cache, spec4)
    return spec4


_DISC_CACHE: dict = {}


def _prepare_disc(path: str, lin_top: np.ndarray, pith, flatten: bool):
    """bake.specimen.disc.prepare_disc, cached per (file, mtime, pith, flatten) within the process."""
    key = (path, os.path.getmtime(path), None if pith is None else tuple(pith), flatten)
    if key not in _DISC_CACHE:
        _DISC_CACHE.clear()
        from bake.specimen.disc import prepare_disc  # lazy: the disc code only for end-grain photos (start-up of every bake, issue 12)
        _DISC_CACHE[key] = prepare_disc(lin_top, pith)
    return _DISC_CACHE[key]


def _result_cache_file(folder: str, path: str, flatten: bool, tool: str) -> Path | None:
    """Where a measurement of the image file `path` by the module `tool` (centre line, disc evidence)
    is remembered between runs: keyed on the file's bytes, `flatten` and the tool's own source (so an
    edited detector detects again); None when there is no cache folder to use."""
    try:
        digest = _file_hash(path)
        digest.update(b"flatten" if flatten else b"plain")
        digest.update(Path(__file__).with_name(tool).read_bytes())
    except OSError:
        return None
    return _cache_root() / folder / f"{digest.hexdigest()[:32]}.json"


def _remembered(cache: Path | None, measure, decode, encode):
    """`decode(json)` of the result kept in `cache`, else `measure()` kept there as `encode(result)`
    (atomically, best effort); a damaged or unreadable entry is measured again."""

    if cache is not None and cache.is_file():
        with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
            return decode(json.loads(cache.read_text()))
    got = measure()
    if cache is not None:
        with contextlib.suppress(OSError, ValueError):
            cache.parent.mkdir(parents=True, exist_ok=True)
            write_json_atomic(cache, encode(got))
    return got


def _detected_centre(path: str, lin: np.ndarray, flatten: bool) -> tuple[float | None, float | None]:
    """bake.specimen.centreline.detect_centre_u of a photo with stripes to find it by (`has_ring_texture`),
    else (None, None): remembered per file content (0.2-0.4 s a bake saved)."""

    def measure():
        if not has_ring_texture(lin):
            return None, None
        return detect_centre_u(np.sqrt(np.clip(lin, 0.0, None)))

    return _remembered(_result_cache_file("centres", path, flatten, "centreline.py"), measure,
                       lambda got: tuple(None if got[k] is None else float(got[k]) for k in ("centre_u", "confidence")),
                       lambda cc: finite_or_none({"centre_u": cc[0], "confidence": cc[1]}))


def _recognise_disc(path: str, lin_top: np.ndarray, flatten: bool):
    """bake.specimen.disc.recognise_disc of a photo, remembered per file content: it runs on every
    specimen whose kind nobody named, and costs 0.2-0.3 s (most of it importing scipy.ndimage)."""

    from bake.specimen.disc import DiscEvidence, recognise_disc  # lazy: the disc code only for end-grain photos (start-up of every bake, issue 12)

    def decode(got):
        ev = DiscEvidence(**got)
        ev.pith = None if ev.pith is None else (float(ev.pith[0]), float(ev.pith[1]))
        return ev

    return _remembered(_result_cache_file("discs", path, flatten, "disc.py"), lambda: recognise_disc(lin_top),
                       decode, lambda ev: finite_or_none(vars(ev)))


def _evidence_summary(evidence) -> dict | None:
    if evidence is None:
        return None
    return {"is_disc": evidence.is_disc, "anisotropy": round(evidence.anisotropy, 3),
            "closure": None if evidence.closure is None else round(evidence.closure, 3)}


def load(name_or_path: str | None = None, centre_u: float | None = None, kind: str | None = None,
         pith: tuple[float, float] | None = None, flatten: bool = False) -> Specimen:
    """Load a specimen by name or path, linear and bottom-up, with its catalogue metadata.

    Radial specimens: an unknown centre line (not in the catalogue, not given) is detected
    (`bake.specimen.centreline.detect_centre_u`). Discs (`kind="disc"`, end-grain photos): the pith is the
    given one, the catalogue's, or detected; the disc becomes an equivalent radial specimen plus
    its measured ring shape (`bake.specimen.disc`). `flatten` divides out low-frequency uneven lighting.
    """

    _FILE_HASHES.clear()
    entry = resolve(name_or_path)
    source = "option" if kind else "catalogue" if entry.get("kind") else "default"
    kind = kind or entry.get("kind") or "radial"
    if kind not in KINDS:
        raise UsageError(f"--specimen-kind {kind!r} is unknown: use radial or disc")
    lin = _cached_linear(entry["path"])
    if flatten:
        lin = flatten_lighting(lin, max(lin.shape[:2]) / 4.0).astype(np.float32)
    evidence = note = disc = None
    if source == "default" and centre_u is None and min(lin.shape[:2]) >= 32:
        # neither the option nor the catalogue names the kind: an end-grain disc photo is used as one
        evidence = _recognise_disc(str(entry["path"]), lin, flatten)
        if evidence.is_disc:
            kind, source = "disc", "detected"
            label = entry.get("name") or Path(entry["path"]).name
            note = (f"specimen {label} looks like an end-grain disc ({evidence.describe()}): baked it as "
                    "--specimen-kind disc; pass --specimen-kind radial to use it as a radial cut")
    if kind == "disc":
        if pith is None and entry.get("pith") is not None:
            pith = tuple(entry["pith"])
        found = source == "detected" and pith is None    # the recognition already found the pith
        try:
            disc = _prepare_disc(str(entry["path"]), lin, evidence.pith if found else pith, flatten)
        except WoodbakeError as exc:
            if source != "detected":
                raise
            disc, kind, source = None, "radial", "default"   # recognised, but not measurable: kept radial
            note = (f"specimen {label} looks like an end-grain disc but its rings could not be measured "
                    f"({str(exc).split(':')[0]}): baked it as radial; pass --specimen-kind disc --pith X,Y")
    if kind == "disc" and disc is not None:
        detected = found or disc.pith_detected and entry.get("pith") is None
        spec = Specimen(
            pixels=np.ascontiguousarray(disc.pixels[::-1]), path=str(entry["path"]), name=entry.get("name"),
            centre_u=disc.pixels.shape[1] / 2.0, width_m=None, kind="disc", shape=disc.eta,
            pith=tuple(disc.pith), pith_detected=detected,
            pith_confidence=(evidence.pith_confidence if found else disc.pith_confidence) if detected else None,
            flattened=flatten,
            kind_source=source, kind_note=note,
            disc_evidence=_evidence_summary(evidence))
        return spec
    cu = centre_u if centre_u is not None else entry.get("centre_u")
    detected, conf = bool(entry.get("centre_detected")) and centre_u is None, entry.get("centre_confidence")
    if cu is None:
        cu, conf = _detected_centre(str(entry["path"]), lin, flatten)
        detected = cu is not None
    spec = Specimen(
        pixels=np.ascontiguousarray(lin[::-1], dtype=np.float32),
        path=str(entry["path"]),
        name=entry.get("name"),
        centre_u=None if cu is None else float(cu),
        width_m=entry.get("width_m"),
        kind="radial",
        centre_detected=detected,
        centre_confidence=conf,
        flattened=flatten,
        kind_source=source,
        kind_note=note,
        disc_evidence=_evidence_summary(evidence),
    )
    if not 0.0 < spec.uc < spec.width:
        raise UsageError(f"centre line u={spec.uc:g} px lies outside the {spec.width} px wide specimen: "
                         "pass --centre-u inside the image")
    return spec


def enlarge_bspline(spec: Specimen, factor: float) -> Specimen:
    """Eq. 7 by interpolation: resize the specimen by C with OpenImageIO's B-spline filter.

    Rings grow by C; the centre line scales with the image.
    """
    new_w = int(round(spec.width * factor))
    new_h = int(round(spec.height * factor))
    if new_w * new_h > MAX_SPECIMEN_PIXELS:
        raise WoodbakeError(
            f"the object needs the specimen enlarged {factor:.1f}x to {new_w}x{new_h} px, more than memory allows: "
            "pass --specimen-width W (the specimen's width in mesh units) large enough, or a bigger specimen")
    import OpenImageIO as oiio  # lazy: as in read_image
    src = oiio.ImageBuf(np.ascontiguousarray(spec.pixels[::-1]))
    roi = oiio.ROI(0, new_w, 0, new_h, 0, 1, 0, 3)
    dst = oiio.ImageBufAlgo.resize(src, filtername="bspline", roi=roi)
    if dst.has_error:
        raise WoodbakeError(f"specimen enlargement failed: {dst.geterror()}")
    px = np.asarray(dst.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(new_h, new_w, 3)
    sx = new_w / spec.width
    return replace(spec, pixels=np.ascontiguousarray(px[::-1]), centre_u=spec.uc * sx,
                   enlarge=float(factor), enlarge_method="bspline")


def entry_summary(e: dict) -> dict:
    """A catalogue entry as `woodbake specimens list --json` prints it (image size read from the file header)."""
    import OpenImageIO as oiio  # lazy: as in read_image
    w = h = None
    inp = oiio.ImageInput.open(e["path"]) if os.path.isfile(e["path"]) else None
    if inp is not None:
        w, h = inp.spec().width, inp.spec().height
        inp.close()
    out = {"name": e["name"], "path": e["path"], "kind": e.get("kind", "radial"), "width_px": w, "height_px": h,
           "centre_u": e.get("centre_u"), "width_m": e.get("width_m"), "label": e.get("label"),
           "description": e.get("description"), "source": e.get("source")}
    for k in ("centre_detected", "centre_confidence", "pith", "pith_detected"):
        if k in e:
            out[k] = e[k]
    return finite_or_none(out)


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
    h, w = px.shape[:2]
    entry = {"name": name, "file": "", "label": label or name, "kind": kind,
             "centre_u": None, "width_m": width_m, "description": description or f"added from {Path(path).name}"}
    if kind == "radial":
        if centre_u is None:
            cu, conf = detect_centre_u(np.sqrt(np.clip(_linear_top(px, is_linear), 0, None)))
            entry.update(centre_u=round(float(cu), 2), centre_detected=True, centre_confidence=round(conf, 3))
        else:
            if not 0 < centre_u < w:
                raise UsageError(f"--centre-u {centre_u:g} lies outside the {w} px wide image")
            entry["centre_u"] = float(centre_u)
    else:
        if pith is None:
            from bake.specimen.disc import detect_pith  # lazy: the disc code only for end-grain photos (start-up of every bake, issue 12)
            x, y, conf = detect_pith(px)
            entry.update(pith=[round(x, 1), round(y, 1)], pith_detected=True)
        else:
            if not (0 <= pith[0] < w and 0 <= pith[1] < h):
                raise UsageError(f"--pith {pith[0]:g},{pith[1]:g} lies outside the {w}x{h} px image")
            entry["pith"] = [float(pith[0]), float(pith[1])]
    folder = user_library_dir()
    folder.mkdir(parents=True, exist_ok=True)
    fname = name + Path(path).suffix.lower()
    entry["file"] = fname
    dst = folder / fname
    entries = [{k: v for k, v in e.items() if k != "path"} for e in read_catalog(folder)]
    entries.append(entry)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".add-", suffix=Path(path).suffix)
    os.close(fd)
    try:
        shutil.copyfile(path, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".catalog-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(dumps_json(finite_or_none(entries)))
            fh.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, folder / CATALOG_NAME)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return dict(entry, path=str(dst.resolve()), source="user")


def enlarge_synthesize(spec: Specimen, factor: float, seed: int = 0) -> Specimen:
    """Eq. 7 by texture synthesis, materialised: the specimen C times its size as the bake sees it
    with --enlarge synthesize (bake.specimen.synthesis: ring table and randomised cells, ring scale kept)."""
    from bake.specimen.synthesis import build as build_synthesis  # lazy: the synthesis only for --enlarge synthesize
    from bake.specimen.synthesis import materialise  # lazy: as above
    smap = build_synthesis(spec.pixels, spec.uc, factor, seed=seed)
    px, cu = materialise(spec.pixels, spec.uc, smap, max_pixels=MAX_SPECIMEN_PIXELS)
    return replace(spec, pixels=px, centre_u=cu, enlarge=float(factor), enlarge_method="synthesize")
