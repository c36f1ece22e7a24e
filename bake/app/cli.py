"""The `woodbake` command line: the group, its table of verbs (one click command per module of
bake.app, each a thin layer over the library) and `main`, which turns every failure the user can fix
into one line on stderr and a non-zero exit (2 for usage errors).

`woodbake MESH ...` bakes (the default verb); the other verbs are subcommands.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import warnings

import click

from bake import __version__
from bake.app.startup import run_program
from bake.errors import WoodbakeError

# The verbs (`woodbake --help` lists them by name): one module of bake.app each, imported when the verb
# is asked for, so `woodbake --version` imports none of them (bake's options pull in numba: 0.5 s).
COMMANDS = {"bake": ("bake.app.bake_cmd", "bake_cmd"), "specimens": ("bake.app.specimens_cmd", "specimens_group"),
            "config": ("bake.app.config_cmd", "config_group"), "preview": ("bake.app.preview_cmd", "preview_cmd"),
            "bench": ("bake.app.bench_cmd", "bench_cmd"), "blender-extension": ("bake.app.blender_cmd", "blender_cmd")}


class DefaultGroup(click.Group):
    """A group whose default verb is `bake` (`woodbake mesh.obj` == `woodbake bake mesh.obj`) and whose
    verbs (COMMANDS) load on first use."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name]
        return getattr(importlib.import_module(module), attr)

    def parse_args(self, ctx, args):
        if args and args[0] not in COMMANDS and args[0] not in ("--help", "-h", "--version"):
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
    from bake.app import kernel_cache  # lazy: numba's caching module, only when a verb runs
    kernel_cache.harden()   # before any kernel loads (the preview's too)


def main(argv=None) -> None:
    """Console entry: run the CLI and turn every expected failure into one line and an exit code.

    As the program itself (`argv` None: the woodbake script, python -m bake) it runs under
    `bake.app.startup.run_program` (numba's light start, the quick exit); called in-process (argv
    given, as tests do) nothing else changes."""
    if argv is not None:
        _main(argv)
        return
    from bake.files import interrupt  # the program's handler: the library sets none
    for sig in (signal.SIGINT, signal.SIGTERM):   # SIGTERM ends a run as Ctrl-C does: outputs whole or none, 130
        signal.signal(sig, interrupt)
    run_program(lambda: _main(None))


def one_line(message: str) -> str:
    """`message` on one line whatever it quotes (a file name with a newline in it)."""
    return str(message).replace("\r", "\\r").replace("\n", "\\n")


def _fail(message: str, code: int) -> None:
    click.echo(f"woodbake: error: {one_line(message)}", err=True)
    sys.exit(code)


def _main(argv) -> None:
    if not os.environ.get("WOODBAKE_DEBUG"):
        warnings.simplefilter("ignore")   # library warnings (numba, trimesh) are not the user's business
    try:
        cli.main(args=argv, prog_name="woodbake", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        _fail("interrupted", 130)
    except click.exceptions.UsageError as exc:
        _fail(exc.format_message().splitlines()[0].rstrip(".") + " (see woodbake --help)", 2)
    except click.exceptions.ClickException as exc:
        _fail(exc.format_message().splitlines()[0], exc.exit_code)
    except WoodbakeError as exc:
        _fail(str(exc), exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except MemoryError as exc:
        from bake.app.jobs import out_of_memory   # the advice that fits the stage
        _fail(out_of_memory(getattr(exc, "woodbake_stage", None)), 1)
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
