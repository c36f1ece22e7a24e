"""The bake pipeline: mesh -> atlas -> texel samples -> colours -> texture -> files.

`bake_file` is the library entry the CLI calls; `bake_mesh` does the work on arrays.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from . import __version__
from . import export as export_mod
from . import mesh as mesh_mod
from . import repair as repair_mod
from . import specimen as specimen_mod
from . import unwrap as unwrap_mod
from .baker import bake_texture
from .errors import UsageError, WoodbakeError
from .files import finite_or_none
from .pad import fill_empty
from .prefilter import DEFAULT_FILTER, FILTERS, MAX_HALF_PX, footprint_bound, footprint_gain, sub_grid
from .prefilter import prepare as prepare_prefilter
from .raster import TexelPlan, uv_overlaps
from .wood import MODES, PAPER_PERTURB, Placement, WoodParams

UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
MAX_RESOLUTION = 16384
BYTES_PER_TEXEL = 48  # texture + mask + push-pull buffers, measured order of magnitude


@dataclass
class BakeOptions:
    """Every choice of a bake; defaults are the product's defaults."""

    specimen: str | None = None          # bundled/user name or image path; None = default
    specimen_width: float | None = None  # specimen width in mesh units (sets s = w_s / W)
    centre_u: float | None = None        # centre line in specimen px; None = catalogue or w_s / 2
    units: str = "auto"                  # mesh units for physical specimen widths: auto|m|cm|mm|in|ft|none
    resolution: int = 2048
    samples: int = 16                    # per texel, a square number
    mode: str = "perturbed"
    perturb: tuple[tuple[float, float], ...] = PAPER_PERTURB
    axis: str = "auto"
    offset: tuple[float, float] = (0.0, 0.0)
    tilt: float = 0.0
    spin: float = 0.0
    padding: int = 8
    uv: str = "auto"
    unwrap_timeout: float = unwrap_mod.DEFAULT_TIMEOUT_S
    charts: str = "fast"                 # fast (bake/charts.py + xatlas packing) | xatlas (xatlas charts and packs)
    repair: bool = True                  # pymeshlab repair before unwrapping (--no-repair skips it)
    per_part: bool = False               # each part its own placement (default: one world-space placement)
    tile: int = 128
    filter: str = DEFAULT_FILTER         # area sampling prefilter (bake.prefilter.FILTERS); none = point samples
    random_placement: bool = False       # add a per-asset offset/tilt/spin drawn from seed + asset name
    max_offset: float = 0.25             # drawn offset bound: a fraction of the bounding radius
    max_tilt: float = 10.0               # drawn tilt bound, degrees
    seed: int = 0                        # seed of the drawn placement
    flatten: bool = False                # divide out low-frequency uneven lighting of the specimen photo
    specimen_kind: str | None = None     # radial | disc (end-grain photo); None = catalogue kind, else radial
    pith: tuple[float, float] | None = None  # disc pith, image px from the top-left; None = catalogue or detected
    enlarge: str = "bspline"             # eq. 7: bspline (rings grow) | synthesize (quilting, ring scale kept)
    up: str = "y"                        # the input's up axis: z = turn to glTF's +Y up on glTF export (OBJ keeps it)
    maps: str = "auto"                   # maps baked (bake.pbr): auto = base,roughness,normal (+anisotropy if glossy); base = colour only
    finish: str = "raw"                  # raw | oiled | varnished (bake.pbr.FINISHES)

    def validate(self) -> "BakeOptions":
        """Raise UsageError for an impossible option, before any work starts."""
        if not isinstance(self.resolution, int) or self.resolution < 16 or self.resolution > MAX_RESOLUTION:
            raise UsageError(f"--resolution {self.resolution} is out of range: use 16 to {MAX_RESOLUTION} texels")
        need = self.resolution ** 2 * BYTES_PER_TEXEL
        avail = _available_memory()
        if avail and need > avail:
            raise UsageError(f"--resolution {self.resolution} needs about {need / 2**30:.1f} GiB, more than the "
                             f"{avail / 2**30:.1f} GiB available: use a smaller --resolution")
        n = int(round(math.sqrt(self.samples))) if isinstance(self.samples, int) and self.samples > 0 else 0
        if n < 1 or n * n != self.samples or n > 32:
            raise UsageError(f"--samples {self.samples} is not a square number from 1 to 1024: use 1, 4, 9, 16, 64 ...")
        if self.mode not in MODES:
            raise UsageError(f"--mode {self.mode!r} is unknown: use one of {', '.join(MODES)}")
        if self.axis not in ("x", "y", "z", "auto"):
            raise UsageError(f"--axis {self.axis!r} is unknown: use x, y, z or auto")
        if self.uv not in ("auto", "keep", "unwrap"):
            raise UsageError(f"--uv {self.uv!r} is unknown: use auto, keep or unwrap")
        if self.units not in ("auto", "none", *UNITS_M):
            raise UsageError(f"--units {self.units!r} is unknown: use auto, none, {', '.join(UNITS_M)}")
        if not (0 <= self.padding <= 256):
            raise UsageError(f"--padding {self.padding} is out of range: use 0 to 256 px")
        for label, value in (("--tilt", self.tilt), ("--spin", self.spin), ("--offset", self.offset[0]),
                             ("--offset", self.offset[1])):
            if not math.isfinite(value):
                raise UsageError(f"{label} must be a finite number: pass a plain number such as 0 or 8.5")
        if self.specimen_width is not None and not (self.specimen_width > 0 and math.isfinite(self.specimen_width)):
            raise UsageError(f"--specimen-width {self.specimen_width} must be a positive number of mesh units")
        for a, f in self.perturb:
            if not (math.isfinite(a) and math.isfinite(f)) or abs(a) >= 1:
                raise UsageError(f"--perturb term {a}:{f} is invalid: amplitudes must satisfy |A| < 1")
        if self.charts not in unwrap_mod.CHARTS:
            raise UsageError(f"--charts {self.charts!r} is unknown: use fast or xatlas")
        if not (self.unwrap_timeout > 0):
            raise UsageError(f"--unwrap-timeout {self.unwrap_timeout} must be a positive number of seconds: "
                             f"use e.g. --unwrap-timeout {unwrap_mod.DEFAULT_TIMEOUT_S:g}")
        if self.specimen_kind not in (None, "radial", "disc"):
            raise UsageError(f"--specimen-kind {self.specimen_kind!r} is unknown: use radial or disc")
        if self.up not in ("y", "z"):
            raise UsageError(f"--up {self.up!r} is unknown: use y (the input is Y up, as glTF) or z")
        if self.enlarge not in ("bspline", "synthesize"):
            raise UsageError(f"--enlarge {self.enlarge!r} is unknown: use bspline or synthesize")
        if self.pith is not None and self.specimen_kind not in (None, "disc"):
            raise UsageError("--pith applies to --specimen-kind disc only")
        if self.filter not in FILTERS:
            raise UsageError(f"--filter {self.filter!r} is unknown: use one of {', '.join(FILTERS)}")
        if not (0 <= self.max_offset <= 10):
            raise UsageError(f"--max-offset {self.max_offset} is out of range: use 0 to 10 (fractions of the bounding radius)")
        if not (0 <= self.max_tilt <= 90):
            raise UsageError(f"--max-tilt {self.max_tilt} is out of range: use 0 to 90 degrees")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise UsageError(f"--seed {self.seed!r} must be an integer")
        from .pbr import parse_maps
        parse_maps(self.maps, self.finish)
        return self


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def auto_axis(bounds: np.ndarray) -> str:
    """The trunk axis for `--axis auto`: the longest bounding-box extent (grain runs along a part)."""
    return "xyz"[int(np.argmax(bounds[1] - bounds[0]))]


def mesh_units_m(options: BakeOptions, source_suffix: str) -> float | None:
    """Metres per mesh unit when known: glTF is metres by specification; OBJ/PLY/STL/OFF carry none."""
    if options.units == "auto":
        return 1.0 if source_suffix in (".glb", ".gltf") else None
    return UNITS_M.get(options.units)


def choose_scale(points_unscaled: np.ndarray, spec: specimen_mod.Specimen, options: BakeOptions,
                 unit_m: float | None) -> tuple[float, str, float, float]:
    """Specimen px per mesh unit s, its source, and the object's bounding cylinder (radius, half-height).

    Order: --specimen-width; the specimen's physical width when the mesh units are known; else
    auto-fit (the largest s at which the bounding cylinder about z fits the specimen cylinder).
    """
    radius = float(np.hypot(points_unscaled[:, 0], points_unscaled[:, 1]).max())
    half_h = float(np.abs(points_unscaled[:, 2]).max())
    if options.specimen_width is not None:
        return spec.width / options.specimen_width, "specimen-width", radius, half_h
    if spec.width_m and unit_m:
        return spec.width / (spec.width_m / unit_m), "physical", radius, half_h
    limits = []
    if radius > 0:
        limits.append(spec.usable_radius / (radius * ring_reach(options, spec)))
    if half_h > 0:
        limits.append(spec.height / 2.0 / half_h)
    if not limits:
        raise WoodbakeError("the mesh has zero extent: nothing to bake: export it with faces of non-zero area")
    return min(limits), "auto-fit", radius, half_h


def ring_reach(options: BakeOptions, spec: specimen_mod.Specimen) -> float:
    """How far out the lookups reach, as a factor of r: eq. 5 reads tex at r (1 + eta), so with the
    perturbation on, a point on the bounding cylinder reads up to 1 + max eta times its radius
    (1 + sum |A_i| for eq. 4's terms; the measured table's maximum for discs). Fitting r times this
    keeps every lookup inside the specimen instead of smearing its border column over the surface."""
    if options.mode != "perturbed":
        return 1.0
    if spec.shape is not None and len(spec.shape):
        return 1.0 + max(0.0, float(np.max(spec.shape)))
    return 1.0 + float(sum(abs(a) for a, _ in options.perturb))


def enlargement(spec: specimen_mod.Specimen, s: float, radius: float, half_h: float) -> float:
    """Eq. 7: C = max(d / w_s, h_b / h_s) for the bounding cylinder at scale s; 1 when it fits.

    The usable width is 2 min(u_c, w_s - u_c), which is w_s when the centre line is centred
    as the paper assumes.
    """
    d = 2.0 * radius * s
    h_b = 2.0 * half_h * s
    c = max(d / (2.0 * spec.usable_radius), h_b / spec.height)
    return c if c > 1.0 + 1e-9 else 1.0


@dataclass
class BakeResult:
    """What `bake_mesh` produced: the texture, the atlas it belongs to and the summary."""

    texture: np.ndarray
    mask: np.ndarray
    atlas: unwrap_mod.Atlas
    summary: dict = field(default_factory=dict)
    mesh: mesh_mod.MeshData | None = None   # the (repaired) mesh the atlas was made from: parts, scene
    pbr: dict | None = None                 # bake.pbr maps (padded), tangents, maps and finish; None = colour only


def _uv_charts(mesh: mesh_mod.MeshData) -> np.ndarray:
    """Chart id of each face: faces joined by corners that share both position and UV."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    key = np.concatenate([mesh.vertices, mesh.uv], axis=1)
    _, vid = np.unique(key, axis=0, return_inverse=True)
    fv = vid.reshape(-1)[mesh.faces]
    nf, nv = len(fv), int(fv.max()) + 1
    rows = np.repeat(np.arange(nf), 3)
    g = sp.coo_matrix((np.ones(3 * nf), (rows, nf + fv.reshape(-1))), shape=(nf + nv, nf + nv))
    return connected_components(g, directed=False)[1][:nf]


def _chart_gap_texels(mesh: mesh_mod.MeshData, charts: np.ndarray, resolution: int) -> float:
    """Smallest UV distance (texels) between two different charts, from points along their borders."""
    from scipy.spatial import cKDTree

    if charts.max() == 0:
        return math.inf
    f = mesh.faces
    he = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    ch = np.tile(charts, 3)
    q = mesh.uv[he]                                  # (E, 2, 2)
    und = np.sort(np.round(q.reshape(len(q), 4) * 2**30).astype(np.int64).reshape(-1, 2, 2), axis=1)
    _, inv, cnt = np.unique(und.reshape(len(q), 4), axis=0, return_inverse=True, return_counts=True)
    border = cnt[inv.reshape(-1)] == 1
    q, ch = q[border], ch[border]
    length = np.linalg.norm(q[:, 1] - q[:, 0], axis=1) * resolution
    steps = np.clip(np.ceil(length * 2), 1, 64).astype(int)
    t = [np.linspace(0, 1, n + 1) for n in steps]
    pts = np.concatenate([q[i, 0] + (q[i, 1] - q[i, 0]) * ti[:, None] for i, ti in enumerate(t)]) * resolution
    ids = np.concatenate([np.full(len(ti), ch[i]) for i, ti in enumerate(t)])
    tree = cKDTree(pts)
    pairs = tree.query_pairs(1.0, output_type="ndarray")
    pairs = pairs[ids[pairs[:, 0]] != ids[pairs[:, 1]]]
    if not len(pairs):
        return math.inf
    return float(np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1).min())


def _overlapping_faces(mesh: mesh_mod.MeshData, limit: int = 3) -> list[tuple[int, int]]:
    """Some face pairs whose UV triangles overlap (a face's UV centroid strictly inside another)."""
    from scipy.spatial import cKDTree

    q = mesh.uv[mesh.faces]
    cen = q.mean(axis=1)
    rad = np.linalg.norm(q - cen[:, None], axis=2).max(axis=1)
    tree = cKDTree(cen)
    found = []
    for i in np.argsort(-rad)[:20000]:
        a, b, c = q[i]
        d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(d) < 1e-18:
            continue
        for j in tree.query_ball_point(cen[i], rad[i]):
            if j == i:
                continue
            p = cen[j]
            l1 = ((b[1] - c[1]) * (p[0] - c[0]) + (c[0] - b[0]) * (p[1] - c[1])) / d
            l2 = ((c[1] - a[1]) * (p[0] - c[0]) + (a[0] - c[0]) * (p[1] - c[1])) / d
            if min(l1, l2, 1 - l1 - l2) > 1e-6:
                found.append((int(min(i, j)), int(max(i, j))))
                if len(found) >= limit:
                    return sorted(set(found))
    return sorted(set(found))


def _missing_uvs(mesh: mesh_mod.MeshData, without_uv: tuple[str, ...], n_parts: int) -> str:
    """What lacks UVs, truly: the whole mesh, or which of its parts (as loaded)."""
    if not without_uv or len(without_uv) >= n_parts:
        return "the mesh has no UVs"
    without_uv = sorted(without_uv)
    names = ", ".join(without_uv[:4]) + (f" and {len(without_uv) - 4} more" if len(without_uv) > 4 else "")
    return f"{len(without_uv)} of its {n_parts} parts have no UVs ({names})"


def _uv_decision(mesh: mesh_mod.MeshData, options: BakeOptions, without_uv: tuple[str, ...] = (),
                 n_parts: int = 1) -> tuple[bool, str, dict]:
    """Whether to keep the asset's UVs, why (one line), and the kept UVs' charts and gap.

    Kept when they lie in [0, 1], no UV triangle is degenerate or overlaps another (a texel
    must have one 3D point) and different charts lie at least a texel apart (room for gutters).
    `without_uv`/`n_parts`: the loaded parts that had no UVs, of how many.
    """
    if options.uv == "unwrap":
        return False, "unwrapped (--uv unwrap)", {}
    if mesh.uv is None:
        what = _missing_uvs(mesh, without_uv, n_parts)
        if options.uv == "keep" and what == "the mesh has no UVs":
            raise UsageError(f"mesh {mesh.name} has no UVs to keep: use --uv auto or --uv unwrap")
        if options.uv == "keep":
            raise UsageError(f"mesh {mesh.name} cannot keep its UVs: {what}; use --uv auto or --uv unwrap")
        return False, f"unwrapped: {what}", {}
    uv = mesh.uv[mesh.faces]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) * options.resolution ** 2
    reason, kept = "", {}
    if not np.all(np.isfinite(uv)) or uv.min() < -1e-6 or uv.max() > 1 + 1e-6:
        reason = "its UVs leave the [0, 1] square"
    elif np.any(uv_area2 < 1e-9):
        bad = np.nonzero(uv_area2 < 1e-9)[0]
        reason = (f"{len(bad)} of its UV triangles are degenerate (zero UV area, e.g. face {int(bad[0])}): "
                  "a texel would stand for many surface points")
    else:
        n = uv_overlaps(mesh.uv, mesh.faces, options.resolution)
        if n:
            pairs = _overlapping_faces(mesh)
            named = ", ".join(f"{a} and {b}" for a, b in pairs)
            reason = f"its UVs overlap ({n} texels are covered twice{', e.g. faces ' + named if named else ''})"
        else:
            charts = _uv_charts(mesh)
            gap = _chart_gap_texels(mesh, charts, options.resolution)
            kept = {"charts": int(charts.max()) + 1, "gap_px": gap}
            if gap < 1.0:
                reason = (f"two of its UV charts are only {gap:.2f} texels apart at {options.resolution}x"
                          f"{options.resolution}, leaving no room for gutters")
    if not reason:
        return True, "kept the mesh's own UVs", kept
    if options.uv == "keep":
        raise WoodbakeError(f"--uv keep: mesh {mesh.name} cannot be baked on its own UVs: {reason}; use --uv auto")
    return False, f"unwrapped: {reason}", {}


def bake_mesh(mesh: mesh_mod.MeshData, options: BakeOptions, source_suffix: str = ".obj",
              progress=None, placement_key: str | None = None) -> BakeResult:
    """Bake the wood solid texture of `options` onto `mesh`; pure arrays in, arrays out.

    `placement_key` names the asset for `random_placement` (default: `mesh.name`).
    """
    options.validate()
    without_uv, n_parts = tuple(getattr(mesh, "parts_without_uv", ())), max(1, len(mesh.parts))  # as loaded
    t = {}
    t0 = time.perf_counter()
    spec = specimen_mod.load(options.specimen, options.centre_u, kind=options.specimen_kind,
                             pith=options.pith, flatten=options.flatten)
    spec0 = spec
    t["specimen_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    checked = mesh_mod.check(mesh)
    dropped, mesh = len(mesh.faces) - len(checked.faces), checked
    repair_report = {"skipped": True}
    if options.repair:
        mesh, repair_report = repair_mod.repair(mesh)
        repair_report["zero_area_faces"] += dropped
        mesh = mesh_mod.check(mesh)
    t["repair_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    keep, uv_note, kept = _uv_decision(mesh, options, without_uv, n_parts)
    if keep:
        atlas = unwrap_mod.keep_uvs(mesh, **kept)
    else:
        atlas = unwrap_mod.unwrap(mesh, options.resolution, options.padding, timeout=options.unwrap_timeout,
                                  charts=options.charts)
    t["unwrap_s"] = time.perf_counter() - t0

    bounds = mesh.bounds
    axis = auto_axis(bounds) if options.axis == "auto" else options.axis
    centre = tuple(float(c) for c in (bounds[0] + bounds[1]) / 2.0)
    offset, tilt, spin, drawn = tuple(options.offset), options.tilt, options.spin, None
    if options.random_placement:
        from .batch import draw_placement
        drawn = draw_placement(options, placement_key or mesh.name, atlas.vertices, centre, axis)
        offset, tilt, spin = tuple(drawn["offset"]), drawn["tilt"], drawn["spin"]
    base = Placement(centre, axis, offset, tilt, spin, 1.0)
    unscaled = base.apply(atlas.vertices)
    s, scale_source, radius, half_h = choose_scale(unscaled, spec, options, mesh_units_m(options, source_suffix))
    c = enlargement(spec, s, radius * ring_reach(options, spec), half_h)
    notes = [spec0.kind_note] if spec0.kind_note else []
    t1 = time.perf_counter()
    bspline = c > 1.0 and options.enlarge != "synthesize"
    if c > 1.0 and options.enlarge == "synthesize":
        spec = specimen_mod.enlarge_synthesize(spec, c, seed=getattr(options, "seed", 0))
    elif bspline:
        # eq. 7 by B-spline at lookup time: the specimen resized C times is its cubic B-spline at
        # (u / C, v / C), so texture space is divided by C and nothing is built (memory and time
        # do not grow with C).
        spec = replace(spec, enlarge=float(c), enlarge_method="bspline")
        s = s / c
    t["enlarge_s"] = time.perf_counter() - t1
    if scale_source == "auto-fit" and spec.usable_radius < spec.width / 2 - 0.5 and \
            spec.usable_radius / radius <= spec.height / 2 / max(half_h, 1e-300):
        notes.append(f"the centre line at u={spec.uc:g} px leaves a usable radius of {spec.usable_radius:g} px "
                     "(the shorter side), which limits the fit")
    placement = Placement(centre, axis, offset, tilt, spin, s)
    points = placement.apply(atlas.vertices)
    part_summaries = []
    if options.per_part and len(mesh.parts) > 1:
        points, part_summaries = _per_part_points(mesh, atlas, points, spec, options, scale_source, s,
                                                  1.0 if bspline else c)
    params = WoodParams(options.mode, tuple(options.perturb))
    amps, freqs = params.terms()
    if spec.shape is not None and options.mode == "perturbed":   # disc: the measured ring shape replaces eta
        amps, freqs = np.asarray(spec.shape, np.float32), np.zeros(0, np.float32)
    t1 = time.perf_counter()
    plan = TexelPlan(atlas.uv, atlas.faces, points, options.resolution, options.tile, options.padding)
    t["raster_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    sub = sub_grid(plan.geom, int(round(math.sqrt(options.samples))), options.filter)
    bound = footprint_bound(plan.geom, sub, amps, freqs) if options.filter == "box" else MAX_HALF_PX
    prefilter = prepare_prefilter(options.filter, spec.pixels, max_half=bound,   # table builds count as bake time
                                  gain=footprint_gain(amps, freqs))
    from . import pbr as pbr_mod
    maps = pbr_mod.parse_maps(options.maps, options.finish)
    pbr = None
    if maps == ("base",):
        rgb, mask, evaluated = bake_texture(plan, options.samples, spec.pixels, spec.uc, params.mode_id,
                                            amps, freqs, progress=progress, prefilter=prefilter, sub=sub,
                                            bspline=bspline)
    else:
        tangents = pbr_mod.vertex_tangents(atlas.vertices, atlas.faces, atlas.normals, atlas.uv)
        frames = pbr_mod.frame_table(points, atlas.vertices, atlas.faces, atlas.normals, tangents)
        rgb, mask, evaluated, images = pbr_mod.bake_pbr(
            plan, options.samples, spec.pixels, spec.uc, params.mode_id, amps, freqs, frames,
            pbr_mod.FINISHES[options.finish], progress=progress, prefilter=prefilter, sub=sub, bspline=bspline)
        pbr = {"maps": maps, "finish": options.finish, "tangents": tangents, "images": images}
    t["bake_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    texture = fill_empty(rgb, mask)
    if pbr is not None:
        pbr["images"] = {k: (fill_empty(v, mask) if v is not None else None) for k, v in pbr["images"].items()}
    t["pad_s"] = time.perf_counter() - t2
    summary = {
        "texture": {"width": options.resolution, "height": options.resolution,
                    "covered_texels": int((mask == 1).sum()), "gutter_texels": int((mask == 2).sum())},
        "specimen": {"name": spec.name, "path": spec.path, "width_px": spec0.width,
                     "height_px": spec0.height, "centre_u": spec0.uc,
                     "px_per_unit": s, "scale_source": scale_source, "enlarge": c,
                     "enlarge_method": spec.enlarge_method, "width_m": spec.width_m, "kind": spec.kind,
                     "centre_detected": spec0.centre_detected, "centre_confidence": spec0.centre_confidence,
                     "flatten": spec0.flattened, "kind_source": spec0.kind_source,
                     **({"disc_evidence": spec0.disc_evidence} if spec0.disc_evidence is not None else {}),
                     **({"pith": list(spec0.pith), "pith_detected": spec0.pith_detected,
                         "pith_confidence": spec0.pith_confidence,
                         "ring_shape": "measured" if options.mode == "perturbed" else "circles (--mode)",
                         "ring_stretch_range": [float((1 / (1 + spec0.shape)).min()),
                                                float((1 / (1 + spec0.shape)).max())]}
                        if spec0.kind == "disc" else {})},
        "placement": {"axis": axis, "offset": list(offset), "tilt": tilt, "spin": spin, "random": drawn,
                      "mode": options.mode, "perturb": [list(p) for p in params.perturb] if options.mode == "perturbed" else [],
                      "centre": list(centre), "bounding_cylinder": {"radius": radius, "half_height": half_h}},
        "repair": repair_report,
        "parts": part_summaries or [p.name for p in mesh.parts],
        "atlas": {"attempts": atlas.attempts, "method": atlas.method, "utilization": atlas.utilization, "charts": atlas.charts,
                  "gap_px": atlas.gap_px, "uv": uv_note, "charting": atlas.charting,
                  "charting_s": atlas.charting_s, "packing_s": atlas.packing_s, "uv_area": atlas.uv_area,
                  "stretch_mean": atlas.stretch_mean, "stretch_p95": atlas.stretch_p95, "vertices": int(len(atlas.vertices)),
                  "faces": int(len(atlas.faces))},
        "samples_per_texel": options.samples,
        "maps": list(maps),
        "finish": options.finish,
        "filter": prefilter.name,
        "samples_evaluated": int(evaluated),
        "padding": options.padding,
        "notes": notes,
        "timings": t,
    }
    return BakeResult(texture, mask, atlas, finite_or_none(summary), mesh, pbr)   # strict JSON: undefined -> null


def _per_part_points(mesh, atlas, points, spec, options, scale_source, s_global, c_global):
    """--per-part: each part's atlas vertices placed by the part's own centre, axis and scale."""
    points = points.copy()
    face_part = np.zeros(len(atlas.faces), np.int64)
    for i, p in enumerate(mesh.parts):
        face_part[p.face_start:p.face_stop] = i
    vpart = np.full(len(atlas.vertices), -1, np.int64)
    vpart[atlas.faces.reshape(-1)] = np.repeat(face_part, 3)
    out = []
    for i, p in enumerate(mesh.parts):
        sel = vpart == i
        if not sel.any():
            continue
        pv = atlas.vertices[sel]
        b = np.array([pv.min(axis=0), pv.max(axis=0)])
        axis = auto_axis(b) if options.axis == "auto" else options.axis
        centre = tuple(float(x) for x in (b[0] + b[1]) / 2.0)
        base = Placement(centre, axis, tuple(options.offset), options.tilt, options.spin, 1.0)
        unscaled = base.apply(pv)
        s = s_global   # --specimen-width or a physical width: the same px per unit for every part
        if scale_source == "auto-fit":
            # auto-fit on the specimen the whole bake uses
            radius = float(np.hypot(unscaled[:, 0], unscaled[:, 1]).max())
            half_h = float(np.abs(unscaled[:, 2]).max())
            lim = [x for x in ((spec.usable_radius / (radius * ring_reach(options, spec))) if radius > 0 else None,
                               (spec.height / 2.0 / half_h) if half_h > 0 else None) if x]
            s = min(lim) if lim else 1.0
        points[sel] = Placement(centre, axis, tuple(options.offset), options.tilt, options.spin, s).apply(pv)
        out.append({"name": p.name, "axis": axis, "centre": list(centre), "px_per_unit": s / c_global})
    return points, out


def default_output(input_path: str | os.PathLike) -> Path:
    """`<stem>_wood.glb` in the current directory."""
    return Path.cwd() / f"{Path(input_path).stem}_wood.glb"


def _check_output(input_path: Path, output: Path) -> None:
    fmt = export_mod.format_of(output)
    targets = [output]
    if fmt == "obj":
        targets += [output.with_suffix(".mtl"), output.with_suffix(".png")]
    for tgt in targets:
        if tgt.exists() and input_path.exists() and os.path.samefile(tgt, input_path):
            raise UsageError(f"output {tgt} is the input mesh: choose another -o (woodbake never overwrites its input)")
        if tgt.resolve() == input_path.resolve():
            raise UsageError(f"output {tgt} is the input mesh: choose another -o (woodbake never overwrites its input)")
    folder = output.parent
    if not folder.is_dir():
        raise WoodbakeError(f"output folder {folder} does not exist: create it or choose another -o")
    if not os.access(folder, os.W_OK):
        raise WoodbakeError(f"output folder {folder} is not writable: choose another -o")
    from .files import probe_writable
    probe_writable(folder)


def bake_file(input_path: str | os.PathLike, output: str | os.PathLike | None = None,
              options: BakeOptions | None = None, progress=None) -> dict:
    """Bake one mesh file and export it; returns the JSON summary (see README)."""
    options = (options or BakeOptions()).validate()
    input_path = Path(input_path)
    output = Path(output) if output is not None else default_output(input_path)
    _check_output(input_path, output)
    with mesh_mod.deterministic_names(input_path.name):
        return _bake_file(input_path, output, options, progress)


def _bake_file(input_path: Path, output: Path, options: BakeOptions, progress) -> dict:
    t0 = time.perf_counter()
    mesh = mesh_mod.load(input_path)
    load_s = time.perf_counter() - t0
    result = bake_mesh(mesh, options, input_path.suffix.lower(), progress=progress, placement_key=input_path.name)
    t1 = time.perf_counter()
    atlas = result.atlas
    baked = result.mesh
    png = export_mod.png_bytes(result.texture)
    encode_s = time.perf_counter() - t1
    t1 = time.perf_counter()
    outputs = export_mod.export_asset(atlas.vertices, atlas.faces, atlas.normals, atlas.uv, result.texture, output,
                                      parts=baked.parts if baked is not None else None,
                                      gltf=baked.gltf if baked is not None else None,
                                      name=baked.name if baked is not None else input_path.stem, up=options.up,
                                      png=png, pbr=result.pbr)
    summary = {"input": str(input_path), "outputs": outputs, "version": __version__, **result.summary}
    timings = summary["timings"]
    timings["load_s"] = load_s
    timings["encode_s"] = encode_s                  # the texture's PNG
    timings["export_s"] = time.perf_counter() - t1  # the files: mesh data, containers, atomic writes
    timings["total_s"] = time.perf_counter() - t0
    summary["timings"] = {k: round(timings.get(k, 0.0), 4) for k in
                          ("load_s", "specimen_s", "repair_s", "unwrap_s", "enlarge_s", "raster_s", "bake_s", "pad_s",
                           "encode_s", "export_s", "total_s")}
    summary["options"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}
    return finite_or_none(summary)
