"""The pipeline as data: the bake is the list of its stages, run in order by one wrapper that times
each (the summary's `timings`), tells a watcher (a progress display, the program's compile-ahead)
when each starts and ends, and names the stage a failure came from.

A stage reads named values (records) and gives named values; `MESH_STAGES` bakes a mesh held in
memory, `FILE_STAGES` adds reading the file and writing the outputs.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Protocol

from bake import __version__
from bake import summary as summary_mod
from bake.atlas import density
from bake.errors import UsageError, WoodbakeError
from bake.export import asset as export_mod
from bake.export import ktx2 as ktx2_mod
from bake.export.encode import SUFFIX
from bake.files import check_interrupt, finite_or_none, probe_writable
from bake.mesh import load as mesh_mod
from bake.options import BakeOptions
from bake.pipeline import grain, stages
from bake.pipeline.records import BakeResult
from bake.specimen.scale import mesh_units_m
from bake.texture.pbr import parse_maps


@dataclass(frozen=True)
class Stage:
    """One step of the bake: `run(*values[takes])` gives `values[gives]`; timed as `<name>_s`."""

    name: str
    run: Callable
    takes: tuple[str, ...]
    gives: tuple[str, ...]


MESH_STAGES: tuple[Stage, ...] = (
    Stage("specimen", stages.load_specimen, ("options",), ("specimen",)),
    Stage("boards", stages.find_boards, ("loaded", "options"), ("loaded", "boards")),
    Stage("repair", stages.repair_mesh, ("loaded", "options"), ("mesh", "repair")),
    Stage("unwrap", stages.unwrap_mesh, ("mesh", "loaded", "options", "suffix"), ("atlas", "uv_note", "options", "mesh")),
    Stage("place", grain.place, ("mesh", "atlas", "specimen", "boards", "options", "key", "suffix"), ("cut",)),
    Stage("enlarge", stages.enlarge, ("cut", "specimen", "options"), ("log",)),
    Stage("raster", stages.rasterise, ("atlas", "cut", "options"), ("plan",)),
    Stage("bake", stages.bake_maps, ("plan", "atlas", "mesh", "cut", "log", "options", "progress"), ("maps",)),
    Stage("pad", stages.pad_maps, ("maps",), ("maps",)),
)
FILE_STAGES: tuple[Stage, ...] = (
    Stage("load", stages.load_mesh, ("input", "options"), ("loaded", "load_notes")),
    *MESH_STAGES,
    Stage("encode", stages.encode, ("maps", "atlas", "options", "output"), ("coded",)),
    Stage("export", stages.export, ("atlas", "mesh", "maps", "coded", "options", "output", "progress"), ("outputs",)),
)
TIMINGS = tuple(f"{s.name}_s" for s in FILE_STAGES) + ("total_s",)   # the summary's `timings`, in order


class Watch(Protocol):
    """Told when each stage starts and ends, with the values so far (a progress display, a compile-ahead)."""

    def started(self, stage: str, values: dict) -> None: ...

    def finished(self, stage: str, values: dict) -> None: ...


def run_stages(pipeline: tuple[Stage, ...], values: dict, watch: Watch | None = None,
               until: str | None = None) -> dict:
    """Run `pipeline` over `values` (updated in place, and returned) and time each stage into
    `values["timings"]`; stop after the stage named `until`. An unexpected exception carries the
    stage's name (`woodbake_stage`), so its one-line report can say where it happened."""
    timings = values.setdefault("timings", {})
    for stage in pipeline:
        check_interrupt()   # an interrupt a library swallowed stops the run here
        if watch is not None:
            watch.started(stage.name, values)
        t0 = time.perf_counter()
        try:
            out = stage.run(*(values[k] for k in stage.takes))
        except WoodbakeError:
            raise
        except Exception as exc:
            if not hasattr(exc, "woodbake_stage"):
                exc.woodbake_stage = stage.name
            raise
        timings[f"{stage.name}_s"] = time.perf_counter() - t0
        values.update(zip(stage.gives, out if len(stage.gives) > 1 else (out,)))
        if watch is not None:
            watch.finished(stage.name, values)
        if stage.name == until:
            break
    return values


def bake_mesh(mesh: mesh_mod.MeshData, options: BakeOptions, source_suffix: str = ".obj", progress=None,
              placement_key: str | None = None, watch: Watch | None = None) -> BakeResult:
    """Bake the wood solid texture of `options` onto `mesh`: arrays in, arrays out (`MESH_STAGES`).

    `source_suffix` tells the mesh units (glTF is metres); `progress(done, total)` follows the bake
    stage's tiles; `placement_key` names the asset for `--random-placement` (default: `mesh.name`).
    """
    values = run_stages(MESH_STAGES, _inputs(mesh, options, source_suffix, progress, placement_key), watch)
    return _result(values)


def _inputs(mesh, options: BakeOptions, suffix: str, progress, key: str | None) -> dict:
    return {"loaded": mesh, "options": options.validate(), "suffix": suffix, "progress": progress, "key": key}


def _result(values: dict) -> BakeResult:
    """The BakeResult of a run of `MESH_STAGES`: the padded maps, the atlas and the summary."""
    maps, cut, log, options = values["maps"], values["cut"], values["log"], values["options"]
    mesh, spec = values["mesh"], values["specimen"]
    summary = {
        "texture": summary_mod.texture(maps.mask, options.resolution, values["atlas"].grid, values["atlas"].pages),
        "specimen": summary_mod.specimen(spec, log.specimen, cut.scale, cut.scale_source, cut.enlarge, options.mode),
        "placement": summary_mod.placement(cut.placement, cut.drawn, options.mode, log.perturb, cut.radius,
                                           cut.half_height),
        "repair": values["repair"],
        "parts": cut.parts or [p.name for p in mesh.parts],
        "grain": options.placement_grain,
        "boards": cut.boards,
        "atlas": summary_mod.atlas(values["atlas"], values["uv_note"]),
        "texel_density": {**density.stats(values["atlas"], options.resolution, mesh_units_m(options.units,
                                                                                           values["suffix"])),
                          "target": options.texel_density},
        "samples_per_texel": options.samples,
        "maps": list(maps.pbr["maps"]) if maps.pbr is not None else ["base"],
        "finish": options.finish,
        "filter": maps.filter,
        "samples_evaluated": maps.evaluated,
        "padding": options.padding,
        "notes": list(values.get("load_notes", ())) + list(cut.notes) + list(getattr(values["atlas"], "notes", ())),
        "timings": values["timings"],
    }
    return BakeResult(maps.colour, maps.mask, values["atlas"], finite_or_none(summary), mesh,
                      maps.pbr)   # strict JSON: undefined -> null


def default_output(input_path: str | os.PathLike) -> Path:
    """`<stem>_wood.glb` in the current directory."""
    return Path.cwd() / f"{Path(input_path).stem}_wood.glb"


def check_output(input_path: Path, output: Path, texture_format: str = "png",
                 maps=("base", "roughness", "normal")) -> None:
    """Refuse, before any work, an output that is the input, lies in a missing or unwritable folder, or whose
    side files would overwrite someone else's files."""
    targets = [output]
    if export_mod.format_of(output) == "obj":
        targets += [output.with_suffix(".mtl"), output.with_suffix(SUFFIX[texture_format])]
    for tgt in targets:
        if (tgt.exists() and input_path.exists() and os.path.samefile(tgt, input_path)) or \
                tgt.resolve() == input_path.resolve():
            raise UsageError(f"output {tgt} is the input mesh: choose another -o (woodbake never overwrites its input)")
    folder = output.parent
    if not folder.is_dir():
        raise UsageError(f"output folder {folder} does not exist: create it or choose another -o")
    export_mod.check_side_files(output, texture_format, maps)
    if not os.access(folder, os.W_OK):
        raise WoodbakeError(f"output folder {folder} is not writable: choose another -o")
    probe_writable(folder)


def check_asset(input_path: Path, output: Path, options: BakeOptions) -> None:
    """Refuse, before any work and on the machine that names the paths, an asset whose mesh is missing, of
    an unknown type or no regular file, or whose output is the input or cannot be written as asked. A
    batch runs it for every asset before handing any to an engine (a Dask worker sees only copies, so
    these paths are the client's to check)."""
    stages.check_mesh_path(input_path)
    if options.normal_convention != "gl" and export_mod.format_of(output) != "obj":
        raise UsageError(f"--normal-convention {options.normal_convention} is for OBJ output: glTF's normal maps are "
                         "always gl (green up); drop the option or write an .obj")
    if options.instances == "shared" and export_mod.format_of(output) == "obj":
        raise UsageError("--instances shared keeps one baked mesh that several glTF nodes place; OBJ has no "
                         "instances: write a .glb or .gltf, or use --instances unique")
    export_mod.check_texture_format(options.texture_format, export_mod.format_of(output))
    if options.texture_format == "ktx2":
        ktx2_mod.node_executable()   # the encoder's Node.js, found before any work
    check_output(input_path, output, options.texture_format, parse_maps(options.maps, options.finish))


def bake_file(input_path: str | os.PathLike, output: str | os.PathLike | None = None,
              options: BakeOptions | None = None, progress=None, watch: Watch | None = None) -> dict:
    """Bake one mesh file and export it (`FILE_STAGES`); returns the JSON summary (see README)."""
    options = (options or BakeOptions()).validate()
    input_path = Path(input_path)
    output = Path(output) if output is not None else default_output(input_path)
    check_asset(input_path, output, options)
    t0 = time.perf_counter()
    with mesh_mod.deterministic_names(input_path.name):
        values = {"input": input_path, "output": output, "options": options, "progress": progress,
                  "key": input_path.name, "suffix": input_path.suffix.lower()}
        run_stages(FILE_STAGES, values, watch)
    result = _result(values)
    summary = {"input": str(input_path), "outputs": values["outputs"], "version": __version__, **result.summary}
    timings = dict(values["timings"], total_s=time.perf_counter() - t0)
    summary["timings"] = {k: round(timings.get(k, 0.0), 4) for k in TIMINGS}
    summary["options"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}
    return finite_or_none(summary)
