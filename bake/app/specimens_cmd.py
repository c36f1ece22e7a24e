"""`woodbake specimens ...`: the specimen library's verbs (list, show, add, synth, prepare)."""

from __future__ import annotations

from pathlib import Path

import click

from bake.app.flags import json_flag, output_option, seed_option
from bake.app.previews import write_enlarged_specimen
from bake.errors import UsageError
from bake.files import dumps_json
from bake.options import ENLARGE, KINDS, parse_pair
from bake.specimen import library as sp


@click.group("specimens")
def specimens_group():
    """The specimen library: bundled specimens plus the user's own ($WOODBAKE_SPECIMENS)."""


@specimens_group.command("list")
@json_flag("Print a JSON list.")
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
@click.option("--kind", type=click.Choice(list(KINDS)), default="radial", show_default=True)
@click.option("--pith", default=None, help="Disc pith X,Y, image px from the top-left (default: detected).")
@click.option("--label", default=None)
@click.option("--description", default=None)
def specimens_add(path, name, *, width_m, centre_u, kind, pith, label, description):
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
@seed_option()
@output_option("PNG to write.", required=True)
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
@click.option("--method", type=click.Choice(list(ENLARGE)), default="synthesize", show_default=True,
              help="Eq. 7 by B-spline interpolation (rings grow) or by synthesis (ring scale kept).")
@seed_option("Seed of the synthesis (same seed, same bytes).")
@output_option("PNG to write.", required=True)
def specimens_prepare(specimen, factor, method, seed, output):
    """Write SPECIMEN enlarged C times as a bake sees it (eq. 7), to look at."""
    spec, big = write_enlarged_specimen(specimen, factor, method, seed, output)
    click.echo(f"wrote {output} ({spec.name or spec.path} x{factor:g} by {method}, {big.width}x{big.height} px, "
               f"centre line u = {big.uc:g} px)", err=True)
