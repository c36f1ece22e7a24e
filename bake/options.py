"""Every choice of a bake in one place: `BakeOptions` (the product's defaults, each field's help,
validation) and the parsers of its text forms. The CLI and the config take defaults and help from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bake.atlas.unwrap import CHARTS, DEFAULT_TIMEOUT_S
from bake.errors import UsageError
from bake.files import available_memory as _available_memory   # one reader; tests patch this name
from bake.export.encode import TEXTURE_FORMATS
from bake.specimen.scale import UNITS_M
from bake.texture.pbr import parse_maps
from bake.wood.model import MODES, PAPER_PERTURB
from bake.wood.prefilter import DEFAULT_FILTER, FILTERS
from bake.wood.sawing import SAWINGS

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
    unwrap_timeout: float = DEFAULT_TIMEOUT_S
    charts: str = "fast"                 # fast (atlas/charts.py + xatlas packing) | xatlas (xatlas charts and packs)
    repair: bool = True                  # pymeshlab repair before unwrapping (--no-repair skips it)
    per_part: bool = False               # the same as grain="part" (the older name)
    grain: str | None = None             # boards | part | whole; None = boards, or whole with an explicit placement
    sawing: str = "mixed"                # each board's cut: mixed | flat | quarter | rift (bake.wood.sawing)
    tile: int = 128
    filter: str = DEFAULT_FILTER         # area sampling prefilter (bake.wood.prefilter.FILTERS); none = point samples
    random_placement: bool = False       # add a per-asset offset/tilt/spin drawn from seed + asset name
    max_offset: float = 0.25             # drawn offset bound: a fraction of the bounding radius
    max_tilt: float = 10.0               # drawn tilt bound, degrees
    seed: int = 0                        # seed of the drawn placement
    flatten: bool = False                # divide out low-frequency uneven lighting of the specimen photo
    specimen_kind: str | None = None     # radial | disc (end-grain photo); None = catalogue kind, else radial
    pith: tuple[float, float] | None = None  # disc pith, image px from the top-left; None = catalogue or detected
    enlarge: str = "bspline"             # eq. 7: bspline (rings grow) | synthesize (texture synthesis, ring scale kept)
    up: str = "y"                        # the input's up axis: z = turn to glTF's +Y up on glTF export (OBJ keeps it)
    maps: str = "auto"                   # maps baked (bake.texture.pbr): auto = base,roughness,normal (+anisotropy if glossy); base = colour only
    finish: str = "raw"                  # raw | oiled | varnished (bake.texture.pbr.FINISHES)
    texture_format: str = "png"          # png | jpeg | webp | ktx2: every texture file of the bake (bake.export.encode)
    ktx2_quality: int = 128              # ktx2: the colour's ETC1S quality, 1-255 (gltf-transform etc1s --quality)
    ktx2_compression: int = 1            # ktx2: ETC1S effort, 0-6 (gltf-transform etc1s --compression)
    ktx2_level: int = 0                  # ktx2: the maps' UASTC level, 0-4 (gltf-transform uastc --level)
    texel_density: float | None = None   # px per metre: each asset's resolution (and layout scale) chosen for it
    max_resolution: int = 4096           # the cap of --texel-density's resolution
    normal_convention: str = "gl"        # OBJ normal maps: gl (green up, glTF's) | dx (green down: DirectX, Unreal)
    allow_outside_refs: bool = False     # read files the mesh names outside its folder (bake.mesh.refs); never URLs or devices
    instances: str = "unique"            # glTF meshes placed by several nodes: unique (each its own wood) | shared (baked once)

    def validate(self) -> "BakeOptions":
        """Raise UsageError for an impossible option, before any work starts."""
        if not isinstance(self.resolution, int) or self.resolution < 16 or self.resolution > MAX_RESOLUTION:
            raise UsageError(f"--resolution {self.resolution} is out of range: use 16 to {MAX_RESOLUTION} texels")
        if self.texel_density is not None and not (isinstance(self.texel_density, (int, float))
                                                   and math.isfinite(self.texel_density) and self.texel_density > 0):
            raise UsageError(f"--texel-density {self.texel_density} must be a positive number of pixels per metre")
        if not isinstance(self.max_resolution, int) or not 16 <= self.max_resolution <= MAX_RESOLUTION:
            raise UsageError(f"--max-resolution {self.max_resolution} is out of range: use 16 to {MAX_RESOLUTION} texels")
        largest = self.max_resolution if self.texel_density is not None else self.resolution
        need = largest ** 2 * BYTES_PER_TEXEL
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
        if self.charts not in CHARTS:
            raise UsageError(f"--charts {self.charts!r} is unknown: use fast or xatlas")
        if not (self.unwrap_timeout > 0):
            raise UsageError(f"--unwrap-timeout {self.unwrap_timeout} must be a positive number of seconds: "
                             f"use e.g. --unwrap-timeout {DEFAULT_TIMEOUT_S:g}")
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
        if self.grain not in (None, *GRAINS):
            raise UsageError(f"--grain {self.grain!r} is unknown: use boards, part or whole")
        if self.per_part and self.grain not in (None, "part"):
            raise UsageError(f"--per-part is --grain part: drop it or the --grain {self.grain}")
        if self.sawing not in SAWINGS:
            raise UsageError(f"--sawing {self.sawing!r} is unknown: use {', '.join(SAWINGS)}")
        if self.grain == "boards" and self.axis != "auto":
            raise UsageError("--axis sets one trunk axis, but --grain boards gives every board its own (along its "
                             "length): drop --axis, or use --grain whole or part")
        parse_maps(self.maps, self.finish)
        if self.texture_format not in TEXTURE_FORMATS:
            raise UsageError(f"--texture-format {self.texture_format!r} is unknown: use png, jpeg, webp or ktx2")
        for label, value, lo, hi in (("--ktx2-quality", self.ktx2_quality, 1, 255),
                                     ("--ktx2-compression", self.ktx2_compression, 0, 6),
                                     ("--ktx2-level", self.ktx2_level, 0, 4)):
            if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
                raise UsageError(f"{label} {value} is out of range: use an integer from {lo} to {hi}")
        if self.texture_format == "ktx2" and self.texel_density is None:
            from bake.export.ktx2 import check_size  # lazy: the KTX2 encoder's limits, for ktx2 only
            check_size(self.resolution, self.resolution)
        if self.instances not in INSTANCES:
            raise UsageError(f"--instances {self.instances!r} is unknown: use unique or shared")
        if self.normal_convention not in NORMAL_CONVENTIONS:
            raise UsageError(f"--normal-convention {self.normal_convention!r} is unknown: use gl or dx")
        return self


    @property
    def placement_grain(self) -> str:
        """How the wood is placed: `grain` as given; else part for `per_part`, whole when the placement
        is given explicitly (--axis, --offset, --tilt, --spin), else boards."""
        if self.grain is not None:
            return self.grain
        if self.per_part:
            return "part"
        explicit = self.axis != "auto" or tuple(self.offset) != (0.0, 0.0) or self.tilt != 0 or self.spin != 0
        return "whole" if explicit else "boards"


def parse_pair(text: str, label: str) -> tuple[float, float]:
    """'DX,DY' -> (dx, dy)."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{label} {text!r} is malformed: give two numbers as DX,DY (e.g. 0.1,-0.05)") from None
    return a, b


def parse_perturb(text: str) -> tuple[tuple[float, float], ...]:
    """'A:alpha,A:alpha,...' or 'none' -> ((A, alpha), ...); 'paper' gives the paper's terms."""
    t = text.strip().lower()
    if t == "none":
        return ()
    if t == "paper":
        return PAPER_PERTURB
    terms = []
    for item in text.split(","):
        bits = item.split(":")
        try:
            if len(bits) != 2:
                raise ValueError
            terms.append((float(bits[0]), float(bits[1])))
        except ValueError:
            raise UsageError(f"--perturb {text!r} is malformed: give A:alpha pairs like 0.04:2.5,0.02:5 or none") from None
    return tuple(terms)


# The choices of the option fields that take a name from a fixed set (validated above; the CLI offers them).
AXES = ("auto", "x", "y", "z")
UV_MODES = ("auto", "keep", "unwrap")
UPS = ("y", "z")
INSTANCES = ("unique", "shared")   # a glTF mesh placed by several nodes: baked per placement, or once for all
NORMAL_CONVENTIONS = ("gl", "dx")   # tangent-space green along +bitangent (OpenGL, glTF) or -bitangent (DirectX)
ENLARGE = ("bspline", "synthesize")
KINDS = ("radial", "disc")
UNITS = ("auto", "none", *UNITS_M)
GRAINS = ("boards", "part", "whole")

# Each field's one-line help: `woodbake bake --help`, the README's options table and the config share it.
HELP = {
    "specimen": "Specimen name (woodbake specimens list) or image path.",
    "specimen_width": "The specimen's width in mesh units (sets the scale).",
    "centre_u": "The specimen's centre line, px from the left (default: catalogue, else detected).",
    "flatten": "Divide out low-frequency uneven lighting of the specimen photo.",
    "specimen_kind": "radial (a cut through the pith) or disc (an end-grain cross-section). Default: catalogue, else radial.",
    "pith": "Disc pith X,Y in image px from the top-left (default: catalogue, else detected).",
    "enlarge": "Eq. 7 when the object outgrows the specimen: B-spline resize (rings grow) or texture synthesis at lookup "
              "time (ring scale kept).",
    "units": "Mesh units, for specimens of known physical width: auto (glTF = m, others unknown), none, m, cm, mm, in, ft.",
    "resolution": "Texture size in texels (square).",
    "samples": "Samples per texel, a square number; 1 = texel centre.",
    "filter": "Area sampling prefilter of the specimen per sub-sample footprint: box, sat, aniso, trilinear, or none "
              "(point samples). See README, Area sampling.",
    "mode": f"Solid texture mode: {', '.join(MODES)}.",
    "perturb": "Ring perturbation terms A:alpha,... (mode perturbed) or none (any mode). Default: the paper's.",
    "axis": "Mesh axis that becomes the trunk axis: x, y, z or auto.",
    "offset": "DX,DY offset from the trunk axis, mesh units (eq. 6).",
    "tilt": "Tilt about x, degrees (eq. 6).",
    "spin": "Spin about the trunk axis, degrees (eq. 6).",
    "padding": "Gutter width in texels, evaluated exactly.",
    "uv": "auto (keep good UVs), keep, or unwrap.",
    "unwrap_timeout": "Seconds before xatlas is stopped.",
    "charts": "fast (normal-cone charts packed by xatlas: under a second on 100k faces) or xatlas (xatlas "
              "charts and packs: 10-100x slower, more UV area on small meshes).",
    "allow_outside_refs": "Read the files a mesh refers to (OBJ mtllib/map_*, glTF uri) even outside its folder "
                          "or by absolute path (never URLs or devices). Default: not read, with a note.",
    "repair": "Skip the mesh repair (duplicates, non-manifold, orientation) before unwrapping.",
    "up": "The input's up axis; z turns a Z-up mesh to glTF's +Y up in GLB/glTF output (OBJ keeps its frame).",
    "per_part": "The same as --grain part.",
    "grain": "How the wood is placed: boards (default: each board, leg and rail cut along its length from its own "
             "place in the log; carvings one piece), part (each node / object once), whole (one log through the "
             "asset). Default whole when --axis, --offset, --tilt or --spin is given.",
    "sawing": "How each board is cut from the log: mixed (a lumber yard's mix), flat (cathedral figure), quarter "
              "(straight stripes) or rift.",
    "random_placement": "Add a per-asset offset, tilt and spin drawn from --seed and the asset's file name.",
    "max_offset": "--random-placement offset bound, a fraction of the object's bounding radius.",
    "max_tilt": "--random-placement tilt bound, degrees.",
    "seed": "Seed of --random-placement.",
    "maps": "Maps to bake in the one pass: a comma list of base, roughness, normal, anisotropy; base = colour only; "
            "auto = base,roughness,normal (+anisotropy for a glossy finish). See README, PBR maps.",
    "finish": "Surface finish: raw wood, oiled (smoother, fibre glint) or varnished (+clearcoat).",
    "texel_density": "Pixels per metre on the surface: each asset's resolution chosen for it (a power of two, "
                     "at most --max-resolution); overrides -r. Needs known units (glTF, or --units).",
    "max_resolution": "The largest texture --texel-density may choose.",
    "instances": "A glTF mesh placed by several nodes: unique (each placement its own wood, default) or shared "
                 "(baked once, every node keeps pointing at it: glTF output only).",
    "normal_convention": "Normal map convention of OBJ output: gl (green up, default) or dx (green down: DirectX, "
                         "Unreal). glTF is always gl.",
    "texture_format": "Image type of every texture: png (lossless, default), jpeg (colour q92, maps q98 4:4:4), "
                      "webp (colour q90, maps lossless; glTF: EXT_texture_webp over PNG fallbacks) or ktx2 "
                      "(glTF only: Basis Universal GPU textures, KHR_texture_basisu over PNG fallbacks).",
    "ktx2_quality": "ktx2: the colour's ETC1S quality, 1-255 (higher: larger and closer).",
    "ktx2_compression": "ktx2: the colour's ETC1S encoding effort, 0-6 (higher: slower, a little smaller).",
    "ktx2_level": "ktx2: the maps' UASTC level, 0-4 (higher: slower, closer).",
}
FINISHES = ("raw", "oiled", "varnished")


def format_pair(pair) -> str:
    """(dx, dy) -> 'DX,DY', the text form `parse_pair` reads (CLI defaults, config output)."""
    return ",".join(f"{float(x):g}" for x in pair)
