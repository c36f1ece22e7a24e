"""The bake's stages, each a plain function from the records it needs to the records it makes.

`bake.pipeline.run` lists them in order (load -> specimen -> boards -> repair -> unwrap -> place ->
enlarge -> raster -> bake -> pad -> encode -> export) and times each; the place stage is
`bake.pipeline.grain.place`. Nothing here keeps state between calls.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bake.atlas import density
from bake.atlas import pages as pages_mod
from bake.atlas import unwrap as unwrap_mod
from bake.atlas.uvcheck import uv_decision
from bake.errors import UsageError
from bake.export import asset as export_mod
from bake.export import ktx2 as ktx2_mod
from bake.files import available_memory, check_input_file
from bake.mesh import boards as boards_mod
from bake.mesh import load as mesh_mod
from bake.mesh import normals as normals_mod
from bake.mesh import refs as refs_mod
from bake.mesh import sanity as sanity_mod
from bake.mesh import repair as repair_mod
from bake.mesh.topology import unique_rows
from bake.options import BYTES_PER_TEXEL, MAX_RESOLUTION, BakeOptions
from bake.pipeline.records import Cut, Log, Maps
from bake.specimen import library as specimen_mod
from bake.specimen.library import Specimen
from bake.specimen.scale import mesh_units_m
from bake.texel.raster import TexelPlan
from bake.texture import grid as grid_mod
from bake.texture import pbr as pbr_mod
from bake.texture.bake import bake_pbr, bake_texture
from bake.texture.pad import fill_empty
from bake.wood.model import WoodParams
from bake.wood.footprint import MAX_HALF_PX, footprint_bound, footprint_gain, sub_grid
from bake.wood.prefilter import prepare as prepare_prefilter


def check_mesh_path(path: Path) -> None:
    """A mesh path that is missing, of an unknown type or no regular file: one usage line, nothing read."""
    if not path.exists():   # the command line names what is not there: a usage mistake (exit 2)
        raise UsageError(f"mesh {path} not found: check the path")
    if not path.is_dir() and path.suffix.lower() not in mesh_mod.MESH_SUFFIXES:
        raise UsageError(f"mesh {path} has an unsupported type {path.suffix or '(none)'}: "
                         "use OBJ, PLY, STL, OFF, GLB or glTF")
    check_input_file(path, "mesh")   # /dev/zero, a FIFO: one line, never read


def load_mesh(input_path: Path, options: BakeOptions) -> tuple[mesh_mod.MeshData, tuple[str, ...]]:
    """Read the mesh file (every format `bake.mesh.load` knows), and the notes of the loading: the
    references it makes outside its folder, not read (`bake.mesh.refs`), what looks damaged (`bake.mesh.sanity`)."""
    notes = []
    check_mesh_path(Path(input_path))
    if Path(input_path).is_file():   # else bake.mesh.load's own line (missing, a folder)
        _refs, note = refs_mod.check(input_path, options.allow_outside_refs)
        notes = ([note] if note else []) + sanity_mod.check_file(input_path, options.instances == "shared")
    mesh = mesh_mod.load(input_path, allow_outside_refs=options.allow_outside_refs, instances=options.instances)
    sanity_mod.check_loaded(mesh)
    return mesh, tuple(notes)


def load_specimen(options: BakeOptions) -> Specimen:
    """The specimen photo, decoded to linear light and prepared (centre line, disc, flattening)."""
    return specimen_mod.load(options.specimen, options.centre_u, kind=options.specimen_kind, pith=options.pith,
                             flatten=options.flatten)


def find_boards(loaded: mesh_mod.MeshData, options: BakeOptions) -> tuple[mesh_mod.MeshData, tuple]:
    """`--grain boards`: the boards of the asset (bake.mesh.boards), each face's board in the mesh's
    `face_group` and no vertex shared by two boards, so the repair and the unwrap keep them apart.
    Other grains, and an asset that is one carving, go on unchanged."""
    if options.placement_grain != "boards" or not len(loaded.faces):
        return loaded, ()
    face_part = np.zeros(len(loaded.faces), np.int64)
    for i, p in enumerate(loaded.parts):
        face_part[p.face_start:p.face_stop] = i
    found = tuple(boards_mod.split(loaded.vertices, loaded.faces, face_part))
    if len(found) <= 1:
        return loaded, found
    return boards_mod.grouped(loaded, found), found


def repair_mesh(loaded: mesh_mod.MeshData, options: BakeOptions) -> tuple[mesh_mod.MeshData, dict]:
    """Drop faces of no area, then (unless `--no-repair`) the pymeshlab repair, then creased normals where
    the file gave none (bake.mesh.normals, on the repaired winding); returns (mesh, counts)."""
    mesh = mesh_mod.check(loaded)
    report = {"skipped": True}
    if options.repair:
        dropped = len(loaded.faces) - len(mesh.faces)
        mesh, report = repair_mod.repair(mesh)
        report["zero_area_faces"] += dropped
        mesh = mesh_mod.check(mesh)
    return normals_mod.shade(mesh, repair_mod.part_of_vertex(mesh)), report


def unwrap_mesh(mesh: mesh_mod.MeshData, loaded: mesh_mod.MeshData, options: BakeOptions,
                suffix: str) -> tuple[unwrap_mod.Atlas, str, BakeOptions, mesh_mod.MeshData]:
    """The atlas: the asset's own UVs when usable (`--uv`), else charts packed into one square;
    returns (atlas, why: one line for the summary, the options with the resolution baked, the mesh the
    atlas is of). With `--texel-density` the resolution is chosen here (`_at_density`), and an asset
    over the cap gets several atlases, of a mesh whose faces longer than a page are cut."""
    if options.texel_density is None:
        return (*_unwrap_at(mesh, loaded, options), options, mesh)
    return _at_density(mesh, loaded, options, suffix)


def _unwrap_at(mesh, loaded, options: BakeOptions) -> tuple[unwrap_mod.Atlas, str]:
    without_uv, n_parts = tuple(loaded.parts_without_uv), max(1, len(loaded.parts))   # as loaded
    keep, uv_note, kept = uv_decision(mesh, options.uv, options.resolution, without_uv, n_parts)
    if keep:
        return unwrap_mod.keep_uvs(mesh, **kept), uv_note
    return unwrap_mod.unwrap(mesh, options.resolution, options.padding, timeout=options.unwrap_timeout,
                             charts=options.charts), uv_note


DENSITY_ROUNDS = 4   # packings tried for --texel-density: gutters take a larger share of smaller squares
PAGE_FILL = 0.5      # several atlases: the share of a page its charts are guessed to cover, for the memory check


def _cap(options: BakeOptions) -> tuple[int, str, str]:
    """(largest texture, what sets it, the fix) of a --texel-density bake."""
    if options.texture_format == "ktx2" and options.max_resolution ** 2 > ktx2_mod.MAX_PIXELS:   # the encoder's own
        return ktx2_mod.MAX_SIDE, "the KTX2 encoder's largest texture,", "png or webp textures go larger"
    return options.max_resolution, "--max-resolution", "raise --max-resolution"


def _square_fits(side: int) -> bool:
    """Whether a bake of a `side`-texel square stays within the resolution limit and the free memory."""
    avail = available_memory()
    return side <= MAX_RESOLUTION and not (avail and side * side * BYTES_PER_TEXEL > avail)


def _at_density(mesh, loaded, options: BakeOptions,
                suffix: str) -> tuple[unwrap_mod.Atlas, str, BakeOptions, mesh_mod.MeshData]:
    """`--texel-density`: the layout measured at a first resolution gives the square that holds the
    asset at that density (px sqrt(area / UV share)); the charts are packed again for that square
    (gutters in its pixels) and placed, unscaled in pixels, in the power of two at or above it: every
    asset gets the density asked for, the rest of its texture stays empty. An asset that needs more
    than the cap (`_cap`) gets several atlases of the cap's size (bake.atlas.pages); where it cannot
    (its own UVs kept, `--charts xatlas`, more pages than the texel budget holds) the density falls
    short, with a note."""
    unit_m = mesh_units_m(options.units, suffix)
    if unit_m is None:
        raise UsageError(f"--texel-density is pixels per metre, but a {suffix or 'mesh'} file has no units: "
                         "give --units (e.g. --units m or cm)")
    rho = float(options.texel_density)
    cap, limit, fix = _cap(options)
    atlas, note = _unwrap_at(mesh, loaded, replace(options, resolution=min(cap, 1024)))
    exact = density.exact_resolution(atlas, rho, unit_m)
    why = ""
    if exact > cap * 1.02 and atlas.method != "kept":
        guess = math.ceil((exact / cap) ** 2 * atlas.uv_area / PAGE_FILL)   # the texels it needs over a page's
        if options.charts != "fast":
            why = "; several atlases need --charts fast"
        elif not _square_fits(grid_mod.grid_for(guess) * cap):
            why = f"; about {guess} atlases would be needed, past the texel budget"
        else:
            paged, mesh, added = pages_mod.unwrap_pages(mesh, rho * unit_m, cap, options.padding,
                                                        timeout=options.unwrap_timeout)
            side = paged.grid * cap
            if _square_fits(side):
                cut = f"{added} faces added where faces were longer than a texture" if added else ""
                if paged.pages > 1:
                    notes = (f"--texel-density {rho:g} px/m needs more than one {cap} px texture: {paged.pages} "
                             f"atlases of {cap} px, one material each" + (f" ({cut})" if cut else ""),)
                else:   # what did not fit were charts longer than the texture: cut, they fit one
                    notes = (f"--texel-density {rho:g} px/m: charts longer than a {cap} px texture were cut"
                             + (f" ({cut})" if cut else ""),)
                return replace(paged, notes=tuple(paged.notes) + notes), note, replace(options, resolution=side), mesh
            why = f"; the {paged.pages} atlases it needs pass the texel budget"
    notes = ()
    if exact > cap:
        notes = (f"--texel-density {rho:g} px/m needs a {exact:.0f} px texture, over {limit} {cap}: "
                 f"baked at {cap} px, {rho * cap / exact:.0f} px/m ({fix}{why})",)
        exact = float(cap)
    size = density.texture_size(exact, cap)
    for _ in range(DENSITY_ROUNDS if atlas.method != "kept" else 0):
        packed_for = max(16, min(size, int(math.ceil(exact))))
        atlas, note = _unwrap_at(mesh, loaded, replace(options, resolution=packed_for))
        exact = density.exact_resolution(atlas, rho, unit_m)     # this packing's own share (gutters in its px)
        if exact <= packed_for * 1.02 or size >= cap:
            break
        size = density.texture_size(exact, cap)                  # the gutters took more: the next size up
    if atlas.method != "kept":
        if exact > size * 1.02 and not notes:
            notes = (f"--texel-density {rho:g} px/m needs a {exact:.0f} px texture, over {limit} {cap}: "
                     f"baked at {size} px, {rho * size / exact:.0f} px/m ({fix})",)
        atlas = density.shrunk(atlas, min(exact, float(packed_for)) / size)
    atlas = replace(atlas, notes=tuple(atlas.notes) + notes)
    return atlas, note, replace(options, resolution=size), mesh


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


def welded(atlas: unwrap_mod.Atlas, mesh: mesh_mod.MeshData) -> np.ndarray:
    """One id per atlas vertex, equal for the copies of one 3-D vertex that UV seams split: the repair's
    weld when the mesh has one, else bit-equal positions (--no-repair: the asset's own seams too)."""
    if mesh.topology is not None and len(mesh.topology) == len(mesh.vertices):
        return mesh.topology[atlas.source_vertex]
    return unique_rows(atlas.vertices)[1]


def bake_maps(plan: TexelPlan, atlas: unwrap_mod.Atlas, mesh: mesh_mod.MeshData, cut: Cut, log: Log,
              options: BakeOptions, progress) -> Maps:
    """Every texel's sub-samples through the wood (area-sampled by the prefilter), averaged in linear
    light and stored as 8-bit sRGB; with the PBR maps, their roughness, normal and anisotropy too."""
    spec = log.specimen
    sub = sub_grid(plan.geom, int(round(math.sqrt(options.samples))), options.filter)
    bound = footprint_bound(plan.geom, sub, log.amps, log.freqs) if options.filter == "box" else MAX_HALF_PX
    prefilter = prepare_prefilter(options.filter, spec.pixels, max_half=bound,   # table builds count as bake time
                                  gain=footprint_gain(log.amps, log.freqs))
    maps = pbr_mod.parse_maps(options.maps, options.finish)
    spec4 = specimen_mod.cached_prepared(spec.pixels)   # the kernels' specimen, L in its 4th channel
    # what both bakes look up: the specimen, its centre line, the mode and eq. 4's terms
    wood = (plan, options.samples, spec.pixels, spec.uc, log.mode_id, log.amps, log.freqs)
    how = dict(progress=progress, prefilter=prefilter, sub=sub, bspline=log.bspline, synth=log.synthesis, spec4=spec4)
    if maps == ("base",):
        rgb, mask, evaluated = bake_texture(*wood, **how)
        return Maps(rgb, mask, int(evaluated), prefilter.name)
    tangents = pbr_mod.vertex_tangents(atlas.vertices, atlas.faces, atlas.normals, atlas.uv)
    frames = pbr_mod.frame_table(cut.points, atlas.vertices, atlas.faces, atlas.normals, tangents,
                                 weld=welded(atlas, mesh))
    rgb, mask, evaluated, images = bake_pbr(*wood, frames=frames, finish=pbr_mod.FINISHES[options.finish], **how)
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


def encode(maps: Maps, atlas: unwrap_mod.Atlas, options: BakeOptions, output: Path) -> tuple[bytes | None, bytes | None]:
    """The colour texture's file bytes: (PNG, the JPEG or WebP of `--texture-format`); none for several
    atlases (the export encodes each page's)."""
    if atlas.grid > 1:
        return None, None
    return export_mod.colour_bytes(maps.colour, options.texture_format, export_mod.format_of(output))


def export(atlas: unwrap_mod.Atlas, mesh: mesh_mod.MeshData, maps: Maps, coded: tuple, options: BakeOptions,
           output: Path, progress=None) -> list[str]:
    """Write the asset (GLB, glTF or OBJ + MTL + textures) atomically; returns every file written.
    `progress(done, total, label)` follows the KTX2 encodes (the only long part)."""
    png, other = coded
    return export_mod.export_asset(atlas, maps.colour, output, parts=mesh.parts, gltf=mesh.gltf, name=mesh.name,
                                   up=options.up, png=png, pbr=maps.pbr, texture_format=options.texture_format,
                                   coded=other, normal_convention=options.normal_convention,
                                   ktx2={"quality": options.ktx2_quality, "compression": options.ktx2_compression,
                                         "level": options.ktx2_level, "progress": progress})
