"""An end-grain disc photo given without --specimen-kind is recognised and used as a disc; a radial
specimen never is (the bundled four, the shared radial and board photos)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bake.specimen import disc, image
from bake.specimen import library as sp
from bake.pipeline import bake_file
from bake.options import BakeOptions
from helpers import ROOT, shared_path, write_png
from test_disc import PITHS, synthetic_disc

SHARED_NOT_DISCS = ["mokume_H11_E_quartersawn_face.png", "polyhaven_rosewood_veneer1_diff_1k.jpg",
                    "threejs_hardwood2_diffuse_flatsawn_planks.jpg"]
BUNDLED = ["pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"]
FAST = dict(resolution=32, samples=1, padding=2, filter="none")


def _linear(path):
    return image.to_linear(*image.read_image(path))


def test_generated_disc_is_recognised():
    pith = (171.0, 150.0)
    ev = disc.recognise_disc(synthetic_disc(pith=pith))
    assert ev.is_disc and ev.closure > 0.9 and ev.anisotropy < 0.1, ev
    assert math.hypot(ev.pith[0] - pith[0], ev.pith[1] - pith[1]) < 8.0, ev.pith


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_radial_specimens_are_not_discs(name):
    ev = disc.recognise_disc(_linear(sp.resolve(name)["path"]))
    assert not ev.is_disc, ev


@pytest.mark.parametrize("name", SHARED_NOT_DISCS)
def test_shared_radial_and_board_photos_are_not_discs(name):
    ev = disc.recognise_disc(_linear(shared_path("specimens", name)))
    assert not ev.is_disc, ev


@pytest.mark.parametrize("name", list(PITHS))
def test_shared_disc_photos_are_recognised(name):
    ev = disc.recognise_disc(_linear(shared_path("specimens", name)))
    assert ev.is_disc, ev
    gx, gy = PITHS[name]
    assert math.hypot(ev.pith[0] - gx, ev.pith[1] - gy) < 15.0, ev.pith


def test_generated_disc_photo_bakes_as_disc(tmp_path):
    img = write_png(tmp_path / "disc.png", synthetic_disc())
    s = bake_file(ROOT / "examples" / "torus.obj", tmp_path / "d.glb", BakeOptions(specimen=str(img), **FAST))
    sd = s["specimen"]
    assert sd["kind"] == "disc" and sd["kind_source"] == "detected" and sd["pith_detected"], sd
    assert sd["disc_evidence"]["is_disc"]
    assert any("looks like an end-grain disc" in n and "--specimen-kind radial" in n for n in s["notes"]), s["notes"]
    r = bake_file(ROOT / "examples" / "torus.obj", tmp_path / "r.glb",
                  BakeOptions(specimen=str(img), specimen_kind="radial", **FAST))
    assert r["specimen"]["kind"] == "radial" and r["specimen"]["kind_source"] == "option"
    assert "disc_evidence" not in r["specimen"] and not any("disc" in n for n in r["notes"])


def test_bundled_specimen_keeps_its_catalogue_kind(tmp_path):
    s = bake_file(ROOT / "examples" / "box.obj", tmp_path / "b.glb", BakeOptions(**FAST))
    assert s["specimen"]["kind"] == "radial" and s["specimen"]["kind_source"] == "catalogue"


def test_disc_photo_says_so_once_on_stderr(tmp_path, capsys):
    from bake.app.cli import main

    photo = shared_path("specimens", "douglasfir_C08d_crosssection.jpeg")
    mesh = ROOT / "examples" / "torus.obj"
    args = [str(mesh), "-s", str(photo), "-r", "32", "--samples", "1", "--padding", "2", "--filter", "none"]
    with pytest.raises(SystemExit) as exc:
        main([*args, "-o", str(tmp_path / "a.glb")])
    assert exc.value.code == 0
    notes = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("woodbake: note:")]
    assert len(notes) == 1 and "looks like an end-grain disc" in notes[0] and "--specimen-kind radial" in notes[0], notes
    assert "(972, 846)" in notes[0] or "pith at (" in notes[0]
    with pytest.raises(SystemExit) as exc:
        main([*args, "-o", str(tmp_path / "b.glb"), "-q"])
    assert exc.value.code == 0
    assert "note" not in capsys.readouterr().err
    s = bake_file(mesh, tmp_path / "c.glb", BakeOptions(specimen=str(photo), **FAST))
    assert s["specimen"]["kind"] == "disc" and s["specimen"]["kind_source"] == "detected"
    gx, gy = PITHS["douglasfir_C08d_crosssection.jpeg"]
    assert math.hypot(s["specimen"]["pith"][0] - gx, s["specimen"]["pith"][1] - gy) < 15.0


def test_disc_evidence_is_remembered_by_content(tmp_path, monkeypatch):
    """recognise_disc runs on every specimen whose kind nobody named (0.2-0.3 s): its evidence is kept
    per file content (bake.specimen.library._recognise_disc), equal to a fresh recognition; a damaged
    entry or other bytes are recognised anew."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    photo = write_png(tmp_path / "disc.png", synthetic_disc(pith=(171.0, 150.0)))
    want = disc.recognise_disc(_linear(str(photo)))
    first = sp._recognise_disc(str(photo), _linear(str(photo)), False)
    files = list((tmp_path / "cache" / "woodbake" / "discs").glob("*.json"))
    assert len(files) == 1 and first == want and want.is_disc
    calls = []
    monkeypatch.setattr(disc, "recognise_disc", lambda lin: calls.append(1) or disc.DiscEvidence(False, 1.0))
    again = sp._recognise_disc(str(photo), _linear(str(photo)), False)
    assert calls == [] and again == want and isinstance(again.pith, tuple), again
    assert sp.load(str(photo)).kind == "disc" and calls == []
    files[0].write_text("{not json")
    assert not sp._recognise_disc(str(photo), _linear(str(photo)), False).is_disc and len(calls) == 1
    assert sp._recognise_disc(str(photo), _linear(str(photo)), True) == disc.DiscEvidence(False, 1.0)   # flatten: another key
    assert len(calls) == 2
