"""Specimen library commands, photo preparation (centre detection, flattening) and bakes of every
bundled specimen on every example mesh."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bake.specimen import library as sp
from bake.specimen import procedural as synth
from bake.app.cli import cli
from bake.pipeline import bake_file
from bake.options import BakeOptions
from helpers import ROOT, shared_path

EXAMPLES = ["box", "sphere", "torus", "vase"]


@pytest.fixture()
def library(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    monkeypatch.setenv("WOODBAKE_SPECIMENS", str(lib))
    return lib


def run(*args):
    r = CliRunner().invoke(cli, list(args), catch_exceptions=False)
    return r


def test_list_json_has_the_fields(library):
    r = run("specimens", "list", "--json")
    assert r.exit_code == 0
    rows = json.loads(r.output)
    assert {x["name"] for x in rows} >= set(synth.STYLES)
    for x in rows:
        for k in ("name", "path", "kind", "width_px", "height_px", "centre_u", "width_m"):
            assert k in x
        assert x["width_px"] > 0 and x["height_px"] > 0 and Path(x["path"]).is_file()


def test_synth_same_seed_same_image(tmp_path, library):
    a, b, c = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "c.png"
    for p, seed in ((a, 7), (b, 7), (c, 8)):
        assert run("specimens", "synth", "--style", "ash_dense", "--seed", str(seed), "-o", str(p),
                   "--width", "128", "--height", "128").exit_code == 0
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()


def test_add_show_and_refusals(tmp_path, library):
    img = tmp_path / "mine.png"
    synth.write_png(img, synth.synthesize("pine_straight", 1, 256, 256, centre_u=140.0))
    r = run("specimens", "add", str(img), "--name", "mine", "--width-m", "0.3")
    assert r.exit_code == 0, r.output
    entry = json.loads(run("specimens", "show", "mine").output)
    assert entry["source"] == "user" and entry["width_m"] == 0.3 and entry["centre_detected"]
    assert abs(entry["centre_u"] - 140.0) < 2.0
    assert (library / "catalog.json").is_file() and Path(entry["path"]).parent == library
    assert not list(library.glob(".add-*")) and not list(library.glob(".catalog-*"))
    # duplicate name, unreadable image: one clear line each
    with pytest.raises(Exception, match="already exists"):
        sp.add_specimen(img, "mine")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    with pytest.raises(Exception, match="not a readable image|could not be decoded"):
        sp.add_specimen(bad, "bad")
    assert sp.load("mine").name == "mine"


@pytest.mark.parametrize("shift", [-73.4, 41.0])
def test_centre_detected_on_shifted_specimen(tmp_path, library, shift):
    """An uncatalogued image's centre line is detected (within 2 px) and reported as detected."""
    cu = 256 + shift
    synth.write_png(tmp_path / "s.png", synth.synthesize("oak_twisted", 3, 512, 256, centre_u=cu))
    spec = sp.load(str(tmp_path / "s.png"))
    assert spec.centre_detected
    assert abs(spec.uc - cu) < 2.0, (spec.uc, cu)
    assert not sp.load(str(tmp_path / "s.png"), centre_u=200.0).centre_detected


def test_flatten_removes_a_lighting_ramp(tmp_path):
    img = synth.synthesize("pine_straight", 2, 256, 256)
    ramp = np.linspace(0.35, 1.0, 256)[None, :, None]
    synth.write_png(tmp_path / "lit.png", img * ramp)
    plain = sp.load(str(tmp_path / "lit.png"), centre_u=128.0)
    flat = sp.load(str(tmp_path / "lit.png"), centre_u=128.0, flatten=True)
    def side_ratio(s):
        lum = s.pixels.mean(axis=(0, 2))
        return lum[:64].mean() / lum[-64:].mean()
    assert side_ratio(plain) < 0.5
    assert 0.8 < side_ratio(flat) < 1.25


def test_offcentre_line_is_noted(tmp_path):
    from helpers import write_png
    img = synth.synthesize("ash_dense", 4, 256, 256, centre_u=90.0)
    write_png(tmp_path / "off.png", img)
    s = bake_file(ROOT / "examples" / "sphere.obj", tmp_path / "o.obj",
                  BakeOptions(specimen=str(tmp_path / "off.png"), resolution=32, samples=1))
    assert s["specimen"]["centre_detected"] is True
    assert abs(s["specimen"]["centre_u"] - 90.0) < 2.0
    assert any("usable radius" in n for n in s["notes"])


@pytest.mark.parametrize("name", list(synth.STYLES))
def test_every_bundled_specimen_bakes_every_example(tmp_path, name):
    for mesh in EXAMPLES:
        s = bake_file(ROOT / "examples" / f"{mesh}.obj", tmp_path / f"{mesh}.obj",
                      BakeOptions(specimen=name, resolution=32, samples=1, padding=2))
        assert s["specimen"]["name"] == name and s["texture"]["covered_texels"] > 0
        tex = (tmp_path / f"{mesh}.png")
        assert tex.is_file()


def test_quartersawn_photo_bakes_with_detected_centre(tmp_path):
    p = shared_path("specimens", "mokume_H11_E_quartersawn_face.png")
    s = bake_file(ROOT / "examples" / "box.obj", tmp_path / "q.obj",
                  BakeOptions(specimen=str(p), resolution=32, samples=1, flatten=True))
    assert s["specimen"]["centre_detected"] is True and 0 < s["specimen"]["centre_u"] < 256
