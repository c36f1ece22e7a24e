"""The `woodbake` command line: a thin click layer over `bake.pipeline` and friends.

`woodbake MESH ...` bakes (the default command); other verbs are subcommands. Every failure
the user can fix is one line on stderr and a non-zero exit (2 for usage errors).
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import math
import os
import sys
import warnings
from pathlib import Path

import click
import numpy as np

from bake import __version__
from bake.app.batch import bake_batch, expand_inputs
from bake.app.config import explicit_from_click, load_settings, to_toml
from bake.app.previews import asset_files, check_png, preview_targets, write_previews
from bake.errors import UsageError, WoodbakeError
from bake.export.asset import FORMATS, OUTPUT_FORMATS
from bake.colour import linear_to_srgb8
from bake.export.png import encode_png
from bake.files import dumps_json, finite_or_none, write_bytes_atomic
from bake.options import (ENLARGE, FINISHES, HELP, KINDS, TEXTURE_FORMATS, UPS, BakeOptions, format_pair, parse_pair,
                          parse_perturb)
from bake.specimen import library as sp
from bake.texture.bake import kernels_cached
from bake.wood.model import PAPER_PERTURB


def _fail(message: str, code: int) -> None:
    click.echo(f"woodbake: error: {message}", err=True)
    sys.exit(code)


_D = BakeOptions()   # the product's defaults: the CLI never retypes them


def _field(name: str, *decls, **kw):
    """A click option for the BakeOptions field `name`: its default and help come from bake.options."""
    kw.setdefault("default", getattr(_D, name))
    kw.setdefault("help", HELP[name])
    if kw["default"] is not None and not isinstance(kw["default"], bool):
        kw.setdefault("show_default", True)
    return click.option(*decls, **kw)


class DefaultGroup(click.Group):
    """A group whose default verb is `bake`: `woodbake mesh.obj` == `woodbake bake mesh.obj`."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h", "--version"):
            args = ["bake", *args]
        elif not args:
            args = ["bake", "--help"]
        return super().parse_args(ctx, args)


@click.group(cls=DefaultGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="woodbake")
def cli():
    """Bake specimen-based wood solid textures into UV textures (GLB / glTF / OBJ).

    woodbake MESH [MESH ...] bakes; see `woodbake bake --help`.
    """


COMPILE_NOTICE = "woodbake: compiling the bake kernels for this machine (first run only, about half a minute)"


def _progress_factory(quiet: bool):
    """A progress callback drawing a bar on a terminal, or None with --quiet or without a terminal."""
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    state = {}

    def progress(done, total):
        if done == 0:              # the bake is about to start (bake.texture.bake.bake_texture)
            return
        bar = state.get("bar")
        if bar is None:
            bar = click.progressbar(length=total, label="baking", file=sys.stderr)
            bar.__enter__()
            state["bar"] = bar
        bar.update(done - bar.pos)

    def close():
        if "bar" in state:
            state.pop("bar").__exit__(None, None, None)

    return progress, close


@cli.command("bake")
@click.argument("meshes", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path),
              help="Output file (.glb, .gltf or .obj) or, for several meshes, a folder. Default: <stem>_wood.glb here.")
@_field("specimen", "-s", "--specimen")
@_field("specimen_width", "--specimen-width", type=float)
@_field("centre_u", "--centre-u", type=float)
@_field("flatten", "--flatten", is_flag=True)
@_field("specimen_kind", "--specimen-kind", type=click.Choice(KINDS))
@_field("pith", "--pith")
@_field("enlarge", "--enlarge", type=click.Choice(ENLARGE))
@_field("units", "--units")
@_field("resolution", "-r", "--resolution", type=int)
@_field("samples", "--samples", type=int)
@_field("filter", "--filter", "filt")
@_field("maps", "--maps")
@_field("finish", "--finish", type=click.Choice(FINISHES))
@_field("texture_format", "--texture-format", type=click.Choice(TEXTURE_FORMATS))
@_field("mode", "--mode")
@_field("perturb", "--perturb", default=None)
@_field("axis", "--axis")
@_field("offset", "--offset", default=format_pair(_D.offset))
@_field("tilt", "--tilt", type=float)
@_field("spin", "--spin", type=float)
@_field("padding", "--padding", type=int)
@_field("uv", "--uv", "uv_mode")
@_field("unwrap_timeout", "--unwrap-timeout", type=float)
@_field("charts", "--charts", "charts")
@_field("repair", "--no-repair", is_flag=True, default=False)
@_field("up", "--up", type=click.Choice(UPS))
@_field("per_part", "--per-part", is_flag=True)
@_field("random_placement", "--random-placement/--no-random-placement")
@_field("max_offset", "--max-offset", type=float)
@_field("max_tilt", "--max-tilt", type=float)
@_field("seed", "--seed", type=int)
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Assets baked in parallel (worker processes). Default: the CPU count.")
@click.option("--engine", type=click.Choice(["local", "dask"]), default=None,
              help="Where a batch runs: local (this machine, --jobs processes; default) or dask (a Dask cluster: "
                   "--scheduler, else a LocalCluster of --jobs workers). Needs pip install 'woodbake[dask]'.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run the batch on the Dask scheduler at ADDRESS (tcp://HOST:8786); implies --engine dask.")
@click.option("--shared-fs", is_flag=True,
              help="Dask workers see the client's files: they read the inputs and write the outputs directly.")
@click.option("--dashboard", is_flag=True, help="Serve the LocalCluster's Dask dashboard on :8787 (--engine dask).")
@click.option("--format", "fmt", type=click.Choice(OUTPUT_FORMATS), default=None,
              help="Output type for generated names (<stem>_wood.<format>). Default: glb.")
@click.option("--skip-existing/--no-skip-existing", default=False,
              help="Skip assets whose outputs are newer than their inputs and were baked with the same options.")
@click.option("--report", type=click.Path(path_type=Path), default=None, help="Write the run report (JSON) to this file.")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML settings file (default: [tool.woodbake] of the nearest pyproject.toml). Flags win.")
@click.option("--preset", default=None, help="Apply the config's [presets.NAME] table.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the JSON summary (one mesh) or the run report (several, or a folder/pattern) on stdout.")
@click.option("-q", "--quiet", is_flag=True, help="No progress and no messages.")
@click.option("--preview", "preview_png", type=click.Path(path_type=Path), default=None,
              help="Also render each baked asset (Phong-lit 3/4 view) to this PNG; a folder for several meshes.")
def bake_cmd(meshes, output, specimen, specimen_width, centre_u, units, resolution, samples, mode, perturb,
             axis, offset, tilt, spin, padding, uv_mode, unwrap_timeout, charts, as_json, quiet, **prep):
    """Bake wood onto MESH files (OBJ, PLY, STL, OFF, GLB, glTF)."""
    batch = {k: prep.pop(k) for k in BATCH_PARAMS}
    batch["preview"] = prep.pop("preview_png", None)
    options = BakeOptions(
        specimen=specimen, specimen_width=specimen_width, centre_u=centre_u, units=units,
        resolution=resolution, samples=samples, mode=mode, filter=prep.pop("filt"),
        perturb=parse_perturb(perturb) if perturb is not None else PAPER_PERTURB,
        axis=axis, offset=parse_pair(offset, "--offset"), tilt=tilt, spin=spin, padding=padding,
        uv=uv_mode, unwrap_timeout=unwrap_timeout, charts=charts,
        repair=not prep.pop("no_repair", False), per_part=prep.pop("per_part", _D.per_part), up=prep.pop("up", _D.up),
        maps=prep.pop("maps", _D.maps), finish=prep.pop("finish", _D.finish),
        texture_format=prep.pop("texture_format", _D.texture_format), **_specimen_prep(prep)).validate()
    _run_bake(meshes, output, options, as_json, quiet, batch)


# ----------------------------------------------------------------------------- batches and presets

BATCH_PARAMS = ("random_placement", "max_offset", "max_tilt", "seed", "jobs", "fmt", "skip_existing", "report",
                "config_file", "preset", "engine", "scheduler", "shared_fs", "dashboard")


def _kind_note(rec) -> str | None:
    """The note of a specimen recognised as an end-grain disc (bake.specimen.library.load), if any."""
    notes = (rec.get("summary") or {}).get("notes") or []
    return next((n for n in notes if "looks like an end-grain disc" in n), None)


def _check_perturb_used(options, source: str) -> None:
    """Refuse a ring perturbation that would be ignored: given terms (not the default, not none)
    with --mode revolve or blend, which have none (eq. 2, eq. 3)."""
    if options.mode == "perturbed" or not options.perturb or source == "default":
        return
    terms = ",".join(f"{a:g}:{f:g}" for a, f in options.perturb)
    where = f"--perturb {terms}" if source == "command line" else f"perturb = {terms!r} ({source})"
    raise UsageError(f"{where} would be ignored: mode {options.mode} has no ring perturbation "
                     "(use --mode perturbed, or --perturb none)")


def _run_bake(meshes, output, options, as_json, quiet, batch) -> None:
    """Apply the config, bake every asset with `bake.app.batch.bake_batch`, print, and set the exit status."""


    ctx = click.get_current_context()
    options = dataclasses.replace(options, **{k: batch[k] for k in ("random_placement", "max_offset", "max_tilt",
                                                                   "seed")})
    settings = load_settings(options, explicit_from_click(ctx), batch["config_file"], batch["preset"],
                             batch={"jobs": batch["jobs"], "format": batch["fmt"],
                                    "skip_existing": batch["skip_existing"]})
    options = settings.options.validate()
    _check_perturb_used(options, settings.sources.get("perturb", "default"))
    if batch["scheduler"] is not None and batch["engine"] == "local":
        raise UsageError("--scheduler runs the batch on Dask: drop --engine local (or the --scheduler)")
    engine = "dask" if batch["scheduler"] is not None else (batch["engine"] or "local")
    if (batch["shared_fs"] or batch["dashboard"]) and engine != "dask":
        raise UsageError(f"--{'shared-fs' if batch['shared_fs'] else 'dashboard'} only applies to --engine dask "
                         "(or --scheduler)")
    files, is_batch = expand_inputs(meshes)
    previews = preview_targets(files, output, settings.format, batch["preview"], is_batch)
    total = len(files)
    show = not quiet and not as_json
    tty = sys.stderr.isatty() and not quiet
    texel, close_texel = _progress_factory(quiet) if not is_batch else (None, None)
    state = {"bar": None}
    if not quiet and not kernels_cached():   # before anything runs: the compiling starts with the unwrap
        click.echo(COMPILE_NOTICE, err=True)
    if is_batch and tty:
        state["bar"] = click.progressbar(length=total, label=f"baking {total} assets", file=sys.stderr)
        state["bar"].__enter__()

    def say(line: str) -> None:
        if state["bar"] is not None:
            sys.stderr.write("\r\033[K")
        click.echo(line, err=True)

    def on_asset(rec, done, n):
        where = f"[{done}/{n}] " if is_batch else ""
        if close_texel is not None:
            close_texel()  # end the single asset's texel bar before its line
        if rec["status"] == "failed":
            if is_batch:
                say(f"woodbake: error: {rec['input']}: {rec['error']}")
        elif show and rec["status"] == "skipped":
            say(f"{where}skipped {rec['input']}: {rec['outputs'][0]} is up to date")
        elif show:
            tex = rec["summary"]["texture"]
            say(f"{where}wrote {', '.join(rec['outputs'])} ({tex['width']}x{tex['height']}, "
                f"{rec['summary']['samples_per_texel']} samples/texel, {rec['seconds']:.2f} s)")
        kind_note = _kind_note(rec)
        if kind_note and not quiet:
            say(f"woodbake: note: {rec['input']}: {kind_note}" if is_batch else f"woodbake: note: {kind_note}")
        if state["bar"] is not None:
            state["bar"].update(1)

    try:
        report = bake_batch(files, output, options, jobs=settings.jobs, fmt=settings.format,
                            skip_existing=settings.skip_existing, report=batch["report"], on_asset=on_asset,
                            texel_progress=texel if engine == "local" else None, engine=engine,
                            scheduler=batch["scheduler"], shared_fs=batch["shared_fs"], dashboard=batch["dashboard"])
    finally:
        if close_texel is not None:
            close_texel()
        if state["bar"] is not None:
            state["bar"].__exit__(None, None, None)
    write_previews(report["assets"], previews, say if show else None)
    totals = report["totals"]
    if not is_batch:
        rec = report["assets"][0]
        if rec["status"] == "failed":
            err = WoodbakeError(rec["error"])
            err.exit_code = rec["exit_code"] or 1
            raise err
        if as_json:
            click.echo(dumps_json(rec["summary"]))
        return
    if as_json:
        click.echo(dumps_json(report))
    if not quiet:
        click.echo(f"{totals['baked']} baked, {totals['skipped']} skipped, {totals['failed']} failed of "
                   f"{totals['assets']} assets in {totals['wall_s']:.1f} s "
                   + (f"(--jobs {report['jobs']})" if report.get("engine", "local") == "local"
                      else f"(dask, {report.get('workers')} worker{'' if report.get('workers') == 1 else 's'} at "
                         f"{report.get('scheduler')})"), err=True)
    if totals["failed"]:
        sys.exit(1)   # each failure already has its line; click's Exit would be swallowed by standalone_mode=False


@cli.group("config")
def config_group():
    """Presets: settings from TOML (--config FILE or [tool.woodbake] in pyproject.toml)."""


@config_group.command("show")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML settings file (default: [tool.woodbake] of the nearest pyproject.toml).")
@click.option("--preset", default=None, help="Apply the config's [presets.NAME] table.")
@click.option("--json", "as_json", is_flag=True, help="Print {settings, sources, files} as JSON.")
def config_show(config_file, preset, as_json):
    """Print the effective settings and where each comes from (a pasteable [tool.woodbake] table)."""

    settings = load_settings(config=config_file, preset=preset)
    settings.options.validate()
    if as_json:
        click.echo(dumps_json(finite_or_none({"settings": settings.values(), "sources": settings.sources,
                                              "files": settings.files})))
        return
    click.echo(f"# config: {', '.join(settings.files) or 'none (defaults only)'}")
    click.echo(to_toml(settings), nl=False)

# ----------------------------------------------------------------------------- previews



@cli.command("preview")
@click.argument("asset", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="PNG to write (or a folder). Default: <stem>_preview.png here.")
@click.option("--size", type=int, default=800, show_default=True, help="Image size in px (square; per view with --turntable).")
@click.option("--turntable", type=int, default=0, show_default=True,
              help="N > 0: a contact sheet of N views at evenly spaced azimuths.")
@click.option("-q", "--quiet", is_flag=True, help="No messages.")
def preview_cmd(asset, output, size, turntable, quiet):
    """Render a Phong-lit 3/4 view of a baked GLB / glTF / OBJ to a PNG (headless, CPU)."""
    if asset.suffix.lower() not in FORMATS:
        raise UsageError(f"cannot preview {asset}: give a .glb, .gltf or .obj file")
    if not 16 <= size <= 8192:
        raise UsageError(f"--size {size} is out of range: use 16 to 8192 px")
    if not 0 <= turntable <= 64:
        raise UsageError(f"--turntable {turntable} is out of range: use 0 to 64 views")
    columns = next(c for c in range(1, 9) if c * c >= max(turntable, 1))   # the sheet's grid (bake.preview.render)
    if size * columns > 16384:
        raise UsageError(f"--size {size} with --turntable {turntable} makes a sheet over 16384 px wide: "
                         "use a smaller --size")
    if output is None:
        output = Path.cwd() / f"{asset.stem}_preview.png"
    elif output.is_dir():
        output = output / f"{asset.stem}_preview.png"
    check_png(output, asset_files(asset), "-o")
    from bake.preview.render import preview_file  # lazy: the renderer (and trimesh) only for this verb
    preview_file(asset, output, size=size, turntable=turntable)
    if not quiet:
        views = f", {turntable} views" if turntable else ""
        click.echo(f"wrote {output} ({size}x{size} px{views})", err=True)


def _specimen_prep(prep: dict) -> dict:
    """BakeOptions fields of the specimen-preparation options (--flatten, --specimen-kind, --pith, --enlarge)."""
    pith = prep.get("pith")
    return {"flatten": bool(prep.get("flatten")), "specimen_kind": prep.get("specimen_kind"),
            "pith": parse_pair(pith, "--pith") if pith is not None else None,
            "enlarge": prep.get("enlarge") or _D.enlarge}


# ----------------------------------------------------------------------------- specimen library

@cli.group("specimens")
def specimens_group():
    """The specimen library: bundled specimens plus the user's own ($WOODBAKE_SPECIMENS)."""


@specimens_group.command("list")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list.")
def specimens_list(as_json):
    """List bundled and user specimens."""
    rows = [sp.entry_summary(e) for e in sp.catalog()]
    if as_json:
        click.echo(dumps_json(rows))
        return
    for r in rows:
        size = f"{r['width_px']}x{r['height_px']}" if r["width_px"] else "missing"
        cu = "-" if r["centre_u"] is None else f"{r['centre_u']:g}"
        wm = "-" if r["width_m"] is None else f"{r['width_m']:g} m"
        click.echo(f"{r['name']:<20} {r['kind']:<6} {size:>10}  centre_u {cu:>7}  width {wm:>7}  {r['source']}")


@specimens_group.command("show")
@click.argument("name")
def specimens_show(name):
    """Show one specimen's catalogue entry (JSON)."""
    for e in sp.catalog():
        if e["name"] == name:
            click.echo(dumps_json(sp.entry_summary(e)))
            return
    names = ", ".join(e["name"] for e in sp.catalog()) or "none"
    raise UsageError(f"unknown specimen {name!r}: use one of {names}")


@specimens_group.command("add")
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--name", required=True, help="Name to use with -s.")
@click.option("--width-m", type=float, default=None, help="Physical width of the image in metres.")
@click.option("--centre-u", type=float, default=None, help="Centre line, px from the left (radial; default: detected).")
@click.option("--kind", type=click.Choice(["radial", "disc"]), default="radial", show_default=True)
@click.option("--pith", default=None, help="Disc pith X,Y, image px from the top-left (default: detected).")
@click.option("--label", default=None)
@click.option("--description", default=None)
def specimens_add(path, name, width_m, centre_u, kind, pith, label, description):
    """Copy an image into the user library and add its catalogue entry."""
    if pith is not None and kind != "disc":
        raise UsageError("--pith applies to --kind disc only")
    e = sp.add_specimen(path, name, width_m=width_m, centre_u=centre_u, kind=kind,
                        pith=parse_pair(pith, "--pith") if pith else None, label=label, description=description)
    extra = (f"centre_u {e['centre_u']:g}{' (detected)' if e.get('centre_detected') else ''}" if kind == "radial"
             else f"pith {e['pith'][0]:g},{e['pith'][1]:g}{' (detected)' if e.get('pith_detected') else ''}")
    click.echo(f"added {name} ({kind}, {extra}) -> {e['path']}", err=True)


@specimens_group.command("synth")
@click.option("--style", required=True, help="One of the synthesiser's styles (bake.specimen.procedural.STYLES).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path), help="PNG to write.")
@click.option("--width", type=int, default=1024, show_default=True)
@click.option("--height", type=int, default=2048, show_default=True)
@click.option("--centre-u", type=float, default=None, help="Centre line, px (default: width / 2).")
def specimens_synth(style, seed, output, width, height, centre_u):
    """Synthesise a radial specimen; the same seed gives the same image."""
    from bake.specimen import procedural as synth  # lazy: the synthesiser (scipy.ndimage) only for this verb
    if style not in synth.STYLES:
        raise UsageError(f"unknown --style {style!r}: use one of {', '.join(synth.STYLES)}")
    if not (16 <= width <= 16384 and 16 <= height <= 16384):
        raise UsageError("--width and --height must be 16 to 16384 px")
    synth.write_png(output, synth.synthesize(style, seed, width, height, centre_u))
    click.echo(f"wrote {output} ({style}, seed {seed}, {width}x{height})", err=True)


@specimens_group.command("prepare")
@click.argument("specimen")
@click.option("--enlarge", "factor", type=float, required=True, help="C: how many times the specimen's size.")
@click.option("--method", type=click.Choice(["bspline", "synthesize"]), default="synthesize", show_default=True,
              help="Eq. 7 by B-spline interpolation (rings grow) or by synthesis (ring scale kept).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the synthesis (same seed, same bytes).")
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path), help="PNG to write.")
def specimens_prepare(specimen, factor, method, seed, output):
    """Write SPECIMEN enlarged C times as a bake sees it (eq. 7), to look at."""
    if not (math.isfinite(factor) and 1.0 <= factor <= 1000.0):
        raise UsageError(f"--enlarge {factor:g} must be a number from 1 to 1000 (C times the specimen's size)")
    if Path(output).suffix.lower() != ".png":
        raise UsageError(f"-o {output}: prepare writes PNG, use a .png name")
    if not Path(output).parent.is_dir():
        raise WoodbakeError(f"output folder {Path(output).parent} does not exist: create it or choose another -o")
    spec = sp.load(specimen)
    nw, nh = int(round(spec.width * factor)), int(round(spec.height * factor))
    if nw * nh > sp.MAX_SPECIMEN_PIXELS:
        raise WoodbakeError(f"the specimen enlarged {factor:g}x is {nw}x{nh} px, more than memory allows "
                            f"({sp.MAX_SPECIMEN_PIXELS} px): use a smaller --enlarge")
    big = sp.enlarge_bspline(spec, factor) if method == "bspline" else sp.enlarge_synthesize(spec, factor, seed)
    write_bytes_atomic(output, encode_png(np.ascontiguousarray(linear_to_srgb8(np.clip(big.pixels[::-1], 0.0, 1.0)))))
    click.echo(f"wrote {output} ({spec.name or spec.path} x{factor:g} by {method}, {big.width}x{big.height} px, "
               f"centre line u = {big.uc:g} px)", err=True)


@cli.command("bench")
@click.option("--full", is_flag=True, help="The whole grid: 1k/20k/100k faces x 1024/2048/4096 x 1/16/64 samples.")
@click.option("--repeats", type=int, default=3, show_default=True, help="Runs per configuration (medians are shown).")
@click.option("--big", is_flag=True, help="Also bake 8192² at 16 samples (peak RSS check).")
@click.option("--unwrap", "unwrap_only", is_flag=True,
              help="Only the unwrap table: --charts fast vs xatlas per mesh (generated and ../shared meshes).")
@click.option("--xatlas-options", "xatlas_options", is_flag=True, help="Only the xatlas chart/pack option trade-off table.")
@click.option("--json", "as_json", type=click.Path(path_type=Path), default=None, help="Also write all figures as JSON here.")
def bench_cmd(full, repeats, big, unwrap_only, xatlas_options, as_json):
    """Benchmark: kernel samples/s vs plain numpy, stage times, peak RSS, cold vs warm compile cache."""
    from bake.app import bench  # lazy: the benchmark (trimesh, its mesh generators) only for this verb

    if unwrap_only:
        result = bench.unwrap_charts(repeats=repeats, echo=click.echo)
    elif xatlas_options:
        click.echo("| mesh | xatlas options | seconds | utilisation | charts |\n|---|---|---|---|---|")
        result = bench.unwrap_tradeoffs(repeats=repeats, echo=click.echo)
    else:
        result = bench.run(full=full, repeats=repeats, big=big, echo=click.echo)
    if as_json:
        as_json.write_text(dumps_json(finite_or_none(result), indent=1, default=str))


def main(argv=None) -> None:
    """Console entry: run the CLI and turn every expected failure into one line and an exit code.

    As the program itself (`argv` None: the woodbake script, python -m bake) the process ends with
    os._exit once stdout and stderr are flushed and the exit handlers have run: every file is written
    (atomically) by then, and the interpreter's shutdown (module teardown, collecting numba's and
    llvmlite's object graphs, OpenImageIO's leak report) is 0.1-0.35 s of every run that writes
    nothing (issue 12's warm floor). Not after a Dask batch (its clusters close from finalizers);
    called in-process (argv given, as tests do) nothing changes."""
    if argv is not None:
        _main(argv)
        return
    _light_numba_start()
    try:
        _main(None)
        code = 0
    except SystemExit as exc:
        if "distributed" in sys.modules:
            raise
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
        if isinstance(exc.code, str):
            sys.stderr.write(exc.code + "\n")
    if "distributed" not in sys.modules:
        _quick_exit(code)


class _NoCffiForNumba:
    """A one-shot import hook: while numba's typing registry (numba.core.typing.cffi_utils) runs its
    module code, `import cffi` fails, so numba sets up without CFFI support (11 ms of the first kernel
    load; woodbake's kernels call no CFFI functions). cffi itself stays importable afterwards."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        mod = sys.modules.get("numba.core.typing.cffi_utils")
        if mod is None:                        # numba's target set-up has not reached it yet
            return None
        if not hasattr(mod, "SUPPORTED"):      # its module code is running: its `import cffi` fails
            if name == "cffi":
                raise ImportError("cffi is not offered to numba in the woodbake program")
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not _NoCffiForNumba]   # done: one shot
        return None


def _light_numba_start() -> None:
    """The program's own numba set-up (not the library's: a program that imports bake keeps numba as
    it is): no CFFI support (`_NoCffiForNumba`) and no scan of the installed packages for numba
    extensions (numba.core.entrypoints, 16 ms of the first kernel load; woodbake's kernels use
    none). WOODBAKE_LIGHT_NUMBA=off keeps numba's own start."""
    if os.environ.get("WOODBAKE_LIGHT_NUMBA") == "off" or "numba.core.typing.cffi_utils" in sys.modules:
        return
    sys.meta_path.insert(0, _NoCffiForNumba)
    import numba.core.entrypoints as entrypoints  # lazy: numba is loaded by now; the flag only
    entrypoints._already_initialized = True


def _quick_exit(code: int) -> None:
    """Flush, run the exit handlers, and end the process without the interpreter's teardown."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):   # a closed pipe (woodbake ... | head) is not an error here
            stream.flush()
    atexit._run_exitfuncs()
    os._exit(code)


def _main(argv) -> None:
    if not os.environ.get("WOODBAKE_DEBUG"):
        warnings.simplefilter("ignore")   # library warnings (numba, trimesh) are not the user's business
    try:
        cli.main(args=argv, prog_name="woodbake", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        _fail("aborted", 130)
    except click.exceptions.UsageError as exc:
        _fail(exc.format_message().splitlines()[0].rstrip(".") + " (see woodbake --help)", 2)
    except click.exceptions.ClickException as exc:
        _fail(exc.format_message().splitlines()[0], exc.exit_code)
    except WoodbakeError as exc:
        _fail(str(exc), exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except MemoryError:
        _fail("out of memory: use a smaller --resolution or --samples", 1)
    except OSError as exc:
        _fail(f"{exc.strerror or exc}{': ' + exc.filename if getattr(exc, 'filename', None) else ''}", 1)
    except Exception as exc:  # an unexpected bug: still one line, traceback only on request
        if os.environ.get("WOODBAKE_DEBUG"):
            raise
        _fail(f"internal error ({type(exc).__name__}: {str(exc)[:200]}); set WOODBAKE_DEBUG=1 for a traceback "
              "and please report it", 1)
    sys.exit(0)


if __name__ == "__main__":
    main()
