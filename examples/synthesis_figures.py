"""Regenerate the eq. 7 synthesis figures of docs/specimens.md in docs/synthesis/:

    python examples/synthesis_figures.py [--out docs/synthesis] [--only NAME ...]

- box4m_bspline_vs_synthesize.png: a 4 m glTF box (4 x 1 x 1 m) on the default specimen (C = 3.3),
  `woodbake box4m.glb -r 1024 --enlarge bspline|synthesize` and `woodbake preview --size 800`, side by side.
- prepared_pine_straight_C3.3.png: `woodbake specimens prepare pine_straight --enlarge 3.3`, at 1/8.
- walnut_knotty_board_C3.3.png: a flat-sawn board cut from walnut_knotty enlarged 3.3 times
  (`synthesis.board` at 1.15 x the specimen's radius: all extension), 1200 x 3000 px, at 1/3.
- pine_board_specimen_vs_extension.png: a flat-sawn board through the specimen's own radius (0.8 x)
  along all 3.3 x its height: the middle third is the specimen itself, the ends are synthesised
  (the same board with the extension read as the B-spline path reads it would grow its rings).
Every image is woodbake's own output (the CLI, or the lookups a bake makes); seed 0; deterministic.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bake.colour import linear_to_srgb  # noqa: E402
from bake.specimen import library as sp  # noqa: E402
from bake.specimen import synthesis  # noqa: E402


def woodbake(*args) -> None:
    subprocess.run([sys.executable, "-m", "bake", *map(str, args)], check=True, cwd=ROOT)


def to_image(linear: np.ndarray, trunk_across: bool = False) -> Image.Image:
    """A linear (rows bottom-up, cols, 3) array as an sRGB image; `trunk_across` puts the trunk horizontal."""
    a = (np.clip(linear_to_srgb(np.clip(linear, 0.0, 1.0)), 0, 1) * 255 + 0.5).astype(np.uint8)[::-1]
    if trunk_across:
        a = a.transpose(1, 0, 2)
    return Image.fromarray(np.ascontiguousarray(a))


def box(out: Path, tmp: Path) -> None:
    mesh = tmp / "box4m.glb"
    trimesh.creation.box((4.0, 1.0, 1.0)).export(mesh)
    tiles = []
    for method in ("bspline", "synthesize"):
        glb = tmp / f"box4m_{method}.glb"
        woodbake("bake", mesh, "-o", glb, "-r", 1024, "--enlarge", method, "-q")
        woodbake("preview", glb, "-o", tmp / f"{method}.png", "--size", 800, "-q")
        tiles.append(Image.open(tmp / f"{method}.png").convert("RGB"))
    sheet = Image.new("RGB", (1600, 800))
    for i, t in enumerate(tiles):
        sheet.paste(t, (800 * i, 0))
    sheet.quantize(256).save(out / "box4m_bspline_vs_synthesize.png", optimize=True)


def prepared(out: Path, tmp: Path) -> None:
    png = tmp / "p.png"
    woodbake("specimens", "prepare", "pine_straight", "--enlarge", 3.3, "-o", png)
    im = Image.open(png).convert("RGB")
    im.resize((im.width // 8, im.height // 8), Image.LANCZOS).save(out / "prepared_pine_straight_C3.3.png", optimize=True)


def walnut_board(out: Path, tmp: Path) -> None:
    spec = sp.load("walnut_knotty")
    smap = synthesis.build(spec.pixels, spec.uc, 3.3, seed=0)
    img = synthesis.board(spec.pixels, spec.uc, smap, 1.15 * spec.usable_radius, 600, (-1500, 1500))
    im = to_image(img, trunk_across=True)
    im.resize((im.width // 3, im.height // 3), Image.LANCZOS).save(out / "walnut_knotty_board_C3.3.png", optimize=True)


def pine_board(out: Path, tmp: Path) -> None:
    spec = sp.load("pine_straight")
    c = 3.3
    smap = synthesis.build(spec.pixels, spec.uc, c, seed=0)
    zh = 0.5 * c * spec.height
    img = synthesis.board(spec.pixels, spec.uc, smap, 0.8 * spec.usable_radius, 300, (-zh, zh))
    im = to_image(img, trunk_across=True)
    im.resize((im.width // 4, im.height // 4), Image.LANCZOS).save(out / "pine_board_specimen_vs_extension.png",
                                                                  optimize=True)


FIGURES = {"box": box, "prepared": prepared, "walnut_board": walnut_board, "pine_board": pine_board}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "synthesis")
    ap.add_argument("--only", nargs="*", choices=sorted(FIGURES), default=sorted(FIGURES))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only:
            FIGURES[name](args.out, Path(tmp))
            print("made", name, flush=True)


if __name__ == "__main__":
    main()
