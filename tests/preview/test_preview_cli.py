"""The preview in the CLI: `woodbake MESH --preview FILE.png` and `woodbake preview ASSET -o FILE.png`.

The renders are checked, not just their existence: the object covers a sensible share of the
image near its centre, and its colours come from the baked texture (wood hues; and swapping the
texture's red and blue channels swaps them in the render, pixel for pixel, since the Phong
lighting is the same scalar on every channel plus a white highlight).
Bakes are tiny (128 texels, 1 sample) to keep the file fast.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil

import numpy as np
import pytest
from PIL import Image

from helpers import ROOT, hue_chroma, linear8, preview_mask

from bake.app.cli import main

BOX = ROOT / "examples" / "box.obj"
SPHERE = ROOT / "examples" / "sphere.obj"
FAST = ["-r", "128", "--samples", "1", "-q"]


def run(capsys, *args) -> tuple[int, str, str]:
    """woodbake ARGS as the console entry runs it: (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def load(path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).copy()


def assert_framed(img: np.ndarray, lo: float = 0.12, hi: float = 0.85) -> np.ndarray:
    """The object covers a sensible share of the image, centred, and never touches its border."""
    mask = preview_mask(img)
    share = mask.mean()
    assert lo < share < hi, share
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    assert abs((xs.min() + xs.max()) / 2 - w / 2) < 0.12 * w, (xs.min(), xs.max())
    assert abs((ys.min() + ys.max()) / 2 - h / 2) < 0.12 * h, (ys.min(), ys.max())
    assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    return mask


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """The box baked to OBJ with --preview (one bake for the whole file), and its JSON summary."""
    root = tmp_path_factory.mktemp("preview_cli")
    obj, png = root / "box.obj", root / "box_preview.png"
    buf = io.StringIO()
    with pytest.raises(SystemExit) as exc, contextlib.redirect_stdout(buf):
        main([str(BOX), "-o", str(obj), "--preview", str(png), "--json", *FAST])
    assert exc.value.code == 0
    return {"root": root, "obj": obj, "png": png, "summary": json.loads(buf.getvalue())}


def test_bake_preview_is_written_and_listed(baked):
    outputs = baked["summary"]["outputs"]
    root = baked["root"]
    assert outputs[-1] == str(baked["png"])
    assert set(outputs[:3]) == {str(root / "box.obj"), str(root / "box.mtl"), str(root / "box.png")}
    assert load(baked["png"]).shape == (800, 800, 3)


def test_bake_preview_frames_the_object(baked):
    assert_framed(load(baked["png"]))


def test_bake_preview_colours_come_from_the_texture(baked):
    img = load(baked["png"])
    mask = preview_mask(img)
    tex = load(baked["obj"].with_suffix(".png"))
    # Wood hues: lighting scales a colour and adds white, which keeps its hue, so each object
    # pixel's hue (linear light) lies in the texture's hue range.
    th, _ = hue_chroma(linear8(tex.reshape(-1, 3)))
    lo, hi = np.percentile(th, [0.5, 99.5])
    px = linear8(img[mask])
    chroma = px.max(axis=1) - px.min(axis=1)
    ph, _ = hue_chroma(px[chroma > 0.01])
    assert len(ph) > 0.9 * mask.sum()             # coloured, not grey (an untextured render is grey)
    inside = (ph >= lo - 3) & (ph <= hi + 3)
    assert inside.mean() > 0.98, (lo, hi, np.percentile(ph, [1, 50, 99]))


def test_preview_follows_the_texture_channel_swap(baked, capsys, tmp_path):
    """Swap red and blue in the OBJ's texture: `woodbake preview` swaps them in the render."""
    for suffix in (".obj", ".mtl", ".png"):
        shutil.copy(baked["obj"].with_suffix(suffix), tmp_path / f"box{suffix}")
    tex = load(tmp_path / "box.png")
    Image.fromarray(np.ascontiguousarray(tex[..., ::-1])).save(tmp_path / "box.png")
    ref_png, swap_png = tmp_path / "ref.png", tmp_path / "swap.png"
    assert run(capsys, "preview", baked["obj"], "-o", ref_png, "--size", "200")[0] == 0
    code, _, err = run(capsys, "preview", tmp_path / "box.obj", "-o", swap_png, "--size", "200")
    assert code == 0 and f"wrote {swap_png}" in err
    ref, swap = load(ref_png).astype(int), load(swap_png).astype(int)
    mask = assert_framed(ref)
    assert np.abs(swap[mask] - ref[mask][:, ::-1]).max() <= 1
    assert np.abs(swap[mask] - ref[mask]).max() > 40    # the swap is visible: wood is orange, not grey


def test_preview_subcommand_glb_turntable(capsys, tmp_path):
    glb = tmp_path / "sphere.glb"
    code, _, err = run(capsys, SPHERE, "-o", glb, *FAST)
    assert code == 0, err
    sheet_png = tmp_path / "sheet.png"
    code, _, err = run(capsys, "preview", glb, "-o", sheet_png, "--size", "96", "--turntable", "4")
    assert code == 0, err
    sheet = load(sheet_png)
    assert sheet.shape == (192, 192, 3)                  # 2 x 2 views of 96 px
    for r in range(2):
        for c in range(2):
            assert_framed(sheet[r * 96:(r + 1) * 96, c * 96:(c + 1) * 96], lo=0.3)
    # the default output name, in the current folder
    code, _, _ = run(capsys, "preview", glb, "-o", tmp_path, "--size", "64", "-q")
    assert code == 0 and load(tmp_path / "sphere_preview.png").shape == (64, 64, 3)


def test_preview_errors_are_one_line(baked, capsys, tmp_path):
    texture = baked["obj"].with_suffix(".png")
    before = texture.read_bytes()
    code, _, err = run(capsys, "preview", baked["obj"], "-o", texture)     # would overwrite the texture
    assert code == 2 and err.startswith("woodbake: error:") and len(err.strip().splitlines()) == 1
    assert texture.read_bytes() == before
    normal = baked["obj"].with_name(baked["obj"].stem + "_normal.png")   # nor the OBJ's map images
    assert normal.is_file()
    before = normal.read_bytes()
    code, _, err = run(capsys, "preview", baked["obj"], "-o", normal)
    assert code == 2 and "would overwrite" in err and normal.read_bytes() == before
    code, _, err = run(capsys, "preview", tmp_path / "missing.glb", "-o", tmp_path / "m.png")
    assert code == 1 and "no such file" in err
    code, _, err = run(capsys, "preview", baked["obj"], "-o", tmp_path / "x.jpg")
    assert code == 2 and ".png" in err
    code, _, err = run(capsys, "preview", baked["obj"], "--size", "4")
    assert code == 2 and "--size" in err
    code, _, err = run(capsys, "preview", BOX.with_suffix(".ply"), "-o", tmp_path / "p.png")
    assert code == 2


def test_bake_preview_is_checked_before_baking(capsys, tmp_path):
    obj = tmp_path / "out.obj"
    # --preview onto the OBJ's own texture: refused before any work, nothing written
    code, _, err = run(capsys, BOX, "-o", obj, "--preview", tmp_path / "out.png", *FAST)
    assert code == 2 and "overwrite" in err and not obj.exists()
    code, _, err = run(capsys, BOX, "-o", obj, "--preview", tmp_path / "nowhere" / "p.png", *FAST)
    assert code != 0 and "does not exist" in err and not obj.exists()
    code, _, err = run(capsys, BOX, SPHERE, "-o", tmp_path, "--preview", tmp_path / "p.png", *FAST)
    assert code == 2 and "folder" in err and not any(tmp_path.glob("*_wood.glb"))
