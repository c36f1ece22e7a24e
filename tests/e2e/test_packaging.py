"""Packaging: the sdist holds what the wheel build needs, the wheel built from it ships the four
bundled specimens, their catalogue and the licences, and an installed wheel finds its specimens
from any folder, runs as `python -m bake` and reports the version of its metadata.

(The full check -- the wheel installed into a fresh venv with its dependencies, baking a mesh to a
validator-clean GLB from a folder outside the checkout -- is a stage of .ci/run.)"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

import bake
from helpers import ROOT

SPECIMENS = ["pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"]
IGNORE = shutil.ignore_patterns(".git", "node_modules", "js", "build", "dist", "*.egg-info", "__pycache__",
                                ".pytest_cache", ".numba_cache", "*.pyc")


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    return env


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> dict:
    """sdist and wheel built by `python -m build` (the wheel from the sdist) from a copy of the tree."""
    if importlib.util.find_spec("build") is None:
        if os.environ.get("WOODBAKE_REQUIRE_EXTERNAL", "") not in ("", "0"):
            pytest.fail("the `build` package is missing (pip install -e '.[test]')")
        pytest.skip("the `build` package is missing (pip install -e '.[test]')")
    work = tmp_path_factory.mktemp("pkg")
    src = work / "src"
    shutil.copytree(ROOT, src, ignore=IGNORE, symlinks=True)
    out = work / "dist"
    proc = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(src)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    sdist = next(out.glob("woodbake-*.tar.gz"))
    wheel = next(out.glob("woodbake-*.whl"))
    return {"sdist": sdist, "wheel": wheel, "work": work}


def test_sdist_holds_what_the_wheel_build_needs(dists):
    with tarfile.open(dists["sdist"]) as tf:
        names = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    need = {"pyproject.toml", "README.md", "LICENSE", "PKG-INFO", "MANIFEST.in", "bake/__init__.py",
            "bake/__main__.py", "bake/app/cli.py", "specimens/catalog.json", "specimens/LICENSE",
            "examples/box.obj", "examples/make_meshes.py", *(f"specimens/{n}.png" for n in SPECIMENS)}
    assert need <= names, sorted(need - names)
    assert not any("node_modules" in n for n in names)
    assert dists["sdist"].name == f"woodbake-{bake.__version__}.tar.gz"


def test_wheel_ships_specimens_licences_and_entry_points(dists):
    with zipfile.ZipFile(dists["wheel"]) as zf:
        names = set(zf.namelist())
        info = f"woodbake-{bake.__version__}.dist-info"
        need = {"bake/__init__.py", "bake/__main__.py", "bake/specimens/catalog.json", "bake/specimens/LICENSE",
                f"{info}/licenses/LICENSE", f"{info}/licenses/specimens/LICENSE",
                *(f"bake/specimens/{n}.png" for n in SPECIMENS)}
        assert need <= names, sorted(need - names)
        catalog = json.loads(zf.read("bake/specimens/catalog.json"))
        assert [e["name"] for e in catalog] == SPECIMENS
        assert all(f"bake/specimens/{e['file']}" in names for e in catalog)
        meta = zf.read(f"{info}/METADATA").decode()
        assert f"\nVersion: {bake.__version__}\n" in meta
        assert "\nLicense-Expression: MIT\n" in meta
        assert "woodbake = bake.app.cli:main" in zf.read(f"{info}/entry_points.txt").decode()
        assert "MIT License" in zf.read("bake/specimens/LICENSE").decode()


def test_installed_wheel_finds_its_specimens_from_any_folder(dists, tmp_path):
    """The wheel in a venv (dependencies from the system site-packages: cheap), run from an empty folder."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    env = _clean_env()
    proc = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "--no-cache-dir",
                           str(dists["wheel"])], capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    env["WOODBAKE_SPECIMENS"] = str(tmp_path / "no-user-lib")
    where = subprocess.run([str(py), "-c", "import bake, importlib.metadata as m; "
                            "print(bake.__file__); print(bake.__version__, m.version('woodbake'))"],
                           capture_output=True, text=True, cwd=empty, env=env, timeout=120)
    assert where.returncode == 0, where.stderr
    path, versions = where.stdout.splitlines()
    site = Path(path).resolve().parent.parent
    assert Path(path).resolve().is_relative_to(venv.resolve()), path
    assert versions == f"{bake.__version__} {bake.__version__}"
    listing = subprocess.run([str(venv / "bin" / "woodbake"), "specimens", "list", "--json"], capture_output=True,
                             text=True, cwd=empty, env=env, timeout=120)
    assert listing.returncode == 0, listing.stderr
    rows = json.loads(listing.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert [r["name"] for r in rows] == SPECIMENS
    for r in rows:
        assert Path(r["path"]).is_relative_to(site / "bake" / "specimens") and r["width_px"] > 0, r
    version = subprocess.run([str(py), "-m", "bake", "--version"], capture_output=True, text=True, cwd=empty,
                             env=env, timeout=120)
    assert version.returncode == 0 and version.stdout.strip() == f"woodbake, version {bake.__version__}"


def test_checkout_finds_the_top_level_specimens():
    from bake.specimen import library as specimen

    here = Path(bake.__file__).resolve().parent
    if (here / "specimens" / "catalog.json").is_file():
        pytest.skip("running from an installed package")
    assert specimen.bundled_dir() == here.parent / "specimens"
    assert specimen.default_specimen_name() == "pine_straight"
