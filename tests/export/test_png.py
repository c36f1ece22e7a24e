"""bake.export.png against an independent decoder (PIL) and against zlib's own stream checks."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from bake.export.png import encode_png


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 7, 3), (5, 1, 3), (37, 53, 3), (256, 300, 4), (64, 33),
                                   (2048, 2048, 3)])
@pytest.mark.parametrize("threads", [1, 2, 5])
@pytest.mark.parametrize("isal", [True, False])
def test_png_decodes_to_the_same_pixels(shape, threads, isal):
    rng = np.random.default_rng(sum(shape))
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    if len(shape) == 3 and shape[0] > 8:          # smooth rows too, where the Up filter wraps below 0
        img[: shape[0] // 2] = np.linspace(0, 255, shape[1], dtype=np.uint8)[None, :, None]
    data = encode_png(img, threads=threads, prefer_isal=isal)
    back = Image.open(io.BytesIO(data))
    back.load()                                   # PIL checks every chunk's CRC and the zlib stream
    assert back.mode == {3: "RGB", 4: "RGBA"}.get(shape[-1] if len(shape) == 3 else 0, "L")
    assert np.array_equal(np.asarray(back), img)


@pytest.mark.parametrize("isal", [True, False])
def test_png_is_deterministic_across_threads(isal):
    img = np.random.default_rng(1).integers(0, 256, (300, 200, 3), dtype=np.uint8)
    assert encode_png(img, threads=1, prefer_isal=isal) == encode_png(img, threads=4, prefer_isal=isal) \
        == encode_png(img, threads=4, prefer_isal=isal)


def test_isal_is_the_deflater_where_installed():
    """python-isal is a dependency (the 10-20x faster deflate); zlib stays the fallback."""
    import zlib
    from isal import isal_zlib
    from bake.export.png import codec
    assert codec() == (isal_zlib, 2) and codec(prefer_isal=False) == (zlib, 6)


def test_png_refuses_what_it_cannot_encode():
    with pytest.raises(ValueError):
        encode_png(np.zeros((0, 4, 3), np.uint8))
    with pytest.raises(ValueError):
        encode_png(np.zeros((4, 4, 2), np.uint8))
