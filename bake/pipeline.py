"""The bake pipeline: mesh -> atlas -> texel samples -> colours -> texture -> files.

`bake_file` is the library entry the CLI calls; `bake_mesh` does the work on arrays.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from bake import __version__
from bake import summary as summary_mod
from bake.atlas import unwrap as unwrap_mod
from bake.atlas.uvcheck import uv_decision
from bake.errors import UsageError, WoodbakeError
from bake.export import asset as export_mod
from bake.export.encode import SUFFIX
from bake.files import finite_or_none, probe_writable
from bake.mesh import load as mesh_mod
from bake.mesh import repair as repair_mod
from bake.options import BakeOptions
from bake.specimen import library as specimen_mod
from bake.specimen.scale import choose_scale, enlargement, fit_scale, mesh_units_m, ring_reach
from bake.texel.raster import TexelPlan
from bake.texture.bake import bake_pbr, bake_texture, kernels_cached
from bake.texture import pbr as pbr_mod
from bake.texture.pad import fill_empty
from bake.wood.model import WoodParams
from bake.wood.placement import Placement, auto_axis, bounding_cylinder, draw_placement
from bake.wood.footprint import MAX_HALF_PX, footprint_bound, footprint_gain, sub_grid
from bake.wood.prefilter import prepare as prepare_prefilter


@dataclass
class BakeResult:
    """What `bake_mesh` produced: the texture, the atlas it belongs to and the summary."""

    texture: np.ndarray
    mask: np.ndarray
    atlas: unwrap_mod.Atlas
    summary: dict = field(default_factory=dict)
    mesh: mesh_mod.MeshData | None = None   # the (repaired) mesh the atlas was made from: parts, scene
    pbr: dict | None = None                 # bake.texture.pbr maps (padded), tangents, maps and finish; None = colour only


def bake_mesh(mesh: mesh_mod.MeshData, options: BakeOptions, source_suffix: str = ".obj",
              progress=None, placement_key: str | None = None, compile_ahead: bool = True,
              _ahead_child: bool = False) -> BakeResult:
    """Bake the wood solid texture of `options` onto `mesh`; pure arrays in, arrays out.

    `placement_key` names the asset for `random_placement` (default: `mesh.name`); `compile_ahead`:
    on a first run, compile the texture stage's kernels in a child meanwhile (`_compile_ahead`).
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
    ahead = _CompileAhead(child=True) if _ahead_child else _compile_ahead(mesh, options) if compile_ahead else None
    try:
        return _bake_rest(mesh, options, source_suffix, progress, placement_key, t, spec, spec0, without_uv,
                          n_parts, dropped, repair_report, ahead)
    finally:
        if ahead is not None:
            ahead.stop()


AHEAD_RESOLUTION = 64   # the compile-ahead child's texture: the kernels' types do not depend on its size
AHEAD_WAIT_S = 300.0     # longest wait for the child (its tile kernel compiles in 15-40 s)


class _CompileAhead:
    """A compile-ahead child seen from the bake (`pid`), or, `child`, the bake running in it (which
    stops after the bake stage). `wait` and `stop` end the child once: later calls do nothing."""

    def __init__(self, pid: int | None = None, child: bool = False):
        self.pid, self.child = pid, child

    def wait(self) -> None:
        """Compile the push-pull kernels here (a 4² fill of the bake's types), then wait for the child;
        past AHEAD_WAIT_S (stuck) it is stopped and this process compiles what it needs itself."""
        if self.pid is None:
            return
        fill_empty(np.zeros((4, 4, 3), np.uint8), np.eye(4, dtype=np.uint8))
        deadline = time.monotonic() + AHEAD_WAIT_S
        while time.monotonic() < deadline:
            try:
                if os.waitpid(self.pid, os.WNOHANG)[0]:
                    self.pid = None
                    return
            except ChildProcessError:
                self.pid = None
                return
            time.sleep(0.02)
        self.stop()

    def stop(self) -> None:
        """Stop the child if it still runs (the bake failed before needing it) and reap it."""
        if self.pid is None:
            return
        import signal  # lazy: only where a compile-ahead child ran
        pid, self.pid = self.pid, None
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
            os.waitpid(pid, 0)


def _compile_ahead(mesh: mesh_mod.MeshData, options: BakeOptions) -> _CompileAhead | None:
    """A first run's compile time, shared between the two cores (issue 12): where numba's cache lacks this source version's
    tile kernel, a forked child bakes one face of `mesh` (all its vertices, so the placement, scale and
    eq. 7 decision are the same; its own UVs, at AHEAD_RESOLUTION²) with `options` and throws the result
    away. It compiles the texture stage's kernels (the tile kernel is half of all compile time) into the
    cache on the second core while this process unwraps and rasterises; `_CompileAhead.wait` waits for it before
    the bake, which then loads them. Returns the child's handle, or None (nothing started) with the kernels
    cached, one core, not on Linux, other threads in this process, in a pool worker, or with
    WOODBAKE_COMPILE_AHEAD=off (=always: even when cached, for tests)."""
    mode = os.environ.get("WOODBAKE_COMPILE_AHEAD", "auto")   # auto | off | always (tests: even when cached)
    mp = sys.modules.get("multiprocessing")   # a --jobs pool worker: its siblings use the other cores
    if mode == "off" or (mode != "always" and (kernels_cached() or threading.active_count() > 1
                                               or (mp is not None and mp.parent_process() is not None))) \
            or not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2 or len(mesh.faces) == 0:
        return None   # (other threads: a lock they hold would stay held in the child; macOS: fork is unsafe there)
    uv = np.zeros((len(mesh.vertices), 2))
    uv[mesh.faces[0]] = ((0.1, 0.1), (0.9, 0.1), (0.1, 0.9))
    one = mesh_mod.MeshData(mesh.vertices, mesh.faces[:1], mesh.normals, uv, mesh.name)
    tiny = replace(options, resolution=AHEAD_RESOLUTION, padding=min(options.padding, 8), uv="keep", repair=False,
                   per_part=False)
    try:
        pid = os.fork()
    except OSError:
        return None
    if pid:
        return _CompileAhead(pid)
    try:   # the child: quiet, no files, and out without the interpreter's teardown
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        bake_mesh(one, tiny, _ahead_child=True)
    finally:
        os._exit(0)


def _bake_rest(mesh, options, source_suffix, progress, placement_key, t, spec, spec0, without_uv, n_parts,
               dropped, repair_report, ahead) -> BakeResult:
    """bake_mesh from the unwrap on (split off so a compile-ahead child is always ended)."""
    t0 = time.perf_counter()
    keep, uv_note, kept = uv_decision(mesh, options.uv, options.resolution, without_uv, n_parts)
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
        drawn = draw_placement(options.seed, placement_key or mesh.name, atlas.vertices, centre, axis,
                               offset=options.offset, tilt=options.tilt, spin=options.spin,
                               max_offset=options.max_offset, max_tilt=options.max_tilt)
        offset, tilt, spin = tuple(drawn["offset"]), drawn["tilt"], drawn["spin"]
    base = Placement(centre, axis, offset, tilt, spin)   # s = 1: mesh units
    unscaled = base.apply(atlas.vertices)
    reach = ring_reach(options.mode, options.perturb, spec)
    s, scale_source, radius, half_h = choose_scale(unscaled, spec, options.specimen_width,
                                                   mesh_units_m(options.units, source_suffix), reach)
    c = enlargement(spec, s, radius * reach, half_h)
    notes = [spec0.kind_note] if spec0.kind_note else []
    t1 = time.perf_counter()
    bspline = c > 1.0 and options.enlarge != "synthesize"
    synth = None
    if c > 1.0 and options.enlarge == "synthesize":
        # eq. 7 by synthesis at lookup time (bake.specimen.synthesis): small tables map the enlarged
        # specimen onto the original, ring scale kept, so nothing C^2-sized is built
        from bake.specimen.synthesis import build as build_synthesis  # lazy: only this option needs the synthesis
        synth = build_synthesis(spec.pixels, spec.uc, c, seed=getattr(options, "seed", 0))
        spec = replace(spec, enlarge=float(c), enlarge_method="synthesize")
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
    placement = base.scaled(s)
    points = placement.apply(atlas.vertices)
    part_summaries = []
    if options.per_part and len(mesh.parts) > 1:
        points, part_summaries = _per_part_points(mesh, atlas, points, spec, options, scale_source, s,
                                                  1.0 if bspline or synth is not None else c)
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
    maps = pbr_mod.parse_maps(options.maps, options.finish)
    pbr = None
    if ahead is not None:
        ahead.wait()   # a compile-ahead child's kernels are in the cache now
    spec4 = specimen_mod.cached_prepared(spec.pixels)   # the kernels' specimen, L in its 4th channel
    if maps == ("base",):
        rgb, mask, evaluated = bake_texture(plan, options.samples, spec.pixels, spec.uc, params.mode_id,
                                            amps, freqs, progress=progress, prefilter=prefilter, sub=sub,
                                            bspline=bspline, synth=synth, spec4=spec4)
    else:
        tangents = pbr_mod.vertex_tangents(atlas.vertices, atlas.faces, atlas.normals, atlas.uv)
        frames = pbr_mod.frame_table(points, atlas.vertices, atlas.faces, atlas.normals, tangents)
        rgb, mask, evaluated, images = bake_pbr(
            plan, options.samples, spec.pixels, spec.uc, params.mode_id, amps, freqs, frames=frames,
            finish=pbr_mod.FINISHES[options.finish], progress=progress, prefilter=prefilter, sub=sub, bspline=bspline,
            synth=synth, spec4=spec4)
        pbr = {"maps": maps, "finish": options.finish, "tangents": tangents, "images": images}
    t["bake_s"] = time.perf_counter() - t1
    if ahead is not None and ahead.child:
        return None
    t2 = time.perf_counter()
    texture = fill_empty(rgb, mask)
    if pbr is not None:
        pbr["images"] = {k: (fill_empty(v, mask) if v is not None else None) for k, v in pbr["images"].items()}
    t["pad_s"] = time.perf_counter() - t2
    summary = {
        "texture": summary_mod.texture(mask, options.resolution),
        "specimen": summary_mod.specimen(spec0, spec, s, scale_source, c, options.mode),
        "placement": summary_mod.placement(placement, drawn, options.mode, params.perturb, radius, half_h),
        "repair": repair_report,
        "parts": part_summaries or [p.name for p in mesh.parts],
        "atlas": summary_mod.atlas(atlas, uv_note),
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
        base = Placement(centre, axis, tuple(options.offset), options.tilt, options.spin)
        s = s_global   # --specimen-width or a physical width: the same px per unit for every part
        if scale_source == "auto-fit":   # auto-fit on the specimen the whole bake uses
            radius, half_h = bounding_cylinder(base.apply(pv))
            s = fit_scale(spec, radius, half_h, ring_reach(options.mode, options.perturb, spec)) or 1.0
        points[sel] = base.scaled(s).apply(pv)
        out.append({"name": p.name, "axis": axis, "centre": list(centre), "px_per_unit": s / c_global})
    return points, out


def default_output(input_path: str | os.PathLike) -> Path:
    """`<stem>_wood.glb` in the current directory."""
    return Path.cwd() / f"{Path(input_path).stem}_wood.glb"


def _check_output(input_path: Path, output: Path, texture_format: str = "png") -> None:
    fmt = export_mod.format_of(output)
    targets = [output]
    if fmt == "obj":
        targets += [output.with_suffix(".mtl"), output.with_suffix(SUFFIX[texture_format])]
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
    probe_writable(folder)


def bake_file(input_path: str | os.PathLike, output: str | os.PathLike | None = None,
              options: BakeOptions | None = None, progress=None) -> dict:
    """Bake one mesh file and export it; returns the JSON summary (see README)."""
    options = (options or BakeOptions()).validate()
    input_path = Path(input_path)
    output = Path(output) if output is not None else default_output(input_path)
    _check_output(input_path, output, options.texture_format)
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
    tf = options.texture_format
    png, coded = export_mod.colour_bytes(result.texture, tf, export_mod.format_of(output))
    encode_s = time.perf_counter() - t1
    t1 = time.perf_counter()
    outputs = export_mod.export_asset(atlas.vertices, atlas.faces, atlas.normals, atlas.uv, result.texture, output,
                                      parts=baked.parts if baked is not None else None,
                                      gltf=baked.gltf if baked is not None else None,
                                      name=baked.name if baked is not None else input_path.stem, up=options.up,
                                      png=png, pbr=result.pbr, texture_format=tf, coded=coded)
    summary = {"input": str(input_path), "outputs": outputs, "version": __version__, **result.summary}
    timings = summary["timings"]
    timings["load_s"] = load_s
    timings["encode_s"] = encode_s                  # the colour texture's file (PNG, JPEG or WebP)
    timings["export_s"] = time.perf_counter() - t1  # the files: mesh data, containers, atomic writes
    timings["total_s"] = time.perf_counter() - t0
    summary["timings"] = {k: round(timings.get(k, 0.0), 4) for k in
                          ("load_s", "specimen_s", "repair_s", "unwrap_s", "enlarge_s", "raster_s", "bake_s", "pad_s",
                           "encode_s", "export_s", "total_s")}
    summary["options"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}
    return finite_or_none(summary)
