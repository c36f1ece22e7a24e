"""The bad-input corpus: every broken mesh, specimen, option and output the tests can make.

Each case runs the real CLI in a subprocess and must give ONE line on stderr saying what is
wrong and what to do, a non-zero exit (2 for usage errors), no traceback, and leave no output
file behind (no temporary `.part` file either). A few inputs that look odd but are valid
(16-bit, greyscale, alpha specimens) must bake.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
FAST = ["-r", "64", "--samples", "1", "--padding", "2"]

CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1)) + (
    "f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n")


def run_cli(*args, cwd=None, timeout=240):
    env = dict(os.environ)
    env.pop("WOODBAKE_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "bake.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=timeout)


def leftovers(folder: Path, keep=()) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep and
                  (p.suffix in (".glb", ".gltf", ".mtl", ".png", ".part") or ".part" in p.name) and
                  p.name not in ("spec.png",))


def assert_one_line_error(proc, code=None, contains=()):
    err = proc.stderr.strip()
    lines = err.splitlines()
    assert proc.returncode != 0, (proc.returncode, proc.stderr)
    if code is not None:
        assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith("woodbake: error: "), line
    assert ":" in line[len("woodbake: error: "):] or "use" in line or "(see woodbake --help)" in line, line
    for c in contains:
        assert c.lower() in line.lower(), (c, line)
    assert proc.stdout.strip() == "", proc.stdout
    return line


# ---------------------------------------------------------------- generated broken meshes

def _write(path: Path, data) -> Path:
    if isinstance(data, str):
        path.write_text(data)
    else:
        path.write_bytes(data)
    return path


def _glb_bytes() -> bytes:
    return trimesh.exchange.gltf.export_glb(trimesh.creation.box())


def _stl_bytes() -> bytes:
    return trimesh.exchange.stl.export_stl(trimesh.creation.box())


def _ply_ascii(nv=8, nf=12, faces=None, verts=None):
    m = trimesh.creation.box()
    verts = m.vertices if verts is None else verts
    faces = m.faces if faces is None else faces
    head = (f"ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
            + (f"element face {nf}\nproperty list uchar int vertex_indices\n" if nf is not None else "")
            + "end_header\n")
    body = "".join(f"{x} {y} {z}\n" for x, y, z in verts)
    if nf is not None:
        body += "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)
    return head + body


MESH_CASES = {
    # name: (file name, content maker or None for "do not create", expected words in the line)
    "missing_path": ("nothere.obj", None, ["not found"]),
    "unsupported_type": ("mesh.txt", lambda: CUBE_OBJ, ["unsupported type"]),
    "empty_obj": ("empty.obj", lambda: "", ["empty"]),
    "empty_glb": ("empty.glb", lambda: b"", ["empty"]),
    "obj_only_comments": ("comments.obj", lambda: "# nothing here\n", ["no triangles"]),
    "obj_garbage": ("garbage.obj", lambda: bytes(range(256)) * 8, []),
    "obj_truncated": ("trunc.obj", lambda: CUBE_OBJ[: len(CUBE_OBJ) * 2 // 3] + "f 1 2", []),
    "obj_face_past_vertices": ("past.obj", lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", []),
    "obj_nan": ("nan.obj", lambda: "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", []),
    "obj_inf": ("inf.obj", lambda: "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", []),
    "obj_only_degenerate": ("degen.obj", lambda: "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n",
                            ["degenerate"]),
    "obj_points_only": ("points.obj", lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\n", ["no triangles"]),
    "ply_point_cloud": ("cloud.ply", lambda: _ply_ascii(nf=None), ["no triangles"]),
    "ply_truncated": ("trunc.ply", lambda: _ply_ascii()[:-60], []),
    "ply_bad_header": ("bad.ply", lambda: "ply\nformat ascii 9.9\nelement vertex x\nend_header\n1 2 3\n", []),
    "ply_face_past_vertices": ("past.ply", lambda: _ply_ascii(faces=np.array([[0, 1, 2]] * 11 + [[0, 1, 50]])),
                               []),
    "ply_nan": ("nan.ply", lambda: _ply_ascii(verts=np.where(np.arange(24).reshape(8, 3) == 4, np.nan,
                                                             trimesh.creation.box().vertices)), []),
    "stl_truncated": ("trunc.stl", lambda: _stl_bytes()[:200], []),
    "stl_garbage": ("garbage.stl", lambda: b"solid x\n facet what\n" + bytes(range(200)), []),
    "glb_bad_magic": ("bad.glb", lambda: b"XXXX" + _glb_bytes()[4:], []),
    "glb_truncated": ("trunc.glb", lambda: _glb_bytes()[:300], []),
    "gltf_not_json": ("bad.gltf", lambda: "{ this is not json", []),
}


@pytest.mark.parametrize("case", sorted(MESH_CASES))
def test_bad_mesh(tmp_path, case):
    name, make, words = MESH_CASES[case]
    src = tmp_path / name
    if make is not None:
        _write(src, make())
    out = tmp_path / "out.glb"
    proc = run_cli(src, "-o", out, *FAST)
    line = assert_one_line_error(proc, contains=words)
    assert proc.returncode == 1, line
    assert leftovers(tmp_path) == [] or leftovers(tmp_path) == [name], leftovers(tmp_path)
    assert not out.exists()


def test_mesh_is_a_folder(tmp_path):
    folder = tmp_path / "dir.obj"
    folder.mkdir()
    proc = run_cli(folder, "-o", tmp_path / "out.glb", *FAST)
    line = proc.stderr.strip()
    assert proc.returncode != 0 and "Traceback" not in line and len(line.splitlines()) == 1, proc.stderr
    assert "folder" in line, line
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------- specimens

@pytest.fixture()
def cube(tmp_path) -> Path:
    return _write(tmp_path / "cube.obj", CUBE_OBJ)


def _spec_rgb(h=64, w=64):
    y, x = np.mgrid[0:h, 0:w]
    img = 128 + 100 * np.sin(x / 5.0)[..., None] * np.array([1.0, 0.8, 0.5]) + 0 * y[..., None]
    return img.astype(np.uint8)


SPECIMEN_BAD = {
    "one_pixel": (lambda p: Image.new("RGB", (1, 1), (120, 80, 40)).save(p), "spec.png", ["1x1"]),
    "cmyk_jpeg": (lambda p: Image.fromarray(_spec_rgb()).convert("CMYK").save(p), "spec.jpg", ["cmyk"]),
    "truncated_png": (lambda p: p.write_bytes(_png_bytes()[:120]), "spec.png", []),
    "text_as_png": (lambda p: p.write_text("not an image at all\n"), "spec.png", []),
    "empty_png": (lambda p: p.write_bytes(b""), "spec.png", []),
    "missing_file": (None, "nothere.png", ["not found"]),
}


def _png_bytes() -> bytes:
    import io
    buf = io.BytesIO()
    Image.fromarray(_spec_rgb()).save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize("case", sorted(SPECIMEN_BAD))
def test_bad_specimen(tmp_path, cube, case):
    make, name, words = SPECIMEN_BAD[case]
    spec = tmp_path / name
    if make is not None:
        make(spec)
    out = tmp_path / "out.glb"
    proc = run_cli(cube, "-o", out, "-s", spec, *FAST)
    assert_one_line_error(proc, contains=words)
    assert not out.exists()
    assert [p for p in tmp_path.iterdir() if ".part" in p.name] == []


def test_specimen_folder(tmp_path, cube):
    folder = tmp_path / "specs.png"
    folder.mkdir()
    proc = run_cli(cube, "-o", tmp_path / "out.glb", "-s", folder, *FAST)
    assert_one_line_error(proc, contains=["folder"])


def test_unknown_specimen_name(tmp_path, cube):
    proc = run_cli(cube, "-o", tmp_path / "out.glb", "-s", "no_such_wood", *FAST)
    assert_one_line_error(proc, code=2, contains=["unknown specimen"])


def _write_16bit(p):
    arr = (_spec_rgb().astype(np.uint16) * 257)
    import OpenImageIO as oiio
    out = oiio.ImageOutput.create(str(p))
    out.open(str(p), oiio.ImageSpec(arr.shape[1], arr.shape[0], 3, oiio.UINT16))
    out.write_image(arr)
    out.close()


SPECIMEN_OK = {
    "sixteen_bit": _write_16bit,
    "greyscale": lambda p: Image.fromarray(_spec_rgb()).convert("L").save(p),
    "alpha": lambda p: Image.fromarray(_spec_rgb()).convert("RGBA").save(p),
    "grey_alpha": lambda p: Image.fromarray(_spec_rgb()).convert("LA").save(p),
}


@pytest.mark.parametrize("case", sorted(SPECIMEN_OK))
def test_odd_but_valid_specimen_bakes(tmp_path, cube, case):
    spec = tmp_path / "spec.png"
    SPECIMEN_OK[case](spec)
    out = tmp_path / "out.glb"
    proc = run_cli(cube, "-o", out, "-s", spec, *FAST, "-q")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr
    assert out.is_file() and out.stat().st_size > 0


# ---------------------------------------------------------------- options

OPTION_CASES = {
    "resolution_zero": (["-r", "0"], ["--resolution"]),
    "resolution_negative": (["-r", "-64"], ["--resolution"]),
    "resolution_absurd": (["-r", "1000000000"], ["--resolution"]),
    "resolution_not_a_number": (["-r", "big"], ["resolution"]),
    "samples_zero": (["--samples", "0"], ["--samples"]),
    "samples_negative": (["--samples", "-4"], ["--samples"]),
    "samples_not_square": (["--samples", "5"], ["square"]),
    "samples_absurd": (["--samples", "1000000"], ["--samples"]),
    "mode_unknown": (["--mode", "spiral"], ["--mode"]),
    "perturb_malformed": (["--perturb", "0.1;2.5"], ["--perturb"]),
    "perturb_not_numbers": (["--perturb", "a:b"], ["--perturb"]),
    "perturb_amplitude_too_big": (["--perturb", "1.5:2"], ["--perturb"]),
    "offset_one_number": (["--offset", "0.1"], ["--offset"]),
    "offset_not_numbers": (["--offset", "x,y"], ["--offset"]),
    "offset_three_numbers": (["--offset", "1,2,3"], ["--offset"]),
    "axis_unknown": (["--axis", "w"], ["--axis"]),
    "uv_unknown": (["--uv", "maybe"], ["--uv"]),
    "padding_negative": (["--padding", "-1"], ["--padding"]),
    "unwrap_timeout_zero": (["--unwrap-timeout", "0"], ["--unwrap-timeout"]),
    "tilt_nan": (["--tilt", "nan"], ["--tilt"]),
    "output_unknown_type": (["-o", "{tmp}/out.fbx"], ["unknown type"]),
    "uv_keep_without_uvs": (["--uv", "keep"], ["no uvs"]),
}


class _Proc:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_cli_inprocess(capsys, *args):
    """The same CLI entry (`bake.cli.main`) in this process: for pure option validation, which fails
    before any work, this saves the interpreter start-up of a subprocess per case."""
    import bake.cli as cli

    capsys.readouterr()
    try:
        cli.main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return _Proc(code, out.out, out.err)


def _option_args(tmp_path, case):
    args, words = OPTION_CASES[case]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "-o" not in args:
        args = ["-o", str(tmp_path / "out.glb"), *args]
    if "-r" not in args:
        args += ["-r", "64"]
    if "--samples" not in args:
        args += ["--samples", "1"]
    return args, words


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_bad_option(tmp_path, cube, case, capsys):
    args, words = _option_args(tmp_path, case)
    proc = run_cli_inprocess(capsys, cube, *args)
    assert_one_line_error(proc, code=2, contains=words)
    assert leftovers(tmp_path) == [], leftovers(tmp_path)


@pytest.mark.parametrize("case", ["samples_not_square", "perturb_malformed", "resolution_not_a_number"])
def test_bad_option_subprocess(tmp_path, cube, case):
    """A few option cases through a real subprocess too."""
    args, words = _option_args(tmp_path, case)
    proc = run_cli(cube, *args)
    assert_one_line_error(proc, code=2, contains=words)
    assert leftovers(tmp_path) == [], leftovers(tmp_path)


# ---------------------------------------------------------------- outputs

def test_output_folder_missing(tmp_path, cube):
    proc = run_cli(cube, "-o", tmp_path / "nope" / "out.glb", *FAST)
    assert_one_line_error(proc, code=1, contains=["does not exist"])


def test_output_folder_unwritable(tmp_path, cube):
    if os.geteuid() == 0:
        target = Path("/proc/woodbake-test-out.glb")   # root may write anywhere but here
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        target = ro / "out.glb"
    proc = run_cli(cube, "-o", target, *FAST)
    assert_one_line_error(proc, code=1, contains=["not writable"])
    assert not target.exists()


def test_output_is_the_input(tmp_path):
    src = tmp_path / "m.glb"
    src.write_bytes(_glb_bytes())
    before = src.read_bytes()
    proc = run_cli(src, "-o", src, *FAST)
    assert_one_line_error(proc, code=2, contains=["is the input"])
    assert src.read_bytes() == before


def test_output_obj_texture_would_overwrite_input(tmp_path, cube):
    # out.obj writes out.png: if that is the specimen... and out.mtl; here the mesh itself is cube.obj
    proc = run_cli(cube, "-o", tmp_path / "cube.obj", *FAST)
    assert_one_line_error(proc, code=2, contains=["is the input"])


def test_existing_output_is_replaced_atomically(tmp_path, cube):
    out = tmp_path / "out.glb"
    out.write_bytes(b"old contents")
    proc = run_cli(cube, "-o", out, *FAST, "-q")
    assert proc.returncode == 0, proc.stderr
    data = out.read_bytes()
    assert data[:4] == b"glTF" and struct.unpack("<I", data[8:12])[0] == len(data)
    assert [p.name for p in tmp_path.iterdir() if ".part" in p.name] == []


def test_failed_bake_leaves_existing_output_untouched(tmp_path, cube):
    out = tmp_path / "out.glb"
    out.write_bytes(b"old contents")
    proc = run_cli(cube, "-o", out, "-s", tmp_path / "nothere.png", *FAST)
    assert_one_line_error(proc)
    assert out.read_bytes() == b"old contents"


def test_crash_while_writing_leaves_no_half_file(tmp_path, cube, monkeypatch):
    """An exception in the middle of writing: the old file stays, no temporary file remains."""
    from bake import files

    out = tmp_path / "out.glb"
    out.write_bytes(b"old contents")

    def half_write(target, data):
        with files.atomic_path(target) as tmp:
            Path(tmp).write_bytes(data[: len(data) // 2])
            raise OSError(28, "No space left on device")

    import bake.export as export_mod
    monkeypatch.setattr(export_mod, "write_bytes_atomic", half_write)
    from bake.pipeline import BakeOptions, bake_file
    with pytest.raises(OSError):
        bake_file(cube, out, BakeOptions(resolution=64, samples=1, padding=2))
    assert out.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cube.obj", "out.glb"]


def test_resolution_beyond_memory_is_refused_before_work(tmp_path, cube, monkeypatch, capsys):
    """A resolution whose buffers would not fit in memory stops before loading anything."""
    import bake.cli as cli
    import bake.mesh as mesh_mod
    import bake.pipeline as pipeline

    monkeypatch.setattr(pipeline, "_available_memory", lambda: 64 * 2**20)   # 64 MiB free

    def no_load(*a, **k):
        raise AssertionError("the mesh was loaded although the resolution cannot fit")

    monkeypatch.setattr(mesh_mod, "load", no_load)
    with pytest.raises(SystemExit) as exc:
        cli.main([str(cube), "-o", str(tmp_path / "out.glb"), "-r", "8192", "--samples", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resolution 8192 needs about" in err[0] and "smaller --resolution" in err[0], err
    assert not (tmp_path / "out.glb").exists()


def test_uv_keep_with_overlapping_uvs_names_them(tmp_path):
    """--uv keep insists: overlapping UVs are an error naming the faces."""
    src = tmp_path / "overlap.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\n"
                   "vt 0.1 0.1\nvt 0.9 0.1\nvt 0.9 0.9\nvt 0.1 0.9\n"
                   "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 5/1 6/2 7/3\n")
    out = tmp_path / "out.glb"
    proc = run_cli(src, "-o", out, "--uv", "keep", *FAST)
    line = assert_one_line_error(proc, code=1, contains=["--uv keep", "overlap", "faces"])
    assert "0 and 2" in line, line
    assert not out.exists()


def test_unwrap_timeout_is_a_clear_stop(tmp_path):
    src = tmp_path / "sphere.obj"
    trimesh.creation.icosphere(4).export(src)
    out = tmp_path / "out.glb"
    proc = run_cli(src, "-o", out, "--unwrap-timeout", "0.01", *FAST)
    assert_one_line_error(proc, code=1, contains=["took longer than 0.01 s", "--unwrap-timeout"])
    assert not out.exists()
    assert [p for p in tmp_path.iterdir() if ".part" in p.name] == []
