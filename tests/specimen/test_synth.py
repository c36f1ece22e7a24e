"""Tests of the specimen synthesiser (bake.specimen.procedural) and the bundled specimens."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from helpers import psnr, synthesized

from bake.specimen import procedural as synth
from bake.specimen.centreline import detect_centre_u, luminance

SPECIMENS = Path(__file__).resolve().parents[2] / "specimens"
STYLES = sorted(synth.STYLES)


def _read_png(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    data = inp.read_image(0, 0, 0, spec.nchannels, "uint8")
    inp.close()
    return np.asarray(data).reshape(spec.height, spec.width, spec.nchannels)


def _band_spectrum(rows: np.ndarray, nfft: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Average power spectrum of high-passed, windowed row segments; (frequencies in 1/px, power)."""
    rows = rows - rows.mean(axis=1, keepdims=True)
    rows = rows * np.hanning(rows.shape[1])
    p = (np.abs(np.fft.rfft(rows, nfft, axis=1)) ** 2).mean(axis=0)
    f = np.fft.rfftfreq(nfft)
    return f, p


# --------------------------------------------------------------------------- basics


@pytest.mark.parametrize("style", STYLES)
def test_shape_dtype_range(style):
    img = synthesized(style, 1)
    assert img.shape == (512, 256, 3)
    assert img.dtype == np.float32
    assert np.isfinite(img).all()
    assert img.min() >= 0.0 and img.max() <= 1.0
    # a photo of wood, not a flat colour and not clipped everywhere
    assert 0.02 < luminance(img).std() < 0.3
    assert np.mean(img >= 1.0) < 0.01


def test_styles_have_descriptions():
    assert len(synth.STYLES) >= 4
    for name in ("pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"):
        assert isinstance(synth.STYLES[name], str) and synth.STYLES[name].strip()


def test_unknown_style_rejected():
    with pytest.raises(ValueError, match="unknown style"):
        synth.synthesize("balsa_made_up", 1, 64, 64)


@pytest.mark.parametrize("style", STYLES)
def test_determinism(style):
    a = synth.synthesize(style, 7, 128, 256)
    b = synth.synthesize(style, 7, 128, 256)
    c = synth.synthesize(style, 8, 128, 256)
    assert a.tobytes() == b.tobytes()
    assert synth.to_uint8(a).tobytes() == synth.to_uint8(b).tobytes()
    assert np.mean(np.abs(a - c)) > 0.005


def test_png_roundtrip_and_atomic(tmp_path):
    img = synthesized("pine_straight", 1)
    out = tmp_path / "x.png"
    synth.write_png(out, img)
    first = out.read_bytes()
    synth.write_png(out, img)  # overwriting goes through a temporary file + os.replace
    assert out.read_bytes() == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]  # no temporary left behind
    back = _read_png(out)
    assert back.shape == (512, 256, 3)
    assert np.array_equal(back, synth.to_uint8(img))


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("centre", [128.0, 102.5, 171.0])
def test_mirror_symmetry(style, centre):
    """Column i mirrors column j where (i + 0.5) + (j + 0.5) = 2 * centre."""
    img = synthesized(style, 3, c=centre)
    w = img.shape[1]
    i = np.arange(w)
    j = (2 * centre - 1 - i).astype(int)
    ok = (j >= 0) & (j < w)
    assert ok.sum() > 0.5 * w
    assert psnr(img[:, i[ok]], img[:, j[ok]]) > 60.0
    # and the image is NOT mirrored about some other axis (the test can fail)
    j2 = j + 6
    ok2 = (j2 >= 0) & (j2 < w)
    assert psnr(img[:, i[ok2]], img[:, j2[ok2]]) < 35.0


@pytest.mark.parametrize("style", STYLES)
def test_fractional_centre_detected(style):
    centre = 0.4 * 256 + 0.3
    cu, conf = detect_centre_u(synthesized(style, 1, c=centre))
    assert abs(cu - centre) < 0.5
    assert conf > 0.6


def test_mean_column_profile_has_dominant_ring_frequency():
    """Straight pine: the column profile averaged over v shows the rings as one dominant period."""
    img = synthesized("pine_straight", 1, 512, 1024)
    prof = luminance(img).mean(axis=0)
    half = prof[256 + 4 :]  # pith to rim, right half
    f, p = _band_spectrum(half[None, :])
    band = (f > 1 / 80) & (f < 1 / 4)
    peak = p[band].max()
    assert peak > 10.0 * np.median(p[band])
    period = 1.0 / f[band][np.argmax(p[band])]
    assert 8.0 < period < 40.0  # ring widths of the pine style at 512 px width are 6-17 px


@pytest.mark.parametrize("style", STYLES)
def test_ring_spacing_wider_near_pith(style):
    """Dominant ring period in the inner third of the radius exceeds the one in the outer third."""
    w, h = 512, 1024
    y = luminance(synthesized(style, 2, w, h))
    right = y[:, w // 2 :]
    rim = right.shape[1]
    inner = right[:, 4 : rim // 3]
    outer = right[:, 2 * rim // 3 :]
    periods = []
    for seg in (inner, outer):
        # drop the slow heartwood/sapwood change, keep the rings
        seg = seg - ndimage.gaussian_filter1d(seg, 10.0, axis=1, mode="reflect")
        # row bands of 4 rows, power spectra averaged incoherently (robust to ring waviness)
        bands = seg[: (seg.shape[0] // 4) * 4].reshape(-1, 4, seg.shape[1]).mean(axis=1)
        f, p = _band_spectrum(bands, 2048)
        band = (f > 1 / 60) & (f < 1 / 3)
        periods.append(1.0 / f[band][np.argmax(p[band])])
    assert periods[0] > 1.15 * periods[1], periods


@pytest.mark.parametrize("style", STYLES)
def test_ring_boundaries_growth_series(style):
    b = synth.ring_boundaries(style, 5, 512.0)
    widths = np.diff(b)
    assert b[0] == 0.0 and np.all(widths > 0) and b[-1] > 512.0
    n = np.searchsorted(b, 512.0)
    assert widths[:5].mean() > 1.3 * widths[n - 8 : n].mean()
    # a climate random walk, not a smooth trend: neighbouring widths vary
    resid = widths[1:n] / widths[: n - 1]
    assert np.std(np.log(resid)) > 0.03


def test_latewood_profile_sharp_boundary():
    """Across each ring the wood darkens gradually (earlywood -> latewood) and brightens sharply."""
    img = synthesized("pine_straight", 1, 512, 1024)
    y = luminance(img)[:, 256:].mean(axis=0)  # straight pine: rows agree
    d = np.diff(y)
    # the largest brightening steps (next year's earlywood) are larger than the largest darkenings
    k = 8
    up = np.sort(d)[-k:].mean()
    down = -np.sort(d)[:k].mean()
    assert up > 1.3 * down, (up, down)


@pytest.mark.parametrize("style", STYLES)
def test_heartwood_differs_from_sapwood(style):
    img = synthesized(style, 1, 512, 1024)
    w = img.shape[1]
    r = np.abs(np.arange(w) + 0.5 - w / 2)
    rim = r.max()
    heart = img[:, (r > 0.1 * rim) & (r < 0.35 * rim)].reshape(-1, 3).mean(axis=0)
    sap = img[:, r > 0.9 * rim].reshape(-1, 3).mean(axis=0)
    lum = np.array([0.2126, 0.7152, 0.0722])
    assert heart @ lum < sap @ lum - 0.03
    assert np.linalg.norm(heart - sap) > 0.05


def test_streaks_elongated_along_trunk():
    """Fine texture correlates much further along v than along u."""
    y = luminance(synthesized("ash_dense", 1, 512, 1024))
    hp = y - np.mean(y, axis=0, keepdims=True)

    def corr(a, b):
        a = a.ravel() - a.mean()
        b = b.ravel() - b.mean()
        return float(a @ b / np.sqrt((a @ a) * (b @ b)))

    along_v = corr(hp[:-3, :], hp[3:, :])
    along_u = corr(hp[:, :-3], hp[:, 3:])
    assert along_v > along_u + 0.2


def test_rings_wave_along_trunk():
    """Ring radius is a smooth function of v: the ring pattern at the rim shifts between rows."""
    y = luminance(synthesized("oak_twisted", 1, 512, 1024))
    top, bottom = y[:40, 400:].mean(axis=0), y[-40:, 400:].mean(axis=0)
    assert np.corrcoef(top, bottom)[0, 1] < 0.9
    # but neighbouring rows agree (smooth)
    assert np.corrcoef(y[500, 400:], y[501, 400:])[0, 1] > 0.8


def test_knots_present_in_walnut():
    """Knots are dark ellipses at the listed places, on both sides of the centre line."""
    w, h = 512, 1024
    y = luminance(synthesized("walnut_knotty", 1, w, h))
    knots = synth.knot_positions("walnut_knotty", 1, w, h)
    assert len(knots) >= 3
    assert synth.knot_positions("pine_straight", 1, w, h) == []
    vv, uu = np.mgrid[0:h, 0:w] + 0.5
    for kr, kv, a, b in knots:
        for ku in (w / 2 - kr, w / 2 + kr):
            q = np.sqrt(((uu - ku) / a) ** 2 + ((vv - kv) / b) ** 2)
            inside = y[q < 0.6].mean()
            around = y[(q > 1.6) & (q < 2.6)].mean()
            assert inside < 0.75 * around, (kr, kv, inside, around)


# --------------------------------------------------------------------------- catalogue


def test_catalog_consistent_with_files():
    cat = json.loads((SPECIMENS / "catalog.json").read_text())
    assert isinstance(cat, list) and len(cat) >= 4
    assert cat[0]["name"] == "pine_straight" and cat[0]["file"] == "pine_straight.png"
    names = [e["name"] for e in cat]
    assert len(set(names)) == len(names)
    total = 0
    for e in cat:
        assert set(e) >= {"name", "file", "label", "kind", "centre_u", "width_m", "description"}
        assert e["kind"] == "radial"
        assert 0.4 <= e["width_m"] <= 0.8
        path = SPECIMENS / e["file"]
        assert path.is_file()
        total += path.stat().st_size
        px = _read_png(path)
        assert px.shape == (2048, 1024, 3) and px.dtype == np.uint8
        assert 0.0 < e["centre_u"] < px.shape[1]
        cu, conf = detect_centre_u(px[::4].astype(np.float32) / 255.0)
        assert abs(cu - e["centre_u"]) < 2.0 and conf > 0.5
    assert total < 12e6


def test_bundled_default_matches_generator():
    entry = next(e for e in synth.BUNDLED if e["name"] == "pine_straight")
    img = synth.synthesize(entry["style"], entry["seed"], 1024, 2048, 512.0)
    assert np.array_equal(_read_png(SPECIMENS / "pine_straight.png"), synth.to_uint8(img))


def test_generate_bundled_small(tmp_path):
    cat = synth.generate_bundled(tmp_path, width=128, height=256)
    disk = json.loads((tmp_path / "catalog.json").read_text())
    assert disk == cat
    assert [e["name"] for e in cat] == [e["name"] for e in synth.BUNDLED]
    for e in cat:
        px = _read_png(tmp_path / e["file"])
        assert px.shape == (256, 128, 3)
        assert e["centre_u"] == 64.0
