"""A photo's detected centre line is remembered between runs, per file content, and never trusted blindly."""

from __future__ import annotations

import numpy as np
from PIL import Image

from bake.specimen import library as sp
from bake.specimen import procedural as synth


def _shifted_rings(path, centre=70.3, w=192, h=256):
    """A generated log (bake.specimen.procedural) whose centre line is at `centre` px, as an sRGB PNG."""
    img = synth.synthesize("pine_straight", 1, w, h, centre)
    Image.fromarray((np.clip(img, 0, 1) * 255).round().astype(np.uint8)).save(path)
    return path


def test_detected_centre_is_cached_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    photo = _shifted_rings(tmp_path / "log.png")
    first = sp.load(str(photo))
    assert first.centre_detected and abs(first.uc - 70.3) < 1.0, first.uc
    files = list((tmp_path / "cache" / "woodbake" / "centres").glob("*.json"))
    assert len(files) == 1
    calls = []
    monkeypatch.setattr("bake.specimen.library.detect_centre_u", lambda *a: calls.append(a) or (1.0, 0.0))
    again = sp.load(str(photo))
    assert calls == [] and again.uc == first.uc and again.centre_confidence == first.centre_confidence
    files[0].write_text("{not json")                      # a damaged entry is detected again
    third = sp.load(str(photo))
    assert len(calls) == 1 and third.uc == 1.0
    _shifted_rings(photo, centre=110.0)                    # other bytes: another key, detected anew
    moved = sp.load(str(photo))
    assert len(calls) == 2 and moved.uc == 1.0


def test_unwritable_cache_still_detects(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))    # a file where the folder would go
    spec = sp.load(str(_shifted_rings(tmp_path / "log.png")))
    assert abs(spec.uc - 70.3) < 1.0
