"""Regenerate the paper's Fig. 3 and Fig. 4 (Jiang, Zhang, Xue 2006) with woodbake: docs/fig3.png, docs/fig4.png.

    python examples/figures.py [--out docs] [--resolution 1024] [--samples 16] [--cache DIR]

Fig. 3: one specimen on one object (pine_straight on the box) in the four definitions of the
solid texture space: revolve (eq. 2), blend (eq. 3), perturbed (eq. 5) and perturbed with an
offset and a tilt (eq. 6), each from two opposite corners so all six faces and their edges show.
Fig. 4: every bundled specimen on the box, sphere, torus and vase of `examples/`.

Every tile is a real bake: `bake.pipeline.bake_file` writes a GLB, which is loaded back and drawn
with `bake.preview.render.render` (Phong, mip-mapped texture). The meshes are Y up, as glTF is (the vase stands).
Deterministic: the same woodbake gives the same images. About 20 bakes: a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from bake.specimen import library as specimen_mod  # noqa: E402
from bake.pipeline import bake_file  # noqa: E402
from bake.options import BakeOptions
from bake.preview.render import BACKGROUND_SRGB, render  # noqa: E402

WIDTH = 1024
MESHES = ("box", "sphere", "torus", "vase")
FIG3_SPECIMEN = "pine_straight"
FIG3_MODES = (   # (label, BakeOptions fields)
    ("(a) revolve, eq. 2: one colour per ring", {"mode": "revolve"}),
    ("(b) blend, eq. 3: both halves of the specimen", {"mode": "blend"}),
    ("(c) perturbed, eq. 5: irregular rings", {"mode": "perturbed"}),
    ("(d) perturbed + offset 0.04,0.03 + tilt 12 deg, eq. 6", {"mode": "perturbed", "offset": (0.04, 0.03),
                                                              "tilt": 12.0}),
)
# Views (azimuth, elevation) of the display frame (Y up): corners where three faces meet.
FIG3_VIEWS = ((38.0, 30.0), (218.0, -28.0))
FIG4_VIEW = (38.0, 30.0)

TEXT = (40, 40, 40)
BAND = (236, 236, 236)


def font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def bake(mesh: str, specimen: str, fields: dict, args, cache: Path) -> trimesh.Scene:
    """Bake examples/<mesh>.obj to a GLB (reused from the cache when present) and load it."""
    tag = "_".join(f"{k}{v}" for k, v in sorted(fields.items())).replace(" ", "").replace(",", "_")
    glb = cache / f"{mesh}_{Path(specimen).stem}_{tag}_{args.resolution}_{args.samples}.glb"
    if not glb.exists():
        t = time.perf_counter()
        options = BakeOptions(specimen=specimen, resolution=args.resolution, samples=args.samples, **fields)
        bake_file(HERE / f"{mesh}.obj", glb, options)
        print(f"  baked {glb.name} ({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    return trimesh.load_scene(glb)


def tile(scene, size, view: tuple[float, float], ssaa: int, margin: float = 0.05) -> Image.Image:
    """A (width, height) tile: the object rendered larger, cropped to itself (plus a margin) and
    scaled down to the tile, so every object fills its tile whatever its proportions."""
    w, h = (size, size) if isinstance(size, int) else size
    az, el = view
    big = int(round(max(w, h) * 1.35))
    img = render(scene, size=big, azimuth_deg=az, elevation_deg=el, ssaa=ssaa)
    mask = np.abs(img.astype(int) - np.asarray(BACKGROUND_SRGB)).max(axis=2) > 2
    ys, xs = np.nonzero(mask)
    cx, cy = (xs.min() + xs.max() + 1) / 2, (ys.min() + ys.max() + 1) / 2
    half_w = max((xs.max() + 1 - xs.min()) / 2, (ys.max() + 1 - ys.min()) / 2 * w / h) * (1 + 2 * margin)
    half_w = max(half_w, w / 2)            # never enlarge: downscale only
    half_h = half_w * h / w
    canvas = Image.new("RGB", (int(2 * half_w) + 2, int(2 * half_h) + 2), BACKGROUND_SRGB)
    canvas.paste(Image.fromarray(img), (int(round(half_w - cx)), int(round(half_h - cy))))
    return canvas.resize((w, h), Image.LANCZOS)


def two_sided(name: str, cache: Path) -> tuple[str, float]:
    """The bundled specimen with its right half tinted (redder, darker): the bundled specimens are
    exact mirror images about the centre line, so eq. 3's blend of the two halves would equal eq. 2;
    a real photo's halves differ. Returns (image path, centre_u)."""
    spec = specimen_mod.load(name)
    uc = float(spec.uc)
    with Image.open(spec.path) as im:
        img = np.asarray(im.convert("RGB")).astype(np.float64)
    cols = (np.arange(img.shape[1]) + 0.5) > uc
    img[:, cols] *= np.array([1.0, 0.80, 0.64])
    path = cache / f"{name}_two_sided.png"
    Image.fromarray(np.clip(np.round(img), 0, 255).astype(np.uint8)).save(path)
    return str(path), uc


def labelled(title: str, rows: list[tuple[str, list[Image.Image]]], col_heads: list[str] | None = None) -> Image.Image:
    """A grid: a title, optional column heads, then per row a label band over its tiles."""
    f_title, f_label = font(20), font(15)
    cell_w, cell_h = rows[0][1][0].size
    ncol = len(rows[0][1])
    title_h, head_h, band_h = 34, (24 if col_heads else 0), 24
    height = title_h + head_h + len(rows) * (band_h + cell_h)
    sheet = Image.new("RGB", (ncol * cell_w, height), BACKGROUND_SRGB)
    draw = ImageDraw.Draw(sheet)
    draw.rectangle([0, 0, sheet.width, title_h], fill=(255, 255, 255))
    draw.text((10, 7), title, fill=TEXT, font=f_title)
    y = title_h
    if col_heads:
        for c, head in enumerate(col_heads):
            w = draw.textlength(head, font=f_label)
            draw.text((c * cell_w + (cell_w - w) / 2, y + 4), head, fill=TEXT, font=f_label)
        y += head_h
    for label, tiles in rows:
        draw.rectangle([0, y, sheet.width, y + band_h - 1], fill=BAND)
        draw.text((10, y + 4), label, fill=TEXT, font=f_label)
        y += band_h
        for c, im in enumerate(tiles):
            sheet.paste(im, (c * cell_w, y))
        y += cell_h
    return sheet


def fig3(args, cache: Path) -> Image.Image:
    size = WIDTH // len(FIG3_VIEWS)
    path, uc = two_sided(FIG3_SPECIMEN, cache)
    rows = []
    for label, fields in FIG3_MODES:
        scene = bake("box", path, {**fields, "centre_u": uc}, args, cache)
        rows.append((label, [tile(scene, (size, size * 5 // 8), v, args.ssaa) for v in FIG3_VIEWS]))
    return labelled(f"Fig. 3  Defining the solid texture space: {FIG3_SPECIMEN} (right half tinted) on the box, "
                    "two opposite corners", rows)


def fig4(args, cache: Path) -> Image.Image:
    size = WIDTH // len(MESHES)
    rows = []
    for entry in specimen_mod.catalog():
        if entry.get("source") != "bundled":   # the user's own library ($WOODBAKE_SPECIMENS) is not the figure's
            continue
        name = entry["name"]
        tiles = [tile(bake(m, name, {}, args, cache), size, FIG4_VIEW, args.ssaa) for m in MESHES]
        rows.append((f"{entry.get('label', name)} ({name})", tiles))
    return labelled("Fig. 4  Solid texturing of wood based on different specimens (mode perturbed)",
                    rows, col_heads=list(MESHES))


def save(img: Image.Image, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path, format="PNG", optimize=True)
    print(f"wrote {path} ({img.width}x{img.height}, {path.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs", help="folder for fig3.png and fig4.png")
    ap.add_argument("--resolution", type=int, default=1024, help="texture size of each bake")
    ap.add_argument("--samples", type=int, default=16, help="samples per texel of each bake")
    ap.add_argument("--ssaa", type=int, default=3, help="supersampling of the renders")
    ap.add_argument("--cache", type=Path, default=None, help="keep (and reuse) the baked GLBs here")
    ap.add_argument("--only", choices=("fig3", "fig4"), default=None)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="woodbake-figures-") as tmp:
        cache = args.cache or Path(tmp)
        cache.mkdir(parents=True, exist_ok=True)
        if args.only in (None, "fig3"):
            save(fig3(args, cache), args.out / "fig3.png")
        if args.only in (None, "fig4"):
            save(fig4(args, cache), args.out / "fig4.png")


if __name__ == "__main__":
    main()
