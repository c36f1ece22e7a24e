"""What flows between the bake's stages: one small frozen record per thing, arrays inside.

The mesh (`bake.mesh.load.MeshData`), the specimen (`bake.specimen.library.Specimen`), the atlas
(`bake.atlas.unwrap.Atlas`) and the texel plan (`bake.texel.raster.TexelPlan`) are their stages' own
records; the ones below are the pipeline's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bake.atlas.unwrap import Atlas
from bake.mesh.load import MeshData
from bake.specimen.library import Specimen
from bake.wood.placement import Placement


@dataclass(frozen=True)
class Cut:
    """Where the piece was cut from the log (eq. 6) and the specimen's scale on it.

    `placement` is the whole asset's, at the lookup scale; `points` the texture-space point
    (specimen px) of every atlas vertex (each part's or board's own under `--grain part` or `boards`).
    """

    placement: Placement
    points: np.ndarray            # (N, 3) float64, one per atlas vertex
    scale: float                  # specimen px per mesh unit as looked up (after eq. 7 by B-spline: s / C)
    scale_source: str             # specimen-width | physical | auto-fit
    radius: float                 # the bounding cylinder about the trunk axis at s = 1 (mesh units)
    half_height: float
    enlarge: float                # eq. 7: C = max(d / w_s, h_b / h_s), 1 when the object fits
    drawn: dict | None = None     # the seeded part of `--random-placement`
    parts: list = field(default_factory=list)   # `--grain part`: each part's name, axis, centre, px_per_unit
    notes: tuple[str, ...] = ()
    boards: list = field(default_factory=list)  # `--grain boards`: the cut list, a dict per board


@dataclass(frozen=True)
class Log:
    """The wood the lookups read: the specimen as baked (after eq. 7), how it is enlarged at lookup
    time, and the ring terms of eq. 4 (or a disc's measured ring shape)."""

    specimen: Specimen            # as baked: `enlarge` and `enlarge_method` set
    synthesis: object | None      # eq. 7 by synthesis: the specimen's synthesis map; None otherwise
    bspline: bool                 # eq. 7 by B-spline: lookups read the specimen's cubic B-spline
    mode_id: int                  # bake.wood.model.MODE_*
    perturb: tuple                # eq. 4's (A_i, alpha_i) as given
    amps: np.ndarray              # float32 amplitudes (a disc: its ring-shape table)
    freqs: np.ndarray             # float32 frequencies (a disc: empty)


@dataclass(frozen=True)
class Maps:
    """The baked textures: 8-bit sRGB colour, the coverage mask (1 covered, 2 gutter) and the PBR maps."""

    colour: np.ndarray            # (R, R, 3) uint8 sRGB
    mask: np.ndarray              # (R, R) uint8
    evaluated: int                # wood samples evaluated
    filter: str                   # the area-sampling prefilter used
    pbr: dict | None = None       # bake.texture.pbr maps, tangents, map names and finish; None = colour only


@dataclass
class BakeResult:
    """What `bake_mesh` produced: the texture, the atlas it belongs to and the summary."""

    texture: np.ndarray
    mask: np.ndarray
    atlas: Atlas
    summary: dict = field(default_factory=dict)
    mesh: MeshData | None = None   # the (repaired) mesh the atlas was made from: parts, scene
    pbr: dict | None = None        # bake.texture.pbr maps (padded), tangents, maps and finish; None = colour only
