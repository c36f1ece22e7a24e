"""The CLI is a thin layer: its defaults and help are BakeOptions' own, every field has an option,
and the verbs answer --help and --version."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import click
from click.testing import CliRunner

from bake import __version__
from bake.app.bake_cmd import bake_cmd
from bake.app.cli import cli
from bake.options import HELP, BakeOptions, format_pair, parse_pair, parse_perturb

# BakeOptions fields that are not CLI options of `woodbake bake` (set through the config or the API)
NOT_OPTIONS = {"tile"}
PARAM = {"repair": "no_repair"}


def _params():
    return {p.name: p for p in bake_cmd.params if isinstance(p, click.Option)}


def test_every_field_is_an_option_with_the_library_default_and_help():
    params, d = _params(), BakeOptions()
    for f in dataclasses.fields(BakeOptions):
        if f.name in NOT_OPTIONS:
            continue
        p = params.get(PARAM.get(f.name, f.name))
        assert p is not None, f"BakeOptions.{f.name} has no option"
        assert p.help == HELP[f.name], f.name
        value = getattr(d, f.name)
        if f.name == "repair":
            assert p.default is False and value is True            # --no-repair: off by default
        elif f.name == "offset":
            assert parse_pair(p.default, "--offset") == value
        elif f.name == "perturb":
            assert p.default is None                               # None = the paper's terms
        else:
            assert p.default == value, (f.name, p.default, value)


def test_text_forms_round_trip():
    assert parse_pair(format_pair((0.25, -1.5)), "--offset") == (0.25, -1.5)
    assert parse_perturb("0.04:2.5,0.02:5") == ((0.04, 2.5), (0.02, 5.0)) and parse_perturb("none") == ()


def test_verbs_answer_help_and_version():
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    listed = CliRunner().invoke(cli, ["--help"]).output
    for verb in ("bake", "preview", "specimens", "config", "bench", "blender-extension"):
        r = CliRunner().invoke(cli, [verb, "--help"])
        assert r.exit_code == 0 and "Usage:" in r.output, verb
        assert cli.get_command(None, verb).name == verb and f"  {verb} " in listed, verb
    text = " ".join(CliRunner().invoke(cli, ["bake", "--help"]).output.split())    # unwrapped
    assert f"{HELP['resolution']} [default: {BakeOptions().resolution}]" in text


def test_version_imports_no_verb():
    """`woodbake --version` loads none of the verbs' modules: no numba (0.3 s), no bake options."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "bake", "--version"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and __version__ in r.stdout, r.stderr[-500:]
    imported = {line.split("|")[-1].strip() for line in r.stderr.splitlines() if line.startswith("import time:")}
    assert "bake.app.cli" in imported
    assert not {m for m in imported if m == "numba" or m.startswith(("numba.", "bake.app.bake_cmd", "bake.options"))}
