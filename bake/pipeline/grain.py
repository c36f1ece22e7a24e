"""The place stage: where the asset sits in the log (eq. 6), the specimen's scale on it, and eq. 7's C.

Three grains (`--grain`): `whole` puts one log through the asset (its trunk axis on the longest
extent); `part` places each part (glTF node, OBJ object) on its own; `boards` cuts every board from
its own place in the log, along its length (`bake.wood.sawing`), and places the asset's carvings
together as `whole` does. An asset that is one carving bakes exactly as `whole`.
"""

from __future__ import annotations

import numpy as np

from bake.atlas.unwrap import Atlas
from bake.mesh.boards import Board
from bake.mesh.load import MeshData
from bake.options import BakeOptions
from bake.pipeline.records import Cut
from bake.specimen.library import Specimen
from bake.specimen.scale import choose_scale, enlargement, fit_scale, mesh_units_m, ring_reach
from bake.wood.placement import Placement, auto_axis, bounding_cylinder, draw_placement
from bake.wood.sawing import SAW_ANGLE, cut_board, needed_radius


def place(mesh: MeshData, atlas: Atlas, specimen: Specimen, boards: tuple[Board, ...], options: BakeOptions,
          key: str | None, suffix: str) -> Cut:
    """Eq. 6 and the scale for the asset's grain; the atlas vertices in texture space."""
    if options.placement_grain == "boards" and any(b.kind == "board" for b in boards):
        return _place_boards(mesh, atlas, specimen, boards, options, key or mesh.name, suffix)
    return _place_whole(mesh, atlas, specimen, options, key, suffix)


def _whole_base(vertices: np.ndarray, options: BakeOptions, key: str, drawn_from=None):
    """The whole-asset placement at s = 1 (centre of the box, trunk axis on the longest extent or
    --axis, the options' offset, tilt and spin, plus the drawn part of --random-placement)."""
    bounds = np.array([vertices.min(axis=0), vertices.max(axis=0)])
    axis = auto_axis(bounds) if options.axis == "auto" else options.axis
    centre = tuple(float(c) for c in (bounds[0] + bounds[1]) / 2.0)
    offset, tilt, spin, drawn = tuple(options.offset), options.tilt, options.spin, None
    if options.random_placement:
        drawn = draw_placement(options.seed, key, drawn_from if drawn_from is not None else vertices, centre, axis,
                               offset=options.offset, tilt=options.tilt, spin=options.spin,
                               max_offset=options.max_offset, max_tilt=options.max_tilt)
        offset, tilt, spin = tuple(drawn["offset"]), drawn["tilt"], drawn["spin"]
    return Placement(centre, axis, offset, tilt, spin), drawn


def _place_whole(mesh, atlas, specimen, options, key, suffix) -> Cut:
    """`--grain whole` (and `part`): one placement for the asset, or one per part."""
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
    notes = _notes(specimen, scale_source, radius, half_h)
    placement = base.scaled(s)
    points = placement.apply(atlas.vertices)
    parts = []
    if options.placement_grain == "part" and len(mesh.parts) > 1:
        points, parts = _per_part_points(mesh, atlas, points, specimen, options, scale_source, s,
                                         1.0 if at_lookup else c)
    return Cut(placement, points, s, scale_source, radius, half_h, c, drawn, parts, tuple(notes))


def _notes(specimen: Specimen, scale_source: str, radius: float, half_h: float) -> list[str]:
    notes = [specimen.kind_note] if specimen.kind_note else []
    if scale_source == "auto-fit" and specimen.usable_radius < specimen.width / 2 - 0.5 and \
            specimen.usable_radius / max(radius, 1e-300) <= specimen.height / 2 / max(half_h, 1e-300):
        notes.append(f"the centre line at u={specimen.uc:g} px leaves a usable radius of {specimen.usable_radius:g} px "
                     "(the shorter side), which limits the fit")
    return notes


def _per_part_points(mesh, atlas, points, spec, options, scale_source, s_global, c_global):
    """--grain part: each part's atlas vertices placed by the part's own centre, axis and scale."""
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


# ------------------------------------------------------------------------------------------ boards

LOG_PER_BOARD = 2.0   # the auto-fit's log is at least this many times as long as its longest board


def _fit_sawings(sawing: str) -> tuple[str, ...]:
    """The sawings a board may get: the option's, or for mixed any (the draw falls back to one that fits)."""
    return ("flat", "quarter", "rift") if sawing == "mixed" else (sawing,)


def _place_boards(mesh, atlas, specimen, boards, options, key, suffix) -> Cut:
    """`--grain boards`: every board cut from the log along its length; the carvings placed together
    at the pith as `whole` places an asset. One scale for all (the ring scale is the wood's): the
    auto-fit is the largest at which every board fits the log with a sawing it may get, and eq. 7's
    C is whatever the boards, not the asset's bounding cylinder, need beyond the specimen."""
    group = _vertex_groups(mesh, atlas, len(boards))
    reach = ring_reach(options.mode, options.perturb, specimen)
    carving = [i for i, b in enumerate(boards) if b.kind == "carving"]
    carve_base, drawn, carve_r, carve_h = None, None, 0.0, 0.0
    if carving:
        pv = atlas.vertices[group == carving[0]]   # one carving piece (bake.mesh.boards gathers them)
        carve_base, drawn = _whole_base(pv, options, key)
        carve_r, carve_h = bounding_cylinder(carve_base.apply(pv))
    # per piece: the log radius (before the lookups' reach) and half-length it needs, mesh units
    radius_of = {}   # boards of one size (planks of a crate) need one log radius: found once
    for b in boards:
        key_size = tuple(np.round(b.size, 12))
        if b.kind == "board" and key_size not in radius_of:
            radius_of[key_size] = min(needed_radius(b.size, SAW_ANGLE[s]) for s in _fit_sawings(options.sawing))
    need_r = [radius_of[tuple(np.round(b.size, 12))] if b.kind == "board" else carve_r for b in boards]
    need_h = [LOG_PER_BOARD * float(b.size[0]) / 2.0 if b.kind == "board" else carve_h for b in boards]
    radius, half_h = max(need_r), max(need_h)
    unit_m = mesh_units_m(options.units, suffix)
    if options.specimen_width is not None:
        s, scale_source = specimen.width / options.specimen_width, "specimen-width"
    elif specimen.width_m and unit_m:
        s, scale_source = specimen.width / (specimen.width_m / unit_m), "physical"
    else:
        s, scale_source = fit_scale(specimen, radius, half_h, reach) or 1.0, "auto-fit"
    c = enlargement(specimen, s, radius * reach, half_h)
    s_look = s / c if c > 1.0 and options.enlarge != "synthesize" else s
    log_r = c * specimen.usable_radius / s / reach          # the log as the lookups read it, mesh units
    log_h = c * specimen.height / s / 2.0
    points = np.zeros_like(atlas.vertices)
    cut_list = []
    order = np.argsort(group, kind="stable")
    bounds = np.searchsorted(group[order], np.arange(len(boards) + 1))
    for i, b in enumerate(boards):
        sel = order[bounds[i]:bounds[i + 1]]      # the board's atlas vertices
        if b.kind == "carving":
            points[sel] = carve_base.scaled(s_look).apply(atlas.vertices[sel])
            cut_list.append(_entry(mesh, b, i, "carving", carve_base.axis))
            continue
        cut = cut_board(b.size, options.sawing, log_r, log_h, options.seed, key, i)
        a, t = cut.affine(b.centre, b.axes)
        points[sel] = s_look * (atlas.vertices[sel] @ a.T + t)
        cut_list.append(_entry(mesh, b, i, cut, b.axes[0]))
    whole = Placement(tuple(float(x) for x in (mesh.bounds[0] + mesh.bounds[1]) / 2.0), "z").scaled(s_look)
    notes = _notes(specimen, scale_source, radius, half_h)
    return Cut(whole, points, s_look, scale_source, radius, half_h, c, drawn, [], tuple(notes), cut_list)


def _vertex_groups(mesh: MeshData, atlas: Atlas, n: int) -> np.ndarray:
    """The board of every atlas vertex (the atlas keeps the mesh's face order; no vertex is two boards')."""
    face_group = getattr(mesh, "face_group", None)
    if face_group is None:
        face_group = np.zeros(len(atlas.faces), np.int64)
    group = np.full(len(atlas.vertices), -1, np.int64)
    group[atlas.faces.reshape(-1)] = np.repeat(np.asarray(face_group, np.int64), 3)
    return group


def _entry(mesh: MeshData, b: Board, i: int, cut, axis) -> dict:
    """One line of the cut list (the summary's `boards`)."""
    part = mesh.parts[b.part].name if 0 <= b.part < len(mesh.parts) else mesh.name
    out = {"board": i, "part": part, "kind": b.kind, "faces": int(len(b.faces)),
           "size": [float(x) for x in b.size], "centre": [float(x) for x in b.centre],
           "axes": [[float(x) for x in row] for row in b.axes], "joined": bool(b.joined)}
    if isinstance(cut, str):
        return {**out, "axis": axis, "sawing": None}
    return {**out, "axis": [float(x) for x in axis], "sawing": cut.sawing, "offset": cut.offset, "spin": cut.spin,
            "rise": cut.rise, "tilt": cut.tilt}
