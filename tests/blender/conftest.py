"""Fixtures of the Blender extension's tests: the zip `woodbake blender-extension` builds, the bpy
module's Python (a venv of its own, named by WOODBAKE_BPY_PYTHON) and a driver run inside it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from blender_tools import DRIVER
from helpers import ROOT

BPY_VERSION = "5.0.1"


def _missing(reason: str):
    if os.environ.get("WOODBAKE_REQUIRE_EXTERNAL", "") not in ("", "0"):
        pytest.fail(f"external tool missing (WOODBAKE_REQUIRE_EXTERNAL is set): {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def bpy_python() -> str:
    """The Python of a venv holding the bpy module (`pip install bpy==5.0.1`), from WOODBAKE_BPY_PYTHON."""
    path = os.environ.get("WOODBAKE_BPY_PYTHON", "")
    if not path:
        _missing(f"WOODBAKE_BPY_PYTHON is not set (a venv's python with `pip install bpy=={BPY_VERSION}`)")
    if not os.access(path, os.X_OK):
        _missing(f"WOODBAKE_BPY_PYTHON={path} is not an executable")
    r = subprocess.run([path, "-c", "import bpy; print(bpy.app.version_string)"], capture_output=True, text=True,
                       timeout=300, env=_env(None))
    if r.returncode != 0:
        _missing(f"{path} cannot import bpy: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
    return path


def _env(resources: Path | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    if resources is not None:
        env["BLENDER_USER_RESOURCES"] = str(resources)     # a private Blender config and extension folder
    return env


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ext") / "woodbake_blender.zip"
    r = subprocess.run([sys.executable, "-m", "bake", "blender-extension", "-o", str(out)], capture_output=True,
                       text=True, timeout=300, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def woodbake_script(tmp_path_factory) -> Path:
    """This checkout's woodbake as one executable, for the extension's preferences."""
    path = tmp_path_factory.mktemp("bin") / "woodbake"
    path.write_text(f"#!/bin/sh\nPYTHONPATH={ROOT} exec {sys.executable} -m bake \"$@\"\n")
    path.chmod(0o755)
    return path


@pytest.fixture
def driver(bpy_python, tmp_path):
    """run(*args) -> the JSON record of bpy_driver.py run with those arguments in the bpy venv."""
    def run(*args) -> dict:
        out = tmp_path / f"record_{len(list(tmp_path.glob('record_*.json')))}.json"
        what, rest = args[0], list(args[1:])
        cmd = [bpy_python, str(DRIVER), what, *_place_out(what, rest, out)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, cwd=tmp_path,
                           env=_env(tmp_path / "blender-user"))
        assert r.returncode == 0 and out.is_file(), r.stdout[-3000:] + r.stderr[-3000:]
        return json.loads(out.read_text())
    return run


def _place_out(what: str, rest: list, out: Path) -> list:
    """The driver's positional arguments with OUT.json in its place (after ZIP or ASSET, or ZIP WOODBAKE SCENE)."""
    n = 1 if what in ("validate", "import") else 3
    return [*rest[:n], str(out), *rest[n:]]
