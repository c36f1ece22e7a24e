"""`woodbake config show`: the effective settings and where each comes from (bake.app.config)."""

from __future__ import annotations

import click

from bake.app.config import load_settings, to_toml
from bake.app.flags import config_option, json_flag, preset_option
from bake.files import dumps_json, finite_or_none


@click.group("config")
def config_group():
    """Presets: settings from TOML (--config FILE or [tool.woodbake] in pyproject.toml)."""


@config_group.command("show")
@config_option()
@preset_option
@json_flag("Print {settings, sources, files} as JSON.")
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
