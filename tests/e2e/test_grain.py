"""Every board cut the way a woodworker cuts it: on generated furniture (one OBJ object of closed
boards each) the rings run along every long board, read from the baked pixels alone (tests/grain.py);
equal planks are different wood; carvings bake as one log, byte for byte; batches are deterministic."""

from __future__ import annotations

import hashlib
import importlib.util

import numpy as np
import pytest

from bake.options import BakeOptions
from bake.pipeline import bake_file
from helpers import ROOT, shared_path
from grain import Baked, Box, surface_points

spec = importlib.util.spec_from_file_location("furniture", ROOT / "examples" / "furniture.py")
furniture = importlib.util.module_from_spec(spec)
spec.loader.exec_module(furniture)

SMALL = dict(resolution=512, samples=4, maps="base")


def _bake(tmp_path, name: str, **kw):
    src = tmp_path / f"{name}.obj"
    if not src.exists():
        furniture.write(name, tmp_path)
    out = tmp_path / f"{name}-{'-'.join(f'{k}{v}' for k, v in kw.items()) or 'default'}.glb"
    summary = bake_file(src, out, BakeOptions(**{**SMALL, **kw}))
    return Baked(out), summary


def _long_boards(name: str) -> list[Box]:
    """The furniture's elongated boards (at least twice as long as wide), as the generator built them."""
    boxes = [Box.of(b) for b in furniture.boards(name)]
    return [b for b in boxes if b.size[0] >= 2 * b.size[1]]


@pytest.mark.parametrize("name", ["stool", "crate", "shelf", "chair", "table"])
def test_every_long_board_has_long_grain(tmp_path, name):
    """At the default 2048^2 (a coarser atlas beats the fine rings into moire along the boards)."""
    baked, summary = _bake(tmp_path, name, resolution=2048)
    assert summary["grain"] == "boards" and len(summary["boards"]) >= 6
    shares = [baked.along_share(b) for b in _long_boards(name)]
    assert max(shares) <= 0.2, [round(s, 3) for s in shares]


@pytest.mark.parametrize("name", ["stool", "crate"])
def test_one_log_through_the_asset_shows_cross_grain(tmp_path, name):
    """The measure can fail: with --grain whole (one log, as before) some board is cut across the log."""
    baked, summary = _bake(tmp_path, name, grain="whole")
    assert summary["grain"] == "whole" and summary["boards"] == []
    shares = [baked.along_share(b) for b in _long_boards(name)]
    assert max(shares) >= 0.6, [round(s, 3) for s in shares]


def test_equal_planks_side_by_side_are_different_wood(tmp_path):
    baked, summary = _bake(tmp_path, "planks")
    a, b = (Box.of(m) for m in furniture.boards("planks"))
    local = surface_points(a, 3000)
    la, lb = baked.luminance_at(a, local), baked.luminance_at(b, local)
    assert np.corrcoef(la, lb)[0, 1] < 0.5
    # and the comparison can tell the same wood: one plank against itself, read at the same points
    assert np.corrcoef(la, baked.luminance_at(a, local))[0, 1] > 0.99
    cuts = summary["boards"]
    assert len(cuts) == 2 and (cuts[0]["spin"], cuts[0]["offset"]) != (cuts[1]["spin"], cuts[1]["offset"])


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("path", [ROOT / "examples" / "vase.obj", ROOT / "examples" / "torus.obj", "bunny"])
def test_a_carving_bakes_the_same_bytes_as_one_log(tmp_path, path):
    path = shared_path("meshes", "stanford-bunny.obj") if path == "bunny" else path
    opts = dict(resolution=256, samples=4)
    default = bake_file(path, tmp_path / "default.glb", BakeOptions(**opts))
    whole = bake_file(path, tmp_path / "whole.glb", BakeOptions(grain="whole", **opts))
    assert default["grain"] == "boards" and [b["kind"] for b in default["boards"]] == []
    assert _digest(tmp_path / "default.glb") == _digest(tmp_path / "whole.glb")


def test_the_cut_list_is_strict_json_with_every_board(tmp_path):
    _, summary = _bake(tmp_path, "stool")
    cuts = summary["boards"]
    assert [c["board"] for c in cuts] == list(range(11))
    for c in cuts:
        assert c["kind"] == "board" and c["sawing"] in ("flat", "quarter", "rift")
        assert c["size"][0] >= c["size"][1] >= c["size"][2] > 0
        assert np.isclose(np.linalg.norm(c["axis"]), 1.0) and np.allclose(c["axis"], c["axes"][0])
        assert all(np.isfinite(c[k]) for k in ("offset", "spin", "rise", "tilt"))
    legs = [c for c in cuts if c["size"][0] > 0.44]
    assert len(legs) == 4 and all(abs(c["axis"][1]) > 0.97 for c in legs)


@pytest.mark.parametrize("sawing", ["flat", "quarter", "rift"])
def test_sawing_asked_for_is_what_every_board_gets(tmp_path, sawing):
    _, summary = _bake(tmp_path, "planks", sawing=sawing)
    assert {c["sawing"] for c in summary["boards"]} == {sawing}


def _rings_across(baked: Baked, box: Box) -> float:
    """Median count of rings crossed across the board's width on its wide face (luminance peaks along
    lines across the width at nine places along the length, the line's mean taken out)."""
    counts = []
    w = np.linspace(-0.48, 0.48, 161) * box.size[1]
    for l in np.linspace(-0.4, 0.4, 9) * box.size[0]:
        local = np.column_stack([np.full_like(w, l), w, np.full_like(w, box.size[2] / 2)])
        lum = baked.luminance_at(box, local)
        d = lum - np.convolve(lum, np.ones(31) / 31, mode="same")
        d = np.convolve(d, np.ones(3) / 3, mode="same")[15:-15]
        counts.append(int(np.sum((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:]) & (d[1:-1] > 0.2 * d.std()))))
    return float(np.median(counts))


def test_flat_quarter_and_rift_are_what_they_say(tmp_path):
    """Across a plank's wide face a quarter-sawn board crosses the rings (its face is radial: straight
    stripes), a flat-sawn one runs along them (tangent: a few broad bands), rift between."""
    a = Box.of(furniture.boards("planks")[0])
    rings = {}
    for sawing in ("flat", "rift", "quarter"):
        baked, summary = _bake(tmp_path, "planks", sawing=sawing, resolution=1024)
        assert {c["sawing"] for c in summary["boards"]} == {sawing}
        rings[sawing] = _rings_across(baked, a)
    assert rings["quarter"] >= 2 * rings["flat"] and rings["rift"] > rings["flat"], rings


def test_boards_bake_the_same_bytes_with_one_or_two_jobs(tmp_path):
    """A batch of furniture: --jobs 1 and --jobs 2 write the same bytes (the cut is the asset's, not the run's)."""
    from helpers import woodbake_subprocess
    src = tmp_path / "in"
    src.mkdir()
    for name in ("stool", "table"):
        furniture.write(name, src)
    digests = []
    for jobs in (1, 2):
        out = tmp_path / f"out{jobs}"
        r = woodbake_subprocess(str(src), "-o", str(out), "--jobs", str(jobs), "-r", "256", "--samples", "4", "-q")
        assert r.returncode == 0, r.stderr
        digests.append({p.name: _digest(p) for p in sorted(out.iterdir())})
    assert digests[0] == digests[1] and len(digests[0]) == 2


def test_a_boards_bake_is_valid_gltf(tmp_path):
    """The Khronos validator finds no error and no warning in a bake of many boards (with its PBR maps)."""
    from external import assert_valid_gltf
    src = furniture.write("crate", tmp_path)
    out = tmp_path / "crate.glb"
    bake_file(src, out, BakeOptions(resolution=256, samples=4))
    assert_valid_gltf(out)
