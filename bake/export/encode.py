"""Texture files of a bake in the chosen `--texture-format`: PNG (bake.export.png), JPEG or WebP
(OpenImageIO), KTX2 (bake.export.ktx2), one table of suffixes, MIME types and quality settings.

Two kinds of texture: "colour" (the sRGB base colour, looked at) and "data" (metallicRoughness,
normal, anisotropy: numbers a shader decodes). The settings, chosen by the decoded error
(README, PBR maps, "Texture formats"):

* JPEG, colour: quality 92, libjpeg's default 4:2:0 chroma subsampling (what texture sets ship);
  data: quality 98 with 4:4:4 (no subsampling: the channels are independent numbers, and
  subsampling would blur the normal's x/y and the anisotropy direction at half resolution; at
  quality 95 the decoded normals were off by 30-75 % of the relief's own mean tilt).
* WebP, colour: lossy quality 90; data: lossless (a normal map through a lossy codec tilts the
  shading normal, and WebP lossless costs little over PNG).

OIIO writes to a file only (its IOProxy is not in the Python binding), so each image goes
through a temporary file in a private folder; the bytes are then written atomically by the caller.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from bake.export.png import encode_png

TEXTURE_FORMATS = ("png", "jpeg", "webp", "ktx2")   # ktx2: glTF only, over PNG fallbacks (bake.export.ktx2)
SUFFIX = {"png": ".png", "jpeg": ".jpg", "webp": ".webp", "ktx2": ".ktx2"}
MIME = {"png": "image/png", "jpeg": "image/jpeg", "webp": "image/webp", "ktx2": "image/ktx2"}
# (OIIO "compression", extra attributes) per format and kind
SETTINGS = {
    ("jpeg", "colour"): ("jpeg:92", {}),
    ("jpeg", "data"): ("jpeg:98", {"jpeg:subsampling": "4:4:4"}),
    ("webp", "colour"): ("webp:90", {}),
    ("webp", "data"): ("lossless", {}),
}


def encode(image: np.ndarray, fmt: str = "png", kind: str = "colour") -> bytes:
    """The bytes of an 8-bit (H, W, 3) image as a `fmt` file; `kind` "colour" or "data" picks the quality."""
    if fmt == "png":
        return encode_png(image)
    if (fmt, kind) not in SETTINGS:
        raise ValueError(f"cannot encode a {kind} texture as {fmt!r}: use one of {', '.join(TEXTURE_FORMATS)}")
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        img = img[..., None]
    h, w, c = img.shape
    compression, attrs = SETTINGS[(fmt, kind)]
    import OpenImageIO as oiio  # lazy: PNG (the default) needs none, and a bake without OpenImageIO exits faster (cli.main)
    spec = oiio.ImageSpec(w, h, c, "uint8")
    spec.attribute("compression", compression)
    for key, value in attrs.items():
        spec.attribute(key, value)
    with tempfile.TemporaryDirectory(prefix="woodbake-tex-") as folder:
        path = str(Path(folder) / f"t{SUFFIX[fmt]}")
        out = oiio.ImageOutput.create(path)
        if out is None or not out.open(path, spec) or not out.write_image(img) or not out.close():
            raise OSError(f"OpenImageIO could not write a {fmt} texture: {oiio.geterror()}")
        return Path(path).read_bytes()
