"""Presets: bake settings from TOML, below the command line and above the defaults.

Sources, lowest first: the defaults; the `[tool.woodbake]` table of the nearest pyproject.toml
holding one (searched from the current folder upward), or the file of `--config` instead (its
`[tool.woodbake]` table when it has one, else its top level); then the table `presets.NAME` of
that config for `--preset NAME`; then every flag given on the command line.

Keys are the fields of `BakeOptions` plus the batch settings `jobs`, `format` and
`skip_existing`; dashes and underscores are the same (`specimen-width` = `specimen_width`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import types
import typing
from pathlib import Path

import click

from bake.errors import UsageError
from bake.export.asset import OUTPUT_FORMATS
from bake.options import BakeOptions, parse_pair, parse_perturb

BATCH_DEFAULTS = {"jobs": None, "format": None, "skip_existing": False}


@dataclasses.dataclass
class Settings:
    """The effective settings: bake options, batch settings, and where each value came from."""

    options: object                      # BakeOptions
    jobs: int | None = None              # None = the CPU count
    format: str | None = None           # None = from -o, else glb
    skip_existing: bool = False
    sources: dict = dataclasses.field(default_factory=dict)   # key -> "default" | "<file>" | "<file> [presets.X]" | "command line"
    files: list = dataclasses.field(default_factory=list)

    def values(self) -> dict:
        """Every setting as plain JSON values (tuples as lists)."""
        out = {k: (_plain(v)) for k, v in dataclasses.asdict(self.options).items()}
        out.update(jobs=self.jobs, format=self.format, skip_existing=self.skip_existing)
        return out

    def checked_options(self):
        """The bake options, validated, refusing a ring perturbation the mode would ignore."""
        options = self.options.validate()
        check_perturb_used(options, self.sources.get("perturb", "default"))
        return options


def check_perturb_used(options, source: str) -> None:
    """Refuse a ring perturbation that would be ignored: given terms (not the default, not none)
    with --mode revolve or blend, which have none (eq. 2, eq. 3). `source`: where the terms came from."""
    if options.mode == "perturbed" or not options.perturb or source == "default":
        return
    terms = ",".join(f"{a:g}:{f:g}" for a, f in options.perturb)
    where = f"--perturb {terms}" if source == "command line" else f"perturb = {terms!r} ({source})"
    raise UsageError(f"{where} would be ignored: mode {options.mode} has no ring perturbation "
                     "(use --mode perturbed, or --perturb none)")


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def find_pyproject(start: str | os.PathLike | None = None) -> Path | None:
    """The nearest pyproject.toml with a [tool.woodbake] table, from `start` (cwd) upward."""
    folder = Path(start or Path.cwd()).resolve()
    for d in (folder, *folder.parents):
        p = d / "pyproject.toml"
        if p.is_file():
            try:
                data = tomllib.loads(p.read_text())
            except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
                continue  # somebody else's broken pyproject is not ours to reject
            if isinstance(data.get("tool"), dict) and "woodbake" in data["tool"]:
                return p
    return None


def read_table(path: str | os.PathLike) -> dict:
    """The woodbake table of a TOML file: `[tool.woodbake]` when present, else the top level."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"config {path} not found: check --config") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"config {path} is unreadable ({exc}): fix --config") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"config {path} is not valid TOML ({exc})") from None
    tool = data.get("tool")
    if isinstance(tool, dict) and isinstance(tool.get("woodbake"), dict):
        return tool["woodbake"]
    if path.name == "pyproject.toml":
        return {}
    return data


def field_hints() -> dict:
    """Each BakeOptions field's type hint, in field order."""
    hints = typing.get_type_hints(BakeOptions)
    return {f.name: hints.get(f.name) for f in dataclasses.fields(BakeOptions)}


def base_type(hint):
    """A type hint without its None: `float | None` -> float."""
    args = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else ()
    return next((a for a in args if a is not type(None)), None) if args else hint


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UsageError(f"{where} must be a number, not {v!r}")
    if not math.isfinite(v):
        raise UsageError(f"{where} must be a finite number")
    return float(v)


def coerce(key: str, value, hint, where: str):
    """A TOML value as the Python value of option `key` (type `hint`); UsageError naming `where`."""

    if key == "perturb":
        if isinstance(value, str):
            return parse_perturb(value)
        if isinstance(value, list) and all(isinstance(t, list) and len(t) == 2 for t in value):
            return tuple((_number(a, where), _number(f, where)) for a, f in value)
        raise UsageError(f"{where} must be \"none\", \"paper\", \"A:alpha,...\" or a list of [A, alpha] pairs")
    if value is None or (value == "" and type(None) in typing.get_args(hint)):   # "" unsets an optional field
        return None
    base = base_type(hint)
    if typing.get_origin(base) is tuple and typing.get_args(base) == (float, float):   # offset, pith
        if isinstance(value, str):
            return parse_pair(value, where)
        if isinstance(value, list) and len(value) == 2:
            return (_number(value[0], where), _number(value[1], where))
        raise UsageError(f"{where} must be [x, y] or \"x,y\"")
    if base is bool:
        if not isinstance(value, bool):
            raise UsageError(f"{where} must be true or false, not {value!r}")
        return value
    if base is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise UsageError(f"{where} must be a whole number, not {value!r}")
        return value
    if base is float:
        return _number(value, where)
    if base is str:
        if not isinstance(value, str):
            raise UsageError(f"{where} must be a string, not {value!r}")
        return value
    raise UsageError(f"{where}: this setting cannot be given in a config file")


def config_values(config: str | os.PathLike | None = None, preset: str | None = None,
                  cwd: str | os.PathLike | None = None) -> tuple[dict, dict, list]:
    """(values, sources, files) of the config layers: typed values by option name."""
    path = Path(config) if config is not None else find_pyproject(cwd)
    if path is None:
        if preset is not None:
            raise UsageError(f"--preset {preset}: no config found (give --config FILE or a [tool.woodbake] "
                             "table in pyproject.toml)")
        return {}, {}, []
    table = dict(read_table(path))
    presets = table.pop("presets", {})
    if not isinstance(presets, dict):
        raise UsageError(f"config {path}: presets must be a table of tables ([presets.NAME])")
    layers = [(table, str(path))]
    if preset is not None:
        if not isinstance(presets.get(preset), dict):
            names = ", ".join(sorted(presets)) or "none defined"
            raise UsageError(f"--preset {preset} is not in {path} (presets: {names})")
        layers.append((presets[preset], f"{path} [presets.{preset}]"))
    fields = field_hints()
    values, sources = {}, {}
    for layer, label in layers:
        for raw, value in layer.items():
            key = raw.replace("-", "_")
            where = f"{label}: {raw}"
            if key == "jobs":
                if value == "auto":
                    value = None
                elif isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise UsageError(f"{where} must be a positive whole number or \"auto\"")
            elif key == "format":
                if value not in OUTPUT_FORMATS:
                    raise UsageError(f"{where} must be " + ", ".join(f'"{f}"' for f in OUTPUT_FORMATS[:-1])
                                     + f' or "{OUTPUT_FORMATS[-1]}"')
            elif key == "skip_existing":
                if not isinstance(value, bool):
                    raise UsageError(f"{where} must be true or false")
            elif key in fields:
                value = coerce(key, value, fields[key], where)
            else:
                known = ", ".join(sorted(set(fields) | set(BATCH_DEFAULTS)))
                raise UsageError(f"{where} is not a woodbake setting (known: {known})")
            values[key], sources[key] = value, label
    return values, sources, [str(path)]


def load_settings(options=None, explicit: typing.Iterable[str] = (), config: str | os.PathLike | None = None,
                  preset: str | None = None, batch: dict | None = None, cwd=None) -> Settings:
    """The effective settings: `options`/`batch` (the command line's values) win for the keys in
    `explicit`; every other key takes the config's value when it has one, else its default."""

    options = options or BakeOptions()
    batch = {**BATCH_DEFAULTS, **(batch or {})}
    explicit = set(explicit)
    values, sources, files = config_values(config, preset, cwd)
    field_names = {f.name for f in dataclasses.fields(options)}
    opt_over = {k: v for k, v in values.items() if k in field_names and k not in explicit}
    batch_over = {k: v for k, v in values.items() if k in BATCH_DEFAULTS and k not in explicit}
    options = dataclasses.replace(options, **opt_over)
    batch.update(batch_over)
    order = [f.name for f in dataclasses.fields(options)] + list(BATCH_DEFAULTS)
    src = {k: "command line" if k in explicit else sources[k] if (k in opt_over or k in batch_over) else "default"
           for k in order}
    return Settings(options=options, jobs=batch["jobs"], format=batch["format"],
                    skip_existing=batch["skip_existing"], sources=src, files=files)


def explicit_from_click(ctx, key_of: dict | None = None) -> set:
    """Setting names the user gave on the command line (or in the environment) of a click command:
    its parameter names, or `key_of[parameter]` for a parameter named otherwise (no_repair -> repair)."""
    given = set()
    for name in ctx.params:
        source = ctx.get_parameter_source(name)
        if source in (click.core.ParameterSource.COMMANDLINE, click.core.ParameterSource.ENVIRONMENT):
            given.add((key_of or {}).get(name, name))
    return given


def to_toml(settings: Settings) -> str:
    """The effective settings as a `[tool.woodbake]` table, each line commented with its source."""
    lines = ["[tool.woodbake]"]
    for key, value in settings.values().items():
        src = settings.sources.get(key, "default")
        name = key.replace("_", "-")
        if value is None:
            note = {"jobs": "the CPU count", "format": "glb unless -o names a file"}.get(key, "unset")
            lines.append(f"# {name} = ({note})  # {src}")
        else:
            lines.append(f"{name} = {_toml_value(value)}  # {src}")
    return "\n".join(lines) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))
