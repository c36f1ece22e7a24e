"""Previews beside bakes (`--preview`): which PNG each baked asset gets, checked before any baking
starts, and the renders written after it."""

from __future__ import annotations

from pathlib import Path

from bake.app.batch import plan_outputs
from bake.errors import UsageError, WoodbakeError
from bake.export.asset import FORMATS
from bake.export.encode import SUFFIX


def check_png(png: Path, avoid: list[Path], label: str) -> None:
    """A preview PNG must be a .png in an existing folder and none of the files in `avoid`."""
    if png.suffix.lower() != ".png":
        raise UsageError(f"{label} {png} must be a .png file or a folder")
    for other in avoid:
        if png.resolve() == Path(other).resolve():
            raise UsageError(f"{label} {png} would overwrite {other}: choose another PNG")
    folder = png.parent if str(png.parent) else Path(".")
    if not folder.is_dir():
        raise WoodbakeError(f"output folder {folder} does not exist: create it or choose another {label}")


def asset_files(asset: Path) -> list[Path]:
    """An asset and the side files woodbake writes with it: an OBJ's .mtl, its colour texture and its
    roughness / normal maps (bake.export.pbr), in every texture format (a preview must not land on one)."""
    if asset.suffix.lower() != ".obj":
        return [asset]
    stem = str(asset.with_suffix(""))
    maps = [Path(f"{stem}{tail}{sfx}") for tail in ("", "_roughness", "_normal") for sfx in SUFFIX.values()]
    return [asset, asset.with_suffix(".mtl"), *maps]


def preview_targets(files, output, fmt, preview: Path | None, is_batch: bool) -> list[Path | None]:
    """The PNG each bake's --preview writes: the file itself for one mesh, else <asset stem>_preview.png
    in the --preview folder. Checked before any baking starts."""
    if preview is None:
        return [None] * len(files)
    if is_batch and not preview.is_dir():
        raise UsageError(f"--preview {preview} must be an existing folder when baking several meshes")
    pngs = []
    for mesh_path, asset in zip(files, plan_outputs(files, output, fmt)):
        png = preview / f"{asset.stem}_preview.png" if preview.is_dir() else preview
        check_png(png, [mesh_path, *asset_files(asset)], "--preview")
        pngs.append(png)
    return pngs


def write_previews(records, pngs, say=None) -> None:
    """Render each baked (or up-to-date) asset to its PNG; list the PNG among its outputs."""
    for rec, png in zip(records, pngs):
        if png is None or rec["status"] == "failed":
            continue
        asset = next(p for p in rec["outputs"] if Path(p).suffix.lower() in FORMATS)
        from bake.preview.render import preview_file  # lazy: the renderer (and trimesh) only with --preview
        preview_file(asset, png)
        for outputs in (rec["outputs"], rec["summary"]["outputs"]):
            if str(png) not in outputs:
                outputs.append(str(png))
        if say is not None:
            say(f"wrote {png} (preview of {asset})")
