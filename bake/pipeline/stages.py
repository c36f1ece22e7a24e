"""The bake's stages, each a plain function from the records it needs to the records it makes.

`bake.pipeline.run` lists them in order (load -> specimen -> repair -> unwrap -> place -> enlarge ->
raster -> bake -> pad -> encode -> export) and times each; nothing here keeps state between calls.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bake.atlas import unwrap as unwrap_mod
from bake.atlas.uvcheck import uv_decision
from bake.export import asset as export_mod
from bake.mesh import load as mesh_mod
from bake.mesh import repair as repair_mod
from bake.options import BakeOptions
from bake.pipeline.records import Cut, Log, Maps
from bake.specimen import library as specimen_mod
from bake.specimen.library import Specimen
from bake.specimen.scale import choose_scale, enlargement, fit_scale, mesh_units_m, ring_reach
from bake.texel.raster import TexelPlan
from bake.texture import pbr as pbr_mod
from bake.texture.bake import bake_pbr, bake_texture
from bake.texture.pad import fill_empty
from bake.wood.model import WoodParams
from bake.wood.placement import Placement, auto_axis, bounding_cylinder, draw_placement
from bake.wood.footprint import MAX_HALF_PX, footprint_bound, footprint_gain, sub_grid
from bake.wood.prefilter import prepare as prepare_prefilter


def load_mesh(input_path: Path) -> mesh_mod.MeshData:
    """Read the mesh file (every format `bake.mesh.load` knows)."""
    return mesh_mod.load(input_path)


def load_specimen(options: BakeOptions) -> Specimen:
    """The specimen photo, decoded to linear light and prepared (centre line, disc, flattening)."""
    return specimen_mod.load(options.specimen, options.centre_u, kind=options.specimen_kind, pith=options.pith,
                             flatten=options.flatten)


def repair_mesh(loaded: mesh_mod.MeshData, options: BakeOptions) -> tuple[mesh_mod.MeshData, dict]:
    """Drop faces of no area, then (unless `--no-repair`) the pymeshlab repair; returns (mesh, counts)."""
    checked = mesh_mod.check(loaded)
    dropped, mesh = len(loaded.faces) - len(checked.faces), checked
    if not options.repair:
        return mesh, {"skipped": True}
    mesh, report = repair_mod.repair(mesh)
    report["zero_area_faces"] += dropped
    return mesh_mod.check(mesh), report


def unwrap_mesh(mesh: mesh_mod.MeshData, loaded: mesh_mod.MeshData,
                options: BakeOptions) -> tuple[unwrap_mod.Atlas, str]:
    """The atlas: the asset's own UVs when usable (`--uv`), else charts packed into one square;
    returns (atlas, why: one line for the summary)."""
    without_uv, n_parts = tuple(loaded.parts_without_uv), max(1, len(loaded.parts))   # as loaded
    keep, uv_note, kept = uv_decision(mesh, options.uv, options.resolution, without_uv, n_parts)
    if keep:
        return unwrap_mod.keep_uvs(mesh, **kept), uv_note
    return unwrap_mod.unwrap(mesh, options.resolution, options.padding, timeout=options.unwrap_timeout,
                             charts=options.charts), uv_note


def place(mesh: mesh_mod.MeshData, atlas: unwrap_mod.Atlas, specimen: Specimen, options: BakeOptions,
          key: str | None, suffix: str) -> Cut:
    """Eq. 6 and the scale: the trunk axis, offset, tilt and spin (drawn per asset with
    `--random-placement`), s (specimen px per mesh unit) and eq. 7's C; the atlas vertices in texture space."""
    bounds = mesh.bounds
    axis = auto_axis(bounds) if options.axis == "auto" else options.axis
    centre = tuple(float(c) for c in (bounds[0] + bounds[1]) / 2.0)
    offset, tilt, spin, drawn = tuple(options.offset), options.tilt, options.spin, None
    if options.random_placement:
        drawn = draw_placement(options.seed, key or mesh.name, atlas.vertices, centre, axis,
                               offset=options.offset, tilt=options.tilt, spin=options.spin,
                               max_offset=options.max_offset, max_tilt=options.max_tilt)
        offset, tilt, spin = tuple(drawn["offset"]), drawn["tilt"], drawn["spin"]
    base = Placement(centre, axis, offset, tilt, spin)   # s = 1: mesh units
    reach = ring_reach(options.mode, options.perturb, specimen)
    s, scale_source, radius, half_h = choose_scale(base.apply(atlas.vertices), specimen, options.specimen_width,
                                                   mesh_units_m(options.units, suffix), reach)
    c = enlargement(specimen, s, radius * reach, half_h)
    at_lookup = c > 1.0   # eq. 7 at lookup time: B-spline divides texture space by C; synthesis keeps it
    if at_lookup and options.enlarge != "synthesize":
        s = s / c
    notes = [specimen.kind_note] if specimen.kind_note else []
    if scale_source == "auto-fit" and specimen.usable_radius < specimen.width / 2 - 0.5 and \
            specimen.usable_radius / radius <= specimen.height / 2 / max(half_h, 1e-300):
        notes.append(f"the centre line at u={specimen.uc:g} px leaves a usable radius of {specimen.usable_radius:g} px "
                     "(the shorter side), which limits the fit")
    placement = base.scaled(s)
    points = placement.apply(atlas.vertices)
    parts = []
    if options.per_part and len(mesh.parts) > 1:
        points, parts = _per_part_points(mesh, atlas, points, specimen, options, scale_source, s,
                                         1.0 if at_lookup else c)
    return Cut(placement, points, s, scale_source, radius, half_h, c, drawn, parts, tuple(notes))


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


def enlarge(cut: Cut, specimen: Specimen, options: BakeOptions) -> Log:
    """Eq. 7 when the object outgrows the specimen, at lookup time (nothing C^2-sized is built):
    by B-spline (the specimen resized C times is its cubic B-spline at (u / C, v / C): `place`
    divided texture space by C) or by synthesis (small tables map the enlarged specimen onto the
    original, ring scale kept); and the ring terms of eq. 4 the lookups use."""
    c, synthesis, bspline = cut.enlarge, None, False
    if c > 1.0 and options.enlarge == "synthesize":
        # lazy: only this option needs the synthesis tables (and their imports)
        from bake.specimen.synthesis import build as build_synthesis
        synthesis = build_synthesis(specimen.pixels, specimen.uc, c, seed=options.seed)
        specimen = replace(specimen, enlarge=float(c), enlarge_method="synthesize")
    elif c > 1.0:
        bspline = True
        specimen = replace(specimen, enlarge=float(c), enlarge_method="bspline")
    params = WoodParams(options.mode, tuple(options.perturb))
    amps, freqs = params.terms()
    if specimen.shape is not None and options.mode == "perturbed":   # disc: the measured ring shape replaces eta
        amps, freqs = np.asarray(specimen.shape, np.float32), np.zeros(0, np.float32)
    return Log(specimen, synthesis, bspline, params.mode_id, params.perturb, amps, freqs)


def rasterise(atlas: unwrap_mod.Atlas, cut: Cut, options: BakeOptions) -> TexelPlan:
    """Which triangle owns each texel's sub-samples, and each triangle's texel -> texture-space map."""
    return TexelPlan(atlas.uv, atlas.faces, cut.points, options.resolution, options.tile, options.padding)


def bake_maps(plan: TexelPlan, atlas: unwrap_mod.Atlas, cut: Cut, log: Log, options: BakeOptions,
              progress) -> Maps:
    """Every texel's sub-samples through the wood (area-sampled by the prefilter), averaged in linear
    light and stored as 8-bit sRGB; with the PBR maps, their roughness, normal and anisotropy too."""
    spec = log.specimen
    sub = sub_grid(plan.geom, int(round(math.sqrt(options.samples))), options.filter)
    bound = footprint_bound(plan.geom, sub, log.amps, log.freqs) if options.filter == "box" else MAX_HALF_PX
    prefilter = prepare_prefilter(options.filter, spec.pixels, max_half=bound,   # table builds count as bake time
                                  gain=footprint_gain(log.amps, log.freqs))
    maps = pbr_mod.parse_maps(options.maps, options.finish)
    spec4 = specimen_mod.cached_prepared(spec.pixels)   # the kernels' specimen, L in its 4th channel
    if maps == ("base",):
        rgb, mask, evaluated = bake_texture(plan, options.samples, spec.pixels, spec.uc, log.mode_id, log.amps,
                                            log.freqs, progress=progress, prefilter=prefilter, sub=sub,
                                            bspline=log.bspline, synth=log.synthesis, spec4=spec4)
        return Maps(rgb, mask, int(evaluated), prefilter.name)
    tangents = pbr_mod.vertex_tangents(atlas.vertices, atlas.faces, atlas.normals, atlas.uv)
    frames = pbr_mod.frame_table(cut.points, atlas.vertices, atlas.faces, atlas.normals, tangents)
    rgb, mask, evaluated, images = bake_pbr(
        plan, options.samples, spec.pixels, spec.uc, log.mode_id, log.amps, log.freqs, frames=frames,
        finish=pbr_mod.FINISHES[options.finish], progress=progress, prefilter=prefilter, sub=sub, bspline=log.bspline,
        synth=log.synthesis, spec4=spec4)
    pbr = {"maps": maps, "finish": options.finish, "tangents": tangents, "images": images}
    return Maps(rgb, mask, int(evaluated), prefilter.name, pbr)


def pad_maps(maps: Maps) -> Maps:
    """Fill every texel no chart covers by push-pull from the covered ones (beyond the exact gutters),
    so mip levels and bilinear taps never blend in a background colour."""
    pbr = maps.pbr
    if pbr is not None:
        pbr = {**pbr, "images": {k: (fill_empty(v, maps.mask) if v is not None else None)
                                 for k, v in pbr["images"].items()}}
    return replace(maps, colour=fill_empty(maps.colour, maps.mask), pbr=pbr)


def encode(maps: Maps, options: BakeOptions, output: Path) -> tuple[bytes | None, bytes | None]:
    """The colour texture's file bytes: (PNG, the JPEG or WebP of `--texture-format`)."""
    return export_mod.colour_bytes(maps.colour, options.texture_format, export_mod.format_of(output))


def export(atlas: unwrap_mod.Atlas, mesh: mesh_mod.MeshData, maps: Maps, coded: tuple, options: BakeOptions,
           output: Path) -> list[str]:
    """Write the asset (GLB, glTF or OBJ + MTL + textures) atomically; returns every file written."""
    png, other = coded
    return export_mod.export_asset(atlas, maps.colour, output, parts=mesh.parts, gltf=mesh.gltf, name=mesh.name,
                                   up=options.up, png=png, pbr=maps.pbr, texture_format=options.texture_format,
                                   coded=other)
