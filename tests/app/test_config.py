"""Presets: TOML settings (--config, [tool.woodbake] found upward), presets, flags win, `config show`."""

from __future__ import annotations

import json
import tomllib

import pytest
from click.testing import CliRunner

from bake.app.cli import cli
from bake.app.config import find_pyproject, load_settings
from bake.errors import UsageError

PYPROJECT = """
[project]
name = "props"

[tool.woodbake]
resolution = 64
samples = 1
padding = 2
mode = "blend"
offset = [0.1, -0.2]
specimen-width = 3
jobs = 1
random-placement = true

[tool.woodbake.presets.hero]
samples = 4
tilt = 12.5
perturb = "0.03:2,0.01:7"
"""


@pytest.fixture
def project(tmp_path, monkeypatch):
    (tmp_path / "pyproject.toml").write_text(PYPROJECT)
    sub = tmp_path / "assets" / "props"
    sub.mkdir(parents=True)
    monkeypatch.chdir(sub)
    return tmp_path


def test_pyproject_found_upward_and_typed(project):
    assert find_pyproject() == project / "pyproject.toml"
    s = load_settings()
    o = s.options
    assert (o.resolution, o.samples, o.padding, o.mode, o.offset, o.specimen_width) == (64, 1, 2, "blend", (0.1, -0.2), 3.0)
    assert o.random_placement is True and s.jobs == 1 and s.format is None
    assert s.sources["resolution"] == str(project / "pyproject.toml") and s.sources["tilt"] == "default"


def test_preset_overlays_and_flags_win(project):
    from bake.options import BakeOptions

    s = load_settings(BakeOptions(samples=9, resolution=2048), explicit={"samples"}, preset="hero")
    assert s.options.samples == 9 and s.sources["samples"] == "command line"   # the flag beats the preset
    assert s.options.resolution == 64                                         # a default does not
    assert s.options.tilt == 12.5 and s.options.perturb == ((0.03, 2.0), (0.01, 7.0))
    assert s.sources["tilt"].endswith("[presets.hero]")
    with pytest.raises(UsageError, match="presets: hero"):
        load_settings(preset="nope")


def test_config_file_replaces_discovery_and_rejects_bad_keys(project, tmp_path_factory):
    d = tmp_path_factory.mktemp("cfg")
    good = d / "woodbake.toml"
    good.write_text('resolution = 128\nuv = "unwrap"\nno-such = 1\n')
    with pytest.raises(UsageError, match="no-such is not a woodbake setting"):
        load_settings(config=good)
    good.write_text('resolution = "big"\n')
    with pytest.raises(UsageError, match="resolution must be a whole number"):
        load_settings(config=good)
    good.write_text('resolution = 128\nuv = "unwrap"\npith = "10,20"\n')
    s = load_settings(config=good)
    assert (s.options.resolution, s.options.uv, s.options.mode, s.options.pith) == (128, "unwrap", "perturbed", (10.0, 20.0))
    good.write_text("resolution = [")
    with pytest.raises(UsageError, match="not valid TOML"):
        load_settings(config=good)


def test_config_show_is_pasteable_toml_and_json(project):
    runner = CliRunner()
    res = runner.invoke(cli, ["config", "show", "--preset", "hero"])
    assert res.exit_code == 0, res.output
    table = tomllib.loads(res.output)["tool"]["woodbake"]
    assert table["resolution"] == 64 and table["samples"] == 4 and table["perturb"] == [[0.03, 2.0], [0.01, 7.0]]
    assert "# jobs" not in res.output and "jobs = 1  # " + str(project / "pyproject.toml") in res.output
    res = runner.invoke(cli, ["config", "show", "--json"])
    data = json.loads(res.output)
    assert data["settings"]["offset"] == [0.1, -0.2] and data["files"] == [str(project / "pyproject.toml")]
    assert data["sources"]["mode"] == str(project / "pyproject.toml")


def test_bake_uses_config_and_flags_take_precedence(project, tmp_path):
    mesh = tmp_path / "tet.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    out = tmp_path / "tet.glb"
    res = CliRunner().invoke(cli, ["bake", str(mesh), "-o", str(out), "--json", "--mode", "revolve", "--seed", "4"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)   # stdout: a first run may say it compiles on stderr
    assert summary["texture"]["width"] == 64 and summary["samples_per_texel"] == 1      # from pyproject
    assert summary["placement"]["mode"] == "revolve"                                    # the flag wins
    assert summary["placement"]["random"]["seed"] == 4 and summary["options"]["specimen_width"] == 3.0


def test_every_flag_given_beats_the_config(project, tmp_path, monkeypatch):
    """Flags win for options whose click parameter is named otherwise too (--filter, --uv, --no-repair,
    --format): the command line's values reach the batch, each with its source "command line"."""
    import bake.app.bake_cmd as bake_cmd
    import bake.app.config as config

    (project / "pyproject.toml").write_text(PYPROJECT + '\n[tool.woodbake.presets.other]\nfilter = "box"\nuv = "unwrap"\n'
                                            'repair = true\nformat = "gltf"\ncharts = "xatlas"\n')
    seen = {}
    real = config.load_settings

    def spy(*args, **kw):
        seen["settings"] = real(*args, **kw)
        return seen["settings"]

    def stop(files, output, options, **kw):
        seen["options"], seen["kw"] = options, kw
        raise SystemExit(0)

    monkeypatch.setattr(bake_cmd, "load_settings", spy)
    monkeypatch.setattr(bake_cmd, "bake_batch", stop)
    mesh = tmp_path / "tet.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    res = CliRunner().invoke(cli, ["bake", str(mesh), "-o", str(tmp_path / "out"), "--preset", "other", "--filter", "sat",
                                   "--uv", "keep", "--no-repair", "--format", "obj", "--charts", "fast"])
    assert res.exit_code == 0, res.output
    o, s = seen["options"], seen["settings"]
    assert (o.filter, o.uv, o.repair, o.charts, seen["kw"]["fmt"]) == ("sat", "keep", False, "fast", "obj")
    assert all(s.sources[k] == "command line" for k in ("filter", "uv", "repair", "charts", "format")), s.sources
    assert s.sources["resolution"] == str(project / "pyproject.toml")
