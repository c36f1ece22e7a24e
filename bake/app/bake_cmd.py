"""`woodbake bake MESH ...` (the default verb): one option per BakeOptions field, generated from the
field (its type, and bake.options' default and help), the batch's own options, and the call of
`bake.app.batch.bake_batch` with the config's settings (bake.app.config) and the messages (bake.app.progress)."""

from __future__ import annotations

import sys

import click

from bake.app.batch import bake_batch, choose_engine, expand_inputs, failure
from bake.app.config import base_type, explicit_from_click, field_hints, load_settings
from bake.app.flags import CONFIG_HELP, PATH, config_option, json_flag, output_option, preset_option, quiet_flag
from bake.app.previews import preview_targets, write_previews
from bake.app.progress import BakeDisplay
from bake.export.asset import OUTPUT_FORMATS
from bake.files import dumps_json, work_done
from bake.options import (ENLARGE, FINISHES, GRAINS, HELP, INSTANCES, KINDS, NORMAL_CONVENTIONS, TEXTURE_FORMATS, UPS,
                          BakeOptions, format_pair, parse_pair, parse_perturb)
from bake.wood.sawing import SAWINGS

_D = BakeOptions()   # the product's defaults: the CLI never retypes them

# The BakeOptions fields in `woodbake bake --help` order (`tile` is set through the config or the API only).
ORDER = ("specimen", "specimen_width", "centre_u", "flatten", "specimen_kind", "pith", "enlarge", "units",
         "resolution", "texel_density", "max_resolution", "samples", "filter", "maps", "finish", "texture_format", "ktx2_quality",
         "ktx2_compression", "ktx2_level", "normal_convention", "mode", "perturb", "axis", "offset",
         "tilt", "spin", "grain", "sawing", "padding", "uv", "unwrap_timeout", "charts", "repair", "allow_outside_refs", "instances", "up", "per_part",
         "random_placement", "max_offset", "max_tilt", "seed")
SHORT = {"specimen": "-s", "resolution": "-r"}
CHOICES = {"specimen_kind": KINDS, "enlarge": ENLARGE, "finish": FINISHES, "texture_format": TEXTURE_FORMATS,
           "up": UPS, "grain": GRAINS, "sawing": SAWINGS, "normal_convention": NORMAL_CONVENTIONS,
           "instances": INSTANCES}
# Fields given as text: (the default's text, its parser); no text is the field's default (perturb: the paper's terms).
TEXT = {"offset": (format_pair(_D.offset), lambda t: parse_pair(t, "--offset")),
        "pith": (None, lambda t: parse_pair(t, "--pith")),
        "perturb": (None, parse_perturb)}
ON_OFF = {"random_placement"}   # flags that also have their --no- form
HINTS = field_hints()


def _inverted(name: str) -> bool:
    """A field on by default is the flag --no-NAME (`repair`: --no-repair)."""
    return HINTS[name] is bool and getattr(_D, name) is True


def param_of(name: str) -> str:
    """The click parameter of a field."""
    return f"no_{name}" if _inverted(name) else name


def _option(name: str):
    """The click option of the BakeOptions field `name`."""
    flag = "--" + name.replace("_", "-")
    decls = [SHORT[name]] if name in SHORT else []
    kw = {"default": TEXT[name][0] if name in TEXT else getattr(_D, name), "help": HELP[name]}
    hint = base_type(HINTS[name])
    if hint is bool:
        if _inverted(name):
            flag, kw["default"] = "--no-" + flag[2:], False
        if name in ON_OFF:
            flag = f"{flag}/--no-{flag[2:]}"
        else:
            kw["is_flag"] = True
    elif name in CHOICES:
        kw["type"] = click.Choice(CHOICES[name])
    elif hint in (int, float):
        kw["type"] = hint
    if kw["default"] is not None and not isinstance(kw["default"], bool):
        kw["show_default"] = True
    return click.option(*decls, flag, **kw)


def bake_options(f):
    """Decorate a command with the options of every BakeOptions field, in ORDER."""
    for name in reversed(ORDER):   # click lists a command's options in the reverse of their decoration
        f = _option(name)(f)
    return f


def options_from_params(params: dict) -> BakeOptions:
    """The BakeOptions of the parsed field options (taken out of `params`); text forms parsed in field order."""
    values = {}
    for name in HINTS:
        if name not in ORDER:
            continue
        value = params.pop(param_of(name))
        if name in TEXT:
            value = TEXT[name][1](value) if value is not None else getattr(_D, name)
        elif _inverted(name):
            value = not value
        values[name] = value
    return BakeOptions(**values)


# The settings a parameter named otherwise gives (bake.app.config's keys), for "flags win".
KEY_OF = {"fmt": "format", **{param_of(n): n for n in ORDER if param_of(n) != n}}


@click.command("bake")
@click.argument("meshes", nargs=-1, required=True, type=PATH)
@output_option("Output file (.glb, .gltf or .obj) or, for several meshes, a folder. Default: <stem>_wood.glb here.")
@bake_options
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
@click.option("--report", "report_file", type=PATH, default=None, help="Write the run report (JSON) to this file.")
@config_option(CONFIG_HELP + " Flags win.")
@preset_option
@json_flag("Print the JSON summary (one mesh) or the run report (several, or a folder/pattern) on stdout.")
@quiet_flag("No progress and no messages.")
@click.option("--preview", "preview_png", type=PATH, default=None,
              help="Also render each baked asset (Phong-lit 3/4 view) to this PNG; a folder for several meshes.")
def bake_cmd(meshes, output, *, jobs, engine, scheduler, shared_fs, dashboard, fmt, skip_existing, report_file,
             config_file, preset, as_json, quiet, preview_png, **fields):
    """Bake wood onto MESH files (OBJ, PLY, STL, OFF, GLB, glTF)."""
    options = options_from_params(fields).validate()
    settings = load_settings(options, explicit_from_click(click.get_current_context(), KEY_OF), config_file, preset,
                             batch={"jobs": jobs, "format": fmt, "skip_existing": skip_existing})
    options = settings.checked_options()
    engine = choose_engine(engine, scheduler, shared_fs=shared_fs, dashboard=dashboard)
    files, is_batch = expand_inputs(meshes)
    previews = preview_targets(files, output, settings.format, preview_png, is_batch)
    last_output = preview_png is None and report_file is None   # the last asset's files are the run's last

    with BakeDisplay(len(files), is_batch=is_batch, quiet=quiet, as_json=as_json) as display:
        def on_asset(rec, done, n):
            display.on_asset(rec, done, n)
            if done == n and last_output:
                work_done()   # every output is in place: an interrupt now would only make the exit status lie

        report = bake_batch(files, output, options, jobs=settings.jobs, fmt=settings.format,
                            skip_existing=settings.skip_existing, report=report_file, on_asset=on_asset,
                            texel_progress=display.texel if engine == "local" else None, engine=engine,
                            scheduler=scheduler, shared_fs=shared_fs, dashboard=dashboard)
    if preview_png is None:
        work_done()   # every output is in place: an interrupt now would only make the exit status lie
    write_previews(report["assets"], previews, display.say if display.show else None)
    if not is_batch:
        rec = report["assets"][0]
        if rec["status"] == "failed":
            raise failure(rec)
        if as_json:
            click.echo(dumps_json(rec["summary"]))
        return
    if as_json:
        click.echo(dumps_json(report))
    display.totals(report)
    if report["totals"]["failed"]:
        sys.exit(1)   # each failure already has its line; click's Exit would be swallowed by standalone_mode=False
