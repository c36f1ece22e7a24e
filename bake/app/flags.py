"""The click options several verbs share, each defined once (a verb passes its own help where it differs)."""

from __future__ import annotations

from pathlib import Path

import click

PATH = click.Path(path_type=Path)
CONFIG_HELP = "TOML settings file (default: [tool.woodbake] of the nearest pyproject.toml)."


def output_option(help: str, **kw):
    """-o / --output: the file (or folder) a verb writes."""
    return click.option("-o", "--output", type=PATH, help=help, **kw)


def json_flag(help: str):
    """--json: machine output on stdout (the parameter `as_json`)."""
    return click.option("--json", "as_json", is_flag=True, help=help)


def quiet_flag(help: str):
    """-q / --quiet."""
    return click.option("-q", "--quiet", is_flag=True, help=help)


def seed_option(help: str | None = None):
    """--seed of a seeded verb (0 by default: the same seed gives the same bytes)."""
    return click.option("--seed", type=int, default=0, show_default=True, help=help)


def config_option(help: str = CONFIG_HELP):
    """--config FILE: the TOML settings (bake.app.config), the parameter `config_file`."""
    return click.option("--config", "config_file", type=PATH, default=None, help=help)


preset_option = click.option("--preset", default=None, help="Apply the config's [presets.NAME] table.")
