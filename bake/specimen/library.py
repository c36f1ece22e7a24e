"""The specimen a bake revolves: `load` finds it (bake.specimen.catalog), reads it (bake.specimen.cache,
bake.specimen.image), settles its kind and centre line or pith, and holds it as a `Specimen`; eq. 7's
enlargements of it (`enlarge_bspline`, `enlarge_synthesize`) for `woodbake specimens prepare`.

A specimen is held once as linear-light float32 RGB with row 0 the BOTTOM row of the image
(specimen space has its origin bottom-left, v up), plus its centre line u_c and, when the
library knows it, its physical width. The catalogue's, the caches' and the image reader's public
names are importable from here too, as the commands and the bake use them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from bake.errors import UsageError, WoodbakeError
from bake.files import finite_or_none
from bake.specimen.cache import (cached_latewood, cached_linear, cached_prepared, forget_file_hashes, remembered,
                                 result_cache_file)
from bake.specimen.catalog import (BUNDLED_DIR, CATALOG_NAME, KINDS, add_specimen, bundled_dir, catalog,
                                   default_specimen_name, entry_summary, resolve)
from bake.specimen.centreline import detect_centre_u, flatten_lighting, has_ring_texture
from bake.specimen.image import read_image

__all__ = ["BUNDLED_DIR", "CATALOG_NAME", "KINDS", "MAX_SPECIMEN_PIXELS", "Specimen", "add_specimen", "bundled_dir",
           "cached_latewood", "cached_prepared", "catalog", "default_specimen_name", "enlarge_bspline",
           "enlarge_synthesize", "entry_summary", "load", "read_image", "resolve"]

# Largest enlarged specimen (eq. 7) held in memory: 12 bytes per pixel, about 1.5 GB.
MAX_SPECIMEN_PIXELS = 128 * 1024 * 1024
MIN_RECOGNISED_PX = 32   # a photo of unnamed kind this many px in both sizes is looked at for a disc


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


_DISC_CACHE: dict = {}


def _prepare_disc(path: str, lin_top: np.ndarray, pith, flatten: bool):
    """bake.specimen.disc.prepare_disc, cached per (file, mtime, pith, flatten) within the process."""
    key = (path, os.path.getmtime(path), None if pith is None else tuple(pith), flatten)
    if key not in _DISC_CACHE:
        _DISC_CACHE.clear()
        from bake.specimen.disc import prepare_disc  # lazy: the disc code only for end-grain photos (start-up of every bake)
        _DISC_CACHE[key] = prepare_disc(lin_top, pith)
    return _DISC_CACHE[key]


def _detected_centre(path: str, lin: np.ndarray, flatten: bool) -> tuple[float | None, float | None]:
    """bake.specimen.centreline.detect_centre_u of a photo with stripes to find it by (`has_ring_texture`),
    else (None, None): remembered per file content (0.2-0.4 s a bake saved)."""

    def measure():
        if not has_ring_texture(lin):
            return None, None
        return detect_centre_u(np.sqrt(np.clip(lin, 0.0, None)))

    def encode(found):
        centre_u, confidence = found
        return finite_or_none({"centre_u": centre_u, "confidence": confidence})

    return remembered(result_cache_file("centres", path, flatten, "centreline.py"), measure,
                      lambda got: tuple(None if got[k] is None else float(got[k]) for k in ("centre_u", "confidence")),
                      encode)


def _recognise_disc(path: str, lin_top: np.ndarray, flatten: bool):
    """bake.specimen.disc.recognise_disc of a photo, remembered per file content: it runs on every
    specimen whose kind nobody named, and costs 0.2-0.3 s (most of it importing scipy.ndimage)."""

    from bake.specimen.disc import DiscEvidence, recognise_disc  # lazy: the disc code only for end-grain photos (start-up of every bake)

    def decode(got):
        ev = DiscEvidence(**got)
        ev.pith = None if ev.pith is None else (float(ev.pith[0]), float(ev.pith[1]))
        return ev

    return remembered(result_cache_file("discs", path, flatten, "disc.py"), lambda: recognise_disc(lin_top),
                      decode, lambda ev: finite_or_none(vars(ev)))


def _evidence_summary(evidence) -> dict | None:
    if evidence is None:
        return None
    return {"is_disc": evidence.is_disc, "anisotropy": round(evidence.anisotropy, 3),
            "closure": None if evidence.closure is None else round(evidence.closure, 3)}


@dataclass
class _Reading:
    """What a load has settled so far: the entry, its linear pixels (row 0 = top) and its kind."""

    entry: dict
    lin: np.ndarray
    flatten: bool
    kind: str
    source: str                  # where the kind came from (Specimen.kind_source)
    evidence: object = None      # bake.specimen.disc.DiscEvidence when the photo was looked at
    note: str | None = None

    @property
    def path(self) -> str:
        return str(self.entry["path"])

    @property
    def label(self) -> str:
        return self.entry.get("name") or Path(self.entry["path"]).name

    def specimen(self, pixels_top: np.ndarray, **fields) -> Specimen:
        return Specimen(pixels=np.ascontiguousarray(pixels_top[::-1], dtype=np.float32), path=self.path,
                        name=self.entry.get("name"), flattened=self.flatten, kind_source=self.source,
                        kind_note=self.note, disc_evidence=_evidence_summary(self.evidence), **fields)


def _read(name_or_path: str | None, kind: str | None, flatten: bool) -> _Reading:
    """The catalogue entry, its decoded (and flattened) pixels and the kind named for it."""
    entry = resolve(name_or_path)
    source = "option" if kind else "catalogue" if entry.get("kind") else "default"
    kind = kind or entry.get("kind") or "radial"
    if kind not in KINDS:
        raise UsageError(f"--specimen-kind {kind!r} is unknown: use radial or disc")
    lin = cached_linear(entry["path"])
    if flatten:
        lin = flatten_lighting(lin, max(lin.shape[:2]) / 4.0).astype(np.float32)
    return _Reading(entry, lin, flatten, kind, source)


def _recognise_kind(rd: _Reading) -> None:
    """Neither the option nor the catalogue names the kind: an end-grain disc photo is used as one."""
    rd.evidence = _recognise_disc(rd.path, rd.lin, rd.flatten)
    if rd.evidence.is_disc:
        rd.kind, rd.source = "disc", "detected"
        rd.note = (f"specimen {rd.label} looks like an end-grain disc ({rd.evidence.describe()}): baked it as "
                   "--specimen-kind disc; pass --specimen-kind radial to use it as a radial cut")


def _disc(rd: _Reading, pith: tuple[float, float] | None) -> Specimen | None:
    """The disc as an equivalent radial specimen with its ring shape; None (and `rd` radial again) when a
    recognised disc's rings cannot be measured."""
    if pith is None and rd.entry.get("pith") is not None:
        pith = tuple(rd.entry["pith"])
    found = rd.source == "detected" and pith is None    # the recognition already found the pith
    try:
        disc = _prepare_disc(rd.path, rd.lin, rd.evidence.pith if found else pith, rd.flatten)
    except WoodbakeError as exc:
        if rd.source != "detected":
            raise
        rd.kind, rd.source = "radial", "default"   # recognised, but not measurable: kept radial
        rd.note = (f"specimen {rd.label} looks like an end-grain disc but its rings could not be measured "
                   f"({str(exc).split(':')[0]}): baked it as radial; pass --specimen-kind disc --pith X,Y")
        return None
    detected = found or disc.pith_detected and rd.entry.get("pith") is None
    return rd.specimen(disc.pixels, centre_u=disc.pixels.shape[1] / 2.0, width_m=None, kind="disc",
                       shape=disc.eta, pith=tuple(disc.pith), pith_detected=detected,
                       pith_confidence=(rd.evidence.pith_confidence if found else disc.pith_confidence)
                       if detected else None)


def _radial(rd: _Reading, centre_u: float | None) -> Specimen:
    """The radial specimen with its centre line: the given one, the catalogue's, else detected."""
    cu = centre_u if centre_u is not None else rd.entry.get("centre_u")
    detected, conf = bool(rd.entry.get("centre_detected")) and centre_u is None, rd.entry.get("centre_confidence")
    if cu is None:
        cu, conf = _detected_centre(rd.path, rd.lin, rd.flatten)
        detected = cu is not None
    spec = rd.specimen(rd.lin, centre_u=None if cu is None else float(cu), width_m=rd.entry.get("width_m"),
                       kind="radial", centre_detected=detected, centre_confidence=conf)
    if not 0.0 < spec.uc < spec.width:
        raise UsageError(f"centre line u={spec.uc:g} px lies outside the {spec.width} px wide specimen: "
                         "pass --centre-u inside the image")
    return spec


def load(name_or_path: str | None = None, centre_u: float | None = None, kind: str | None = None,
         pith: tuple[float, float] | None = None, flatten: bool = False) -> Specimen:
    """Load a specimen by name or path, linear and bottom-up, with its catalogue metadata.

    Radial specimens: an unknown centre line (not in the catalogue, not given) is detected
    (`bake.specimen.centreline.detect_centre_u`). Discs (`kind="disc"`, end-grain photos): the pith is the
    given one, the catalogue's, or detected; the disc becomes an equivalent radial specimen plus
    its measured ring shape (`bake.specimen.disc`). A photo whose kind nobody names is recognised as a
    disc when it is one. `flatten` divides out low-frequency uneven lighting.
    """
    forget_file_hashes()
    rd = _read(name_or_path, kind, flatten)
    if rd.source == "default" and centre_u is None and min(rd.lin.shape[:2]) >= MIN_RECOGNISED_PX:
        _recognise_kind(rd)
    spec = _disc(rd, pith) if rd.kind == "disc" else None
    return spec if spec is not None else _radial(rd, centre_u)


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
    import OpenImageIO as oiio  # lazy: only `specimens prepare` resizes a specimen (a bake looks the B-spline up)
    src = oiio.ImageBuf(np.ascontiguousarray(spec.pixels[::-1]))
    roi = oiio.ROI(0, new_w, 0, new_h, 0, 1, 0, 3)
    dst = oiio.ImageBufAlgo.resize(src, filtername="bspline", roi=roi)
    if dst.has_error:
        raise WoodbakeError(f"specimen enlargement failed: {dst.geterror()}")
    px = np.asarray(dst.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(new_h, new_w, 3)
    sx = new_w / spec.width
    return replace(spec, pixels=np.ascontiguousarray(px[::-1]), centre_u=spec.uc * sx,
                   enlarge=float(factor), enlarge_method="bspline")


def enlarge_synthesize(spec: Specimen, factor: float, seed: int = 0) -> Specimen:
    """Eq. 7 by texture synthesis, materialised: the specimen C times its size as the bake sees it
    with --enlarge synthesize (bake.specimen.synthesis: ring table and randomised cells, ring scale kept)."""
    from bake.specimen.synthesis import build as build_synthesis  # lazy: the synthesis only for --enlarge synthesize
    from bake.specimen.synthesis import materialise  # lazy: as above
    smap = build_synthesis(spec.pixels, spec.uc, factor, seed=seed)
    px, cu = materialise(spec.pixels, spec.uc, smap, max_pixels=MAX_SPECIMEN_PIXELS)
    return replace(spec, pixels=px, centre_u=cu, enlarge=float(factor), enlarge_method="synthesize")
