"""The `--json` summary's sections (README, The --json summary), each from the values of its stage."""

from __future__ import annotations

import numpy as np


def texture(mask: np.ndarray, resolution: int, grid: int = 1, pages: int = 1) -> dict:
    """Size of each texture, how many texture sets (pages: several atlases, the bake's square cut into
    `grid` x `grid`), and texel counts: covered (mask 1) and exact gutter (mask 2) texels."""
    return {"width": resolution // grid, "height": resolution // grid, "pages": pages,
            "covered_texels": int((mask == 1).sum()), "gutter_texels": int((mask == 2).sum())}


def specimen(spec0, spec, s: float, scale_source: str, c: float, mode: str) -> dict:
    """The specimen as loaded (`spec0`) and as baked (`spec`, after eq. 7), its scale and enlargement."""
    out = {"name": spec.name, "path": spec.path, "width_px": spec0.width,
           "height_px": spec0.height, "centre_u": spec0.uc,
           "px_per_unit": s, "scale_source": scale_source, "enlarge": c,
           "enlarge_method": spec.enlarge_method, "width_m": spec.width_m, "kind": spec.kind,
           "centre_detected": spec0.centre_detected, "centre_confidence": spec0.centre_confidence,
           "flatten": spec0.flattened, "kind_source": spec0.kind_source}
    if spec0.disc_evidence is not None:
        out["disc_evidence"] = spec0.disc_evidence
    if spec0.kind == "disc":
        out.update({"pith": list(spec0.pith), "pith_detected": spec0.pith_detected,
                    "pith_confidence": spec0.pith_confidence,
                    "ring_shape": "measured" if mode == "perturbed" else "circles (--mode)",
                    "ring_stretch_range": [float((1 / (1 + spec0.shape)).min()), float((1 / (1 + spec0.shape)).max())]})
    return out


def placement(pl, drawn, mode: str, perturb, radius: float, half_h: float) -> dict:
    """Eq. 6 as applied (`pl`, a Placement), the drawn random part, the mode and the bounding cylinder."""
    return {"axis": pl.axis, "offset": list(pl.offset), "tilt": pl.tilt, "spin": pl.spin, "random": drawn,
            "mode": mode, "perturb": [list(p) for p in perturb] if mode == "perturbed" else [],
            "centre": list(pl.centre), "bounding_cylinder": {"radius": radius, "half_height": half_h}}


def atlas(a, uv_note: str) -> dict:
    """How the atlas was made and what it is: method, charts, utilisation, UV area, stretch, size."""
    # utilization: the share of the square under UV triangles (what the wood gets); xatlas's own texel
    # measure of its packing (of conservative chart rasters, so far above it for many small charts) apart
    # several atlases (bake.atlas.pages): the share of the pages' texels, empty cells of the square left out
    used = a.uv_area * a.grid ** 2 / a.pages
    return {"attempts": a.attempts, "method": a.method, "utilization": used,
            "xatlas_utilization": a.utilization if a.method != "kept" else None, "charts": a.charts,
            "gap_px": a.gap_px, "uv": uv_note, "charting": a.charting,
            "charting_s": a.charting_s, "packing_s": a.packing_s, "uv_area": a.uv_area,
            "stretch_mean": a.stretch_mean, "stretch_p95": a.stretch_p95, "vertices": int(len(a.vertices)),
            "faces": int(len(a.faces))}
