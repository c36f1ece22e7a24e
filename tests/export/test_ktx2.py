"""KTX2 textures (bake.export.ktx2): files read back by the KTX2 specification (header, level index,
data format descriptor) and decoded by an independent transcoder (the one three.js ships), against the
image that was encoded: the full mip chain, ETC1S in sRGB with mips averaged in linear light, UASTC
in linear with Zstandard, GPU sizes, the quality options, and the refusals."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import external as ext
from helpers import ROOT, psnr

from bake.colour import linear_to_srgb, srgb_to_linear
from bake.errors import UsageError
from bake.export import ktx2 as ktx2_mod
from bake.options import BakeOptions
from bake.pipeline import bake_file

def _source(h: int = 128, w: int = 256) -> np.ndarray:
    """Rings on a smooth ramp (the kind of content a wood bake is), with a one-texel black / white
    checker in its left quarter: where averaging in linear light and in sRGB values differ most."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    r = np.hypot(x - w * 0.6, y - h * 0.4)
    img = np.stack([0.55 + 0.3 * np.sin(r / 5.0), 0.35 + 0.2 * np.sin(r / 5.0 + 0.5), 0.2 + 0.05 * x / w], -1)
    img = np.round(np.clip(img, 0, 1) * 255)
    checker = ((x + y) % 2 == 0)[..., None] * 255.0
    img[:, : w // 4] = checker[:, : w // 4]
    return img.astype(np.uint8)


@pytest.fixture(scope="module")
def encoded(tmp_path_factory):
    """The source encoded as colour and as data, decoded back: {kind: (header, info, levels)}."""
    ext.require_node_packages("three")
    tmp = tmp_path_factory.mktemp("ktx2")
    src = _source()
    files = ktx2_mod.encode_ktx2([(src, "colour"), (src, "data")])
    out = {}
    for kind, data in zip(("colour", "data"), files):
        path = tmp / f"{kind}.ktx2"
        path.write_bytes(data)
        info, levels = ext.decode_ktx2(path, tmp)
        out[kind] = (ext.ktx2_header(data), info, levels)
    return src, out


def test_full_mip_chain_codecs_and_transfer_functions(encoded):
    src, out = encoded
    h, w = src.shape[:2]
    for kind, model, scheme, transfer in (("colour", "etc1s", "basislz", "srgb"), ("data", "uastc", "zstd", "linear")):
        head, info, levels = out[kind]
        assert head["vkFormat"] == 0 and (head["width"], head["height"]) == (w, h), head   # Basis: VK_FORMAT_UNDEFINED
        assert head["levels"] == int(np.log2(max(w, h))) + 1 == len(levels), head           # down to 1x1
        assert [tuple(s) for s in info["sizes"]] == [(max(1, w >> i), max(1, h >> i)) for i in range(head["levels"])]
        assert (head["model"], head["scheme"], head["transfer"]) == (model, scheme, transfer), head
        assert info["uastc"] == (model == "uastc")
        # level 0 against the encoded image, away from the checker (no block codec keeps a 1-texel checker)
        got = levels[0][:, w // 4 + 4:, :3]
        want = src[:, w // 4 + 4:]
        # measured: ETC1S 31.6 (quality 128), UASTC 48.9 dB (level 0)
        assert psnr(got, want, peak=255) >= (29.0 if kind == "colour" else 42.0), (kind, psnr(got, want, peak=255))


def test_colour_mips_average_in_linear_light_and_data_as_numbers(encoded):
    """Level 2 of the checker: the colour's mip is the mean of black and white in linear light (sRGB 188),
    the data's the mean of the numbers (128)."""
    src, out = encoded
    w = src.shape[1]
    for kind, want in (("colour", float(linear_to_srgb(np.array(0.5)) * 255)), ("data", 127.5)):
        level2 = out[kind][2][2][2:-2, 2: w // 16 - 2, :3].astype(float)   # the checker's interior, 4x smaller
        assert abs(level2.mean() - want) < 8.0, (kind, level2.mean(), want)
    assert abs(srgb_to_linear(np.array(188 / 255)) - 0.5) < 0.01   # the 188 above is the linear-light mean


def test_gpu_memory_is_a_quarter_of_rgba8_or_less(encoded):
    """What the transcoder makes for the GPU, every level: UASTC -> BC7 / ASTC 4x4 (1 byte a texel),
    ETC1S -> BC1 / ETC1 (half a byte), against RGBA8 (4 bytes)."""
    _, out = encoded
    colour, data = out["colour"][1]["gpu_bytes"], out["data"][1]["gpu_bytes"]
    # (the 2x2 and 1x1 levels fill a whole 4x4 block: + 0.05 % on this 256 x 128 image, less on larger ones)
    assert max(data["bc7"], data["astc4x4"]) <= 0.2505 * data["rgba8"], data
    assert max(colour["bc1"], colour["etc1"]) <= 0.1253 * colour["rgba8"], colour


def test_quality_and_level_trade_size_for_fidelity(tmp_path):
    ext.require_node_packages("three")
    src = _source(64, 128)
    (lo_q,), (hi_q,) = (ktx2_mod.encode_ktx2([(src, "colour")], quality=q) for q in (16, 255))
    (lvl0,), (lvl3,) = (ktx2_mod.encode_ktx2([(src, "data")], level=lv) for lv in (0, 3))

    def fidelity(data: bytes, name: str) -> float:
        path = tmp_path / f"{name}.ktx2"
        path.write_bytes(data)
        return psnr(ext.decode_ktx2(path, tmp_path)[1][0][:, 36:, :3], src[:, 36:], peak=255)

    assert len(hi_q) > len(lo_q) and fidelity(hi_q, "hi") > fidelity(lo_q, "lo")
    assert ext.ktx2_header(lvl0)["model"] == ext.ktx2_header(lvl3)["model"] == "uastc"
    assert fidelity(lvl3, "l3") >= fidelity(lvl0, "l0")
    (c0,), (c4,) = (ktx2_mod.encode_ktx2([(src, "colour")], compression=c) for c in (0, 4))
    assert c0 != c4 and min(fidelity(c0, "c0"), fidelity(c4, "c4")) >= 28.0


def test_ktx2_options_reach_the_encoder(tmp_path):
    """`woodbake --ktx2-quality/--ktx2-level/--ktx2-compression`: each changes the KTX2 it governs (and only it)."""
    from bake.mesh.gltf import read_doc

    def images(name, *args):
        out = tmp_path / f"{name}.glb"
        proc = subprocess.run([sys.executable, "-m", "bake", str(ROOT / "examples" / "box.obj"), "-o", str(out), "-r", "64",
                               "--samples", "1", "--texture-format", "ktx2", "-q", *args], capture_output=True, text=True,
                              timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        doc, binary = read_doc(out)
        views = [doc["bufferViews"][im["bufferView"]] for im in doc["images"] if im["mimeType"] == "image/ktx2"]
        return [bytes(binary[v["byteOffset"]:v["byteOffset"] + v["byteLength"]]) for v in views]

    base = images("default")
    for args, changed in ((["--ktx2-quality", "255"], {0}), (["--ktx2-compression", "4"], {0}), (["--ktx2-level", "3"], {1, 2})):
        got = images(args[0][2:], *args)
        assert {i for i in range(3) if got[i] != base[i]} == changed, args


def test_sizes_the_encoder_cannot_take_are_refused_in_one_line():
    for w, h in ((102, 102), (4096, 4096), (2050, 2048)):
        with pytest.raises(UsageError) as e:
            ktx2_mod.check_size(w, h)
        assert "\n" not in str(e.value) and f"{w}x{h}" in str(e.value)
    ktx2_mod.check_size(2048, 2048)
    ktx2_mod.check_size(3456, 3456)                       # a multiple of 4 under 12 megapixels
    with pytest.raises(UsageError, match="multiples of 4"):
        BakeOptions(texture_format="ktx2", resolution=102).validate()
    with pytest.raises(UsageError, match="--ktx2-quality 0"):
        BakeOptions(texture_format="ktx2", ktx2_quality=0).validate()
    with pytest.raises(UsageError, match="--ktx2-level 5"):
        BakeOptions(ktx2_level=5).validate()


@pytest.mark.parametrize("args", [["-o", "{out}/box.obj"], ["-r", "4096", "-o", "{out}/box.glb"],
                                  ["-r", "102", "-o", "{out}/box.glb"], ["--ktx2-compression", "7", "-o", "{out}/b.glb"]])
def test_impossible_ktx2_bakes_are_one_line_before_any_work(tmp_path, args):
    args = [a.format(out=tmp_path) for a in args]
    proc = subprocess.run([sys.executable, "-m", "bake", str(ROOT / "examples" / "box.obj"), "--texture-format", "ktx2",
                           *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_no_node_is_one_line_naming_the_install(tmp_path, monkeypatch):
    monkeypatch.setattr(ktx2_mod, "_node_candidates", lambda: [str(tmp_path / "no-node")])
    ktx2_mod.node_executable.cache_clear()
    try:
        with pytest.raises(UsageError) as e:
            bake_file(ROOT / "examples" / "box.obj", tmp_path / "box.glb", BakeOptions(resolution=64, samples=1,
                                                                                         texture_format="ktx2"))
    finally:
        ktx2_mod.node_executable.cache_clear()
    assert "woodbake[ktx2]" in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "box.glb").exists()
