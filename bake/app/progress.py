"""What `woodbake bake` shows on stderr while it runs: the first run's compile notice, a texel bar (one
asset) or an asset bar (a batch) on a terminal, one line per asset, and a batch's totals."""

from __future__ import annotations

import os
import sys

import click

from bake.mesh.refs import NOTE_MARK as REFS_NOTE
from bake.mesh.sanity import NOTE_MARK as SANITY_NOTE
from bake.app import kernel_cache
from bake.app.kernel_cache import kernels_cached, preview_cached  # noqa: F401 - bake.app.previews asks here

COMPILE_NOTICE = "woodbake: compiling the bake kernels for this machine (first run only, about half a minute)"
PREVIEW_NOTICE = "woodbake: compiling the preview renderer for this machine (first run only, about 10 s)"

DISC_NOTE = "looks like an end-grain disc"   # the note of bake.specimen.library.load that the user sees
DENSITY_NOTE = "--texel-density "             # bake.pipeline.stages: the density short of the target, several atlases


def texel_bar(quiet: bool):
    """(progress(done, total, label), close()) drawing a bar of baked texels ("baking"), then of the KTX2
    encodes, on a terminal; (None, no-op) with --quiet or without a terminal."""
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    state = {}

    def close():
        if "bar" in state:
            state.pop("bar").__exit__(None, None, None)

    def progress(done, total, label="baking"):
        if done == 0 and label == "baking":   # the bake is about to start (bake.texture.bake.bake_texture)
            return
        if state.get("label") != label or "bar" not in state:   # a new bar: the bake's, then the encoder's
            close()
            state["bar"] = click.progressbar(length=total, label=label, file=sys.stderr)
            state["bar"].__enter__()
            state["label"] = label
        state["bar"].update(done - state["bar"].pos)

    return progress, close


def shown_notes(rec) -> list[str]:
    """The notes the user sees: file references not read (bake.mesh.refs), a file that looks cut off
    (bake.mesh.sanity), a specimen recognised as an end-grain disc (bake.specimen.library.load), what
    `--texel-density` made (bake.pipeline.stages: several atlases, or a density short of the target)."""
    notes = (rec.get("summary") or {}).get("notes") or []
    return [n for n in notes if REFS_NOTE in n or DISC_NOTE in n or SANITY_NOTE in n or n.startswith(DENSITY_NOTE)]


class BakeDisplay:
    """A bake's messages, as a context: entering says the compile notice (a first run) and opens the
    batch's bar; `on_asset` is `bake_batch`'s callback, `texel` its texel progress (one asset only)."""

    def __init__(self, total: int, *, is_batch: bool, quiet: bool, as_json: bool):
        self.total, self.is_batch, self.quiet = total, is_batch, quiet
        self.show = not quiet and not as_json          # the `wrote` and `skipped` lines
        self.texel, self._close_texel = texel_bar(quiet) if not is_batch else (None, None)
        self._bar = None

    def __enter__(self) -> "BakeDisplay":
        if not self.quiet and not kernels_cached():   # before anything runs: the compiling starts with the unwrap
            click.echo(COMPILE_NOTICE, err=True)
        if self.is_batch and sys.stderr.isatty() and not self.quiet:
            self._bar = click.progressbar(length=self.total, label=f"baking {self.total} assets", file=sys.stderr)
            self._bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        from bake.specimen import cache as specimen_cache   # lazy: loaded by the bake by now
        notes = kernel_cache.NOTES + specimen_cache.NOTES + [os.environ.pop("WOODBAKE_CACHE_NOTE", "")]
        for note in dict.fromkeys(n for n in notes if n) if not self.quiet else ():   # caches moved aside
            click.echo(f"woodbake: note: {note}", err=True)
        kernel_cache.NOTES.clear()
        specimen_cache.NOTES.clear()
        if self._close_texel is not None:
            self._close_texel()
        if self._bar is not None:
            self._bar.__exit__(None, None, None)   # kept: `say` still clears the bar's line after it

    def say(self, line: str) -> None:
        """One line on stderr, over the bar's line when there is a bar."""
        if self._bar is not None:
            sys.stderr.write("\r\033[K")
        click.echo(line, err=True)

    def on_asset(self, rec, done, n) -> None:
        where = f"[{done}/{n}] " if self.is_batch else ""
        if self._close_texel is not None:
            self._close_texel()  # end the single asset's texel bar before its line
        if rec["status"] == "failed":
            if self.is_batch:   # the input's name once: most errors name it already
                err = str(rec["error"])
                line = err if str(rec["input"]) in err else f"{rec['input']}: {err}"
                self.say("woodbake: error: " + line.replace("\r", "\\r").replace("\n", "\\n"))
        elif self.show and rec["status"] == "skipped":
            self.say(f"{where}skipped {rec['input']}: {rec['outputs'][0]} is up to date")
        elif self.show:
            tex = rec["summary"]["texture"]
            sets = f"{tex['pages']} x " if tex.get("pages", 1) > 1 else ""
            self.say(f"{where}wrote {', '.join(rec['outputs'])} ({sets}{tex['width']}x{tex['height']}, "
                     f"{rec['summary']['samples_per_texel']} samples/texel, {rec['seconds']:.2f} s)")
        for note in shown_notes(rec) if not self.quiet else ():
            self.say(f"woodbake: note: {rec['input']}: {note}" if self.is_batch else f"woodbake: note: {note}")
        if self._bar is not None:
            self._bar.update(1)

    def totals(self, report: dict) -> None:
        """A batch's last line: how many assets baked, skipped and failed, in how long, on what."""
        if self.quiet:
            return
        totals = report["totals"]
        click.echo(f"{totals['baked']} baked, {totals['skipped']} skipped, {totals['failed']} failed of "
                   f"{totals['assets']} assets in {totals['wall_s']:.1f} s "
                   + (f"(--jobs {report['jobs']})" if report.get("engine", "local") == "local"
                      else f"(dask, {report.get('workers')} worker{'' if report.get('workers') == 1 else 's'} at "
                         f"{report.get('scheduler')})"), err=True)
