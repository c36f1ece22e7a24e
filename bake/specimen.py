"""Specimen handling: find, read and prepare the wood photo the solid texture revolves.

A specimen is held once as linear-light float32 RGB with row 0 the BOTTOM row of the image
(specimen space has its origin bottom-left, v up), plus its centre line u_c and, when the
library knows it, its physical width.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .colour import srgb_to_linear
from .errors import UsageError, WoodbakeError

BUNDLED_DIR = Path(__file__).resolve().parent.parent / "specimens"
CATALOG_NAME = "catalog.json"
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
        raise WoodbakeError(f"no bundled specimens in {BUNDLED_DIR}: run `python -m bake.synth --all`")
    return entries[0]["name"]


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
    inp = oiio.ImageInput.open(path)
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
        # Ask for FLOAT: get_pixels/read_image with UNKNOWN segfaults in some builds.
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
        return {"name": None, "path": str(p), "kind": "radial", "centre_u": None, "width_m": None}
    names = ", ".join(e["name"] for e in catalog()) or "none"
    raise UsageError(f"unknown specimen {name_or_path!r}: pass an image path or one of: {names}")


def load(name_or_path: str | None = None, centre_u: float | None = None) -> Specimen:
    """Load a specimen by name or path, linear and bottom-up, with its catalogue metadata."""
    entry = resolve(name_or_path)
    px, is_linear = read_image(entry["path"])
    cu = centre_u if centre_u is not None else entry.get("centre_u")
    spec = Specimen(
        pixels=to_linear_bottom_up(px, is_linear),
        path=str(entry["path"]),
        name=entry.get("name"),
        centre_u=None if cu is None else float(cu),
        width_m=entry.get("width_m"),
        kind=entry.get("kind", "radial"),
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
    src = oiio.ImageBuf(np.ascontiguousarray(spec.pixels[::-1]))
    roi = oiio.ROI(0, new_w, 0, new_h, 0, 1, 0, 3)
    dst = oiio.ImageBufAlgo.resize(src, filtername="bspline", roi=roi)
    if dst.has_error:
        raise WoodbakeError(f"specimen enlargement failed: {dst.geterror()}")
    px = np.asarray(dst.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(new_h, new_w, 3)
    sx = new_w / spec.width
    return replace(spec, pixels=np.ascontiguousarray(px[::-1]), centre_u=spec.uc * sx,
                   enlarge=float(factor), enlarge_method="bspline")
