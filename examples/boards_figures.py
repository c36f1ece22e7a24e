"""Make docs/boards.png: a stool, a crate and a table baked with one log through the asset (`--grain whole`,
top row) and with the default boards (bottom row), and a plank flat-, quarter- and rift-sawn (last row).

    python examples/boards_figures.py [OUT.png]

Every tile is a real bake (`bake.pipeline.bake_file`, 2048^2, 16 samples) of the furniture that
examples/furniture.py makes, rendered by woodbake's own preview; output is deterministic.
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

from PIL import Image, ImageDraw

from bake.options import BakeOptions
from bake.pipeline import bake_file
from bake.preview.render import BACKGROUND_SRGB, preview_file

HERE = Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("furniture", HERE / "furniture.py")
furniture = importlib.util.module_from_spec(spec)
spec.loader.exec_module(furniture)

TILE = 420


def _tile(tmp: Path, name: str, label: str, **options) -> Image.Image:
    src = tmp / f"{name}.obj"
    if not src.exists():
        furniture.write(name, tmp)
    out = tmp / f"{name}-{label.replace(' ', '_')}.glb"
    bake_file(src, out, BakeOptions(**options))
    png = tmp / f"{out.stem}.png"
    preview_file(out, png, size=TILE)
    img = Image.open(png).convert("RGB")
    ImageDraw.Draw(img).text((12, 10), f"{name}: {label}", fill=(40, 40, 40))
    return img


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows = [[_tile(tmp, n, "--grain whole", grain="whole") for n in ("stool", "crate", "table")],
                [_tile(tmp, n, "boards (default)") for n in ("stool", "crate", "table")],
                [_tile(tmp, "planks", f"--sawing {s}", sawing=s) for s in ("flat", "quarter", "rift")]]
    sheet = Image.new("RGB", (3 * TILE, 3 * TILE), BACKGROUND_SRGB)
    for r, row in enumerate(rows):
        for c, img in enumerate(row):
            sheet.paste(img, (c * TILE, r * TILE))
    sheet.save(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parent / "docs" / "boards.png")
