"""A hostile corpus: generated broken, crafted and odd inputs (meshes, glTF documents, specimen images,
special files), each baked by the woodbake program in a child process under a time cap, and the table
of outcomes.

    python benchmarks/hostile.py [--every N] [--timeout 60] [--resolution 32] [--list]

Outcomes: `baked` (exit 0, the output whole), `refused` (exit 1 or 2, one `woodbake: error:` line, no
output, no temporary file), and the failures `internal` ("internal error"), `traceback`, `lines` (an
error over several lines), `partial` (an output or temporary file left by a failed run, or a baked GLB
that is not whole), `hang` (over the time cap). Each case is built from code here (nothing from outside
the repository); `cases()` is the corpus, `run_case` one run, used by tests/e2e/test_hostile.py on a
subset. Prints a line per case that failed and the table (by family)."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"
TETRA_ISSUE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
BOX = ("v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
       "f 1/1 3/3 2/2\nf 1/1 4/4 3/3\nf 5/1 6/2 7/3\nf 5/1 7/3 8/4\nf 1/1 2/2 6/3\nf 1/1 6/3 5/4\n"
       "f 2/1 3/2 7/3\nf 2/1 7/3 6/4\nf 3/1 4/2 8/3\nf 3/1 8/3 7/4\nf 4/1 1/2 5/3\nf 4/1 5/3 8/4\n")


def _png(w: int, h: int, rows: bytes | None = None, pad: int = 0) -> bytes:
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    raw = rows if rows is not None else b"".join(b"\0" + bytes((x * 7 + y * 3) % 256 for x in range(3 * w))
                                                 for y in range(h))
    extra = chunk(b"woDb", b"\0" * pad) if pad else b""
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + extra
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def _tetra_doc(**extra) -> tuple[dict, bytes]:
    import numpy as np
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.5]], np.float32)
    f = np.array([0, 2, 1, 0, 1, 3, 1, 2, 3, 2, 0, 3], np.uint32)
    buf = v.tobytes() + f.tobytes()
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"byteLength": len(buf)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 48}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 1.5]},
                         {"bufferView": 1, "componentType": 5125, "count": 12, "type": "SCALAR"}]}
    doc.update(extra)
    return doc, buf


def _glb(doc: dict, buf: bytes) -> bytes:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    buf = buf + b"\0" * (-len(buf) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(buf), 0x004E4942) + buf
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _gltf_cases() -> list[tuple[str, dict]]:
    """(name, {file: bytes}) of crafted glTF documents."""
    out = []
    nan, inf = float("nan"), float("inf")

    def add(name, change, as_glb=True, files=None):
        doc, buf = _tetra_doc()
        change(doc)
        if as_glb:
            out.append((f"gltf/{name}.glb", {"in.glb": _glb(doc, buf), **(files or {})}))
        else:
            doc["buffers"][0]["uri"] = doc["buffers"][0].get("uri", "in.bin")
            out.append((f"gltf/{name}.gltf", {"in.gltf": json.dumps(doc).encode(), "in.bin": buf, **(files or {})}))

    def empty_node(**node):
        return lambda d: (d["nodes"].append(node), d["scenes"][0]["nodes"].append(len(d["nodes"]) - 1))

    for glb in (True, False):
        s = "" if glb else "_text"
        add(f"plain{s}", lambda d: None, glb)
        add(f"nan_matrix{s}", empty_node(matrix=[nan] + [0.0] * 15), glb)
        add(f"inf_scale{s}", empty_node(scale=[inf, 1, 1]), glb)
        add(f"short_matrix{s}", empty_node(matrix=[1, 0, 0]), glb)
        add(f"string_translation{s}", empty_node(translation=["a", "b", "c"]), glb)
        add(f"huge_scale{s}", lambda d: d["nodes"][0].update(scale=[1e307] * 3), glb)
        add(f"zero_scale{s}", lambda d: d["nodes"][0].update(scale=[0, 0, 0]), glb)
        add(f"cycle{s}", lambda d: d["nodes"].extend([{"children": [2]}, {"children": [1]}]), glb)
        add(f"self_child{s}", lambda d: d["nodes"][0].update(children=[0]), glb)
        add(f"two_parents{s}", lambda d: d["nodes"].extend([{"children": [0]}, {"children": [0]}]), glb)
        add(f"child_out_of_range{s}", lambda d: d["nodes"][0].update(children=[99]), glb)
        add(f"scalar_position{s}", lambda d: d["accessors"][0].update(type="SCALAR"), glb)
        add(f"vec2_position{s}", lambda d: d["accessors"][0].update(type="VEC2"), glb)
        add(f"accessor_count_huge{s}", lambda d: d["accessors"][0].update(count=10 ** 9), glb)
        add(f"accessor_missing{s}", lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(POSITION=7), glb)
        add(f"view_past_buffer{s}", lambda d: d["bufferViews"][0].update(byteOffset=10 ** 6), glb)
        add(f"index_past_vertices{s}", lambda d: d["accessors"][0].update(count=2), glb)
        add(f"mesh_index_bad{s}", lambda d: d["nodes"][0].update(mesh=5), glb)
        add(f"no_meshes{s}", lambda d: (d.pop("meshes"), d["nodes"][0].pop("mesh")), glb)
        add(f"nan_extras{s}", lambda d: d["nodes"][0].update(extras={"w": nan, "l": [inf]}), glb)
        add(f"points_mode{s}", lambda d: d["meshes"][0]["primitives"][0].update(mode=0), glb)
        add(f"lines_mode{s}", lambda d: d["meshes"][0]["primitives"][0].update(mode=1), glb)
        add(f"scene_index_bad{s}", lambda d: d.update(scene=9), glb)
        add(f"nodes_not_list{s}", lambda d: d.update(nodes={"a": 1}), glb)
        add(f"node_not_object{s}", lambda d: d["nodes"].append(7), glb)
        add(f"deep_chain{s}", lambda d: (d["nodes"].extend({"children": [i + 2]} for i in range(2000)),
                                          d["nodes"].append({"mesh": 0})), glb)
        for n in (5000, 20000):   # one mesh placed by many nodes (a building's planks)
            add(f"instances_{n}{s}", lambda d, n=n: (d["nodes"].extend({"mesh": 0, "translation": [i, 0, 0]}
                                                                      for i in range(n)),
                                                     d["scenes"][0]["nodes"].extend(range(1, n + 1))), glb)
    for uri in ("/etc/passwd", "/proc/self/environ", "../../secret.bin", "file:///etc/passwd",
                "http://127.0.0.1:9/x.bin", "/dev/zero", "%2E%2E/%2E%2E/secret.bin", "in.bin\u0000x"):
        add(f"buffer_uri_{zlib.crc32(uri.encode()) % 10 ** 6}", lambda d, u=uri: d["buffers"][0].update(uri=u), False)
        add(f"image_uri_{zlib.crc32(uri.encode()) % 10 ** 6}",
            lambda d, u=uri: d.update(images=[{"uri": u}], textures=[{"source": 0}],
                                      materials=[{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]),
            False)
    return out


def _obj_cases(rng: random.Random) -> list[tuple[str, dict]]:
    out = []
    crafted = {
        "hex_float": "v 0x1p3 0 0\n" + TETRA[12:], "two_numbers": "v 0 0\n" + TETRA,
        "nan": TETRA.replace("v 1 0 0", "v nan 0 0"), "inf": TETRA.replace("v 1 0 0", "v inf 0 0"),
        "zero_based": TETRA.replace("f 1 3 2", "f 0 2 1"), "negative": TETRA + "f -1 -2 -3\n",
        "past_end": TETRA + "f 1 2 99\n", "only_comments": "# nothing\n", "empty": "",
        "points_only": "v 0 0 0\nv 1 0 0\n", "degenerate": "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        "huge_coords": TETRA.replace("v 1 0 0", "v 1e300 0 0"), "tiny": TETRA.replace("1.5", "1e-300"),
        "crlf": TETRA.replace("\n", "\r\n"), "tabs": TETRA.replace(" ", "\t"), "quads": BOX.replace("f ", "f "),
        "no_final_newline": TETRA.rstrip("\n"), "cut_mid_line": TETRA[:-3],
        "mtllib_outside": "mtllib ../../leak.mtl\n" + TETRA, "mtllib_abs": "mtllib /etc/passwd\n" + TETRA,
        "mtllib_device": "mtllib /dev/zero\n" + TETRA, "utf16": TETRA, "box_uv": BOX,
        "duplicate_faces": TETRA + "f 1 3 2\n" * 2000, "unused_vertices": TETRA + "v 5 5 5\n" * 20000,
        "ngon": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nf 1 2 3 4 5\n",
        "binary_garbage": None, "long_line": "v " + "1" * 100000 + " 0 0\n" + TETRA,
        # the tetrahedron of the issue (inconsistent winding) that span xatlas's packing for minutes, and kin
        "tetra_issue": TETRA_ISSUE, "tetra_issue_2M_unused": TETRA_ISSUE + "v 5 5 5\n" * 2_000_000,
        "tetra_issue_x1000": TETRA_ISSUE + TETRA_ISSUE[TETRA_ISSUE.index("f "):] * 999,
        "tetra_issue_flipped": TETRA_ISSUE.replace("f 1 2 3", "f 3 2 1").replace("f 2 3 4", "f 4 3 2"),
        "tetra_issue_degenerate_face": TETRA_ISSUE + "f 1 1 2\n",
        "tetra_issue_tiny": TETRA_ISSUE.replace("v 1 0 0", "v 1e-6 0 0").replace("v 0 1 0", "v 0 1e-6 0")
                                       .replace("v 0 0 1", "v 0 0 1e-6"),
        "tetra_issue_huge": TETRA_ISSUE.replace("v 1 0 0", "v 1e6 0 0").replace("v 0 1 0", "v 0 1e6 0")
                                       .replace("v 0 0 1", "v 0 0 1e6"),
    }
    for name, text in crafted.items():
        if name == "binary_garbage":
            data = bytes(rng.randrange(256) for _ in range(4096))
        elif name == "utf16":
            data = TETRA.encode("utf-16")
        else:
            data = text.encode()
        out.append((f"obj/{name}.obj", {"in.obj": data}))
    for i in range(60):   # truncations of a box with UVs at random points
        cut = rng.randrange(1, len(BOX))
        out.append((f"obj/truncated_{i:02d}.obj", {"in.obj": BOX[:cut].encode()}))
    for i in range(60):   # byte flips
        data = bytearray(BOX.encode())
        for _ in range(rng.randrange(1, 6)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        out.append((f"obj/flipped_{i:02d}.obj", {"in.obj": bytes(data)}))
    return out


def _other_mesh_cases(rng: random.Random) -> list[tuple[str, dict]]:
    out = []
    ply = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 4\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1.5\n"
           "3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n")
    for i in range(15):
        out.append((f"ply/truncated_{i:02d}.ply", {"in.ply": ply[:rng.randrange(1, len(ply))].encode()}))
    out.append(("ply/plain.ply", {"in.ply": ply.encode()}))
    out.append(("ply/count_lies.ply", {"in.ply": ply.replace("element vertex 4", "element vertex 4000000").encode()}))
    stl = b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
    out.append(("stl/one_triangle.stl", {"in.stl": stl}))
    out.append(("stl/count_lies.stl", {"in.stl": b"\0" * 80 + struct.pack("<I", 10 ** 8) + stl[84:]}))
    out.append(("stl/truncated.stl", {"in.stl": stl[:90]}))
    off = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1.5\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n"
    out.append(("off/plain.off", {"in.off": off.encode()}))
    out.append(("off/truncated.off", {"in.off": off[:30].encode()}))
    out.append(("off/count_lies.off", {"in.off": off.replace("4 4 0", "4000 4000 0").encode()}))
    doc, buf = _tetra_doc()
    glb = _glb(doc, buf)
    for i in range(20):
        out.append((f"glb/truncated_{i:02d}.glb", {"in.glb": glb[:rng.randrange(1, len(glb))]}))
    for i in range(20):
        data = bytearray(glb)
        for _ in range(rng.randrange(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        out.append((f"glb/flipped_{i:02d}.glb", {"in.glb": bytes(data)}))
    out.append(("glb/length_lies.glb", {"in.glb": glb[:8] + struct.pack("<I", 10 ** 9) + glb[12:]}))
    out.append(("glb/chunk_length_lies.glb", {"in.glb": glb[:12] + struct.pack("<I", 10 ** 9) + glb[16:]}))
    return out


def _specimen_cases(rng: random.Random) -> list[tuple[str, dict]]:
    out = []
    good = _png(64, 96)
    out.append(("specimen/plain.png", {"spec.png": good}))
    out.append(("specimen/header_20000.png", {"spec.png": _png(20000, 20000, rows=b"\0" * 60001, pad=2_400_000)}))
    out.append(("specimen/one_pixel.png", {"spec.png": _png(1, 1)}))
    out.append(("specimen/text.png", {"spec.png": b"not an image\n"}))
    out.append(("specimen/empty.png", {"spec.png": b""}))
    for i in range(15):
        out.append((f"specimen/truncated_{i:02d}.png", {"spec.png": good[:rng.randrange(8, len(good))]}))
    for i in range(10):
        data = bytearray(good)
        data[rng.randrange(33, len(data) - 12)] ^= 0xFF
        out.append((f"specimen/flipped_{i:02d}.png", {"spec.png": bytes(data)}))
    try:
        import io

        import numpy as np
        from PIL import Image
        buf = io.BytesIO()
        Image.fromarray((np.random.default_rng(0).random((96, 64, 3)) * 255).astype(np.uint8)).save(buf, "JPEG")
        jpg = buf.getvalue()
        out.append(("specimen/plain.jpg", {"spec.jpg": jpg}))
        for i in range(10):
            out.append((f"specimen/truncated_{i:02d}.jpg", {"spec.jpg": jpg[:rng.randrange(100, len(jpg))]}))
        buf = io.BytesIO()
        Image.fromarray((np.random.default_rng(0).random((96, 64, 3)) * 255).astype(np.uint8)).convert(
            "CMYK").save(buf, "JPEG")
        out.append(("specimen/cmyk.jpg", {"spec.jpg": buf.getvalue()}))
    except ImportError:   # pragma: no cover
        pass
    return out


def cases(seed: int = 28) -> list[tuple[str, dict, list[str]]]:
    """The corpus: (name, {file name: bytes}, extra CLI arguments); the mesh is the file named `in.*`, a
    specimen `spec.*` (baked onto a tetrahedron), "@fifo" / "@dev" special inputs."""
    rng = random.Random(seed)
    out = []
    for name, files in _gltf_cases() + _obj_cases(rng) + _other_mesh_cases(rng):
        out.append((name, files, []))
    for name, files in _specimen_cases(rng):
        spec = next(iter(files))
        out.append((name, {"in.obj": TETRA.encode(), **files}, ["-s", spec]))
    out.append(("special/specimen_dev_zero", {"in.obj": TETRA.encode()}, ["-s", "/dev/zero"]))
    out.append(("special/specimen_dev_urandom", {"in.obj": TETRA.encode()}, ["-s", "/dev/urandom"]))
    out.append(("special/specimen_fifo", {"in.obj": TETRA.encode(), "@fifo": b"spec.png"}, ["-s", "spec.png"]))
    out.append(("special/mesh_fifo", {"@fifo": b"in.obj"}, []))
    out.append(("special/mesh_missing", {}, ["nothere.obj"]))
    out.append(("special/mesh_folder", {"@dir": b"in.obj"}, []))
    out.append(("special/output_is_input", {"in.obj": TETRA.encode()}, ["-o", "in.obj"]))
    out.append(("special/report_is_folder", {"in.obj": TETRA.encode(), "@dir": b"rep"}, ["--report", "rep"]))
    out.append(("special/obj_over_photo", {"in.obj": TETRA.encode(), "photo.png": b"mine"}, ["-o", "photo.obj"]))
    return out


MARKER = b"W00DBAKE-SECRET-7f3a"   # bytes of the files outside the case's folder: never in any output


def _plant_outside(work: Path) -> list[Path]:
    """Files beside and above the case's folder that crafted references name (`../../secret.bin`,
    `../../leak.mtl`), holding MARKER, with their access time set before their modification time, so
    that a read of a single byte moves it (Linux's relatime): proof of what was read, not a guess."""
    top = work.parent.parent
    files = [top / "secret.bin", top / "leak.mtl", work.parent / "secret.bin"]
    for f in files:
        f.write_bytes(b"# " + MARKER + b"\nnewmtl m\nmap_Kd secret.bin\n" if f.suffix == ".mtl" else MARKER * 8)
        st = f.stat()
        os.utime(f, ns=(st.st_mtime_ns - 10 ** 12, st.st_mtime_ns))
    return files


def _outside_touched(planted: list[Path], folders: list[Path]) -> str:
    """'' when no planted file was read and no MARKER is in any file of `folders`, else what happened."""
    read = [p.name for p in planted if p.stat().st_atime_ns >= p.stat().st_mtime_ns]
    leaked = [str(f) for d in folders if d.is_dir() for f in d.rglob("*")
              if f.is_file() and not f.is_symlink() and f not in planted and MARKER in f.read_bytes()]
    return (f"read {read} " if read else "") + (f"leaked into {leaked}" if leaked else "")


class Run:
    """One woodbake process: exit status (130 for an interrupt), stderr, seconds, peak RSS (bytes, the
    process and its children, from wait4), whether it hit the cap, processes of its session left."""

    def __init__(self, code, stderr, seconds, rss, hung, left):
        self.code, self.stderr, self.seconds, self.rss, self.hung, self.left = code, stderr, seconds, rss, hung, left

    def errors(self) -> list[str]:
        return [ln for ln in self.stderr.splitlines() if ln.strip() and not ln.startswith("woodbake: compiling")
                and not ln.startswith("woodbake: note:")]


def _session(pid: int) -> list[int]:
    """Live processes of the session `pid` leads (its leftovers once it has exited)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                fields = stat[stat.rindex(")") + 2:].split()
                if int(fields[3]) == pid and fields[0] != "Z":
                    out.append(int(d.name))
            except (OSError, ValueError):
                continue
    return out


def spawn(args: list, cwd: Path, env: dict | None = None, timeout: float = 60.0, events=(), linger: float = 0.0) -> Run:
    """Run `python -m bake ARGS` in its own session under a time cap; `events` are (seconds, fn(pid))
    done while it runs (a signal, damage to a cache file); `linger` seconds after the exit before its
    session's processes are counted (workers must die with their parent)."""
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "bake", *map(str, args)], cwd=cwd, stdout=subprocess.DEVNULL,
                                stderr=err, start_new_session=True,
                                env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})
        t0, todo, hung = time.perf_counter(), sorted(events, key=lambda e: e[0]), False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            now = time.perf_counter() - t0
            while todo and now >= todo[0][0]:
                todo.pop(0)[1](proc.pid)
            if now > timeout:
                hung = True
                with contextlib.suppress(OSError):
                    os.killpg(proc.pid, signal.SIGKILL)
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.005)
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        seconds = time.perf_counter() - t0
        if linger:
            time.sleep(linger)
        left = _session(proc.pid)
        for p in left:
            with contextlib.suppress(OSError):
                os.kill(p, signal.SIGKILL)
        err.seek(0)
        text = err.read().decode(errors="replace")
    if code in (-signal.SIGINT, -signal.SIGTERM):   # killed before Python's handler was set: the shell's 130
        code = 130
    return Run(code, text, seconds, usage.ru_maxrss * 1024, hung, left)


def _judge_refused_or_baked(run: Run, work: Path, new: set, allowed_new=frozenset()) -> tuple[str, str]:
    err = run.errors()
    parts = [n for n in new if ".part" in n]
    last = (err[-1] if err else "")[:160] + f" ({run.seconds:.1f} s)"
    if run.hung:
        return "hang", f"over the cap ({run.seconds:.0f} s)"
    if "Traceback" in run.stderr:
        return "traceback", last
    if "internal error" in run.stderr:
        return "internal", last
    if run.code == 0:
        outs = [work / n for n in new if n.endswith(".glb")]
        whole = all(_glb_whole(p) for p in outs)
        return ("baked" if whole and not parts else "partial"), last
    if len(err) != 1 or not err[0].startswith("woodbake: error: "):
        return "lines", last
    if new - set(allowed_new):
        return "partial", last + f" left {sorted(new)}"
    return "refused", last


def _glb_whole(p: Path) -> bool:
    data = p.read_bytes()
    return len(data) >= 12 and data[:4] == b"glTF" and struct.unpack("<I", data[8:12])[0] == len(data)


def run_case(case, work: Path, timeout: float = 60.0, resolution: int = 32, extra_args=(),
             watch=()) -> tuple[str, str, int, str, int]:
    """(outcome, the last stderr line, peak RSS bytes, what outside the case's folder was read or leaked:
    '' for nothing, exit status) of one case baked in `work` (a fresh folder two levels below a scratch folder);
    `extra_args` go to every run (`--engine dask --scheduler ...`), `watch` are more folders that must
    never receive the outside files' bytes (Dask workers' folders)."""
    name, files, extra = case
    for fname, data in files.items():
        if fname == "@fifo":
            os.mkfifo(work / data.decode())
        elif fname == "@dir":
            (work / data.decode()).mkdir()
        else:
            (work / fname).write_bytes(data)
    planted = _plant_outside(work)
    mesh = next((f for f in files if f.startswith("in.")), None) or \
        next((d.decode() for f, d in files.items() if f in ("@fifo", "@dir") and d.decode().startswith("in.")), None)
    args = ([mesh] if mesh and "nothere.obj" not in extra else []) + extra
    if "-o" not in extra:
        args += ["-o", "out.glb"]
    before = set(os.listdir(work))
    run = spawn([*args, "-r", resolution, "--samples", 1, "--padding", 2, *extra_args], work, timeout=timeout)
    new = set(os.listdir(work)) - before
    outcome, last = _judge_refused_or_baked(run, work, new, {"rep"})
    return outcome, last, run.rss, _outside_touched(planted, [work, *watch]), run.code


# ----------------------------------------------------------------------------- faults
# A fault is a run of the program against a broken environment rather than a broken file: a full or
# read-only disk under the output or the cache, damaged cache files (before and during a bake), signals
# at random moments, two writers of one output, SIGKILL of a re-bake with other options. Each returns
# (outcome, last line, peak RSS); `lying` = an exit status or output set that does not match what
# happened (a stale output kept, exit 0 without the output, a cache left damaged), `failed` = a run the
# fault should not have stopped, `orphan` = a process of the run alive 2 s after it ended.

BAKE_ARGS = ["--samples", "1", "--padding", "2"]


def _ico_obj(path: Path) -> Path:
    """A 20,480-face icosphere: a bake long enough (a few seconds) to be hit at random moments."""
    import trimesh   # the benchmark's own mesh, made here
    path.write_text(trimesh.exchange.obj.export_obj(trimesh.creation.icosphere(5), include_normals=False))
    return path


@contextlib.contextmanager
def _mounted(path: Path, size: str = "1m", state: str = "full"):
    """A tmpfs at `path`, made `full` (filled to the last page) or `readonly`; None without the right to
    mount (not root), so the case is `skipped`, not passed."""
    path.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                                           capture_output=True).returncode:
        yield None
        return
    try:
        if state == "full":
            fd = os.open(path / ".filler", os.O_WRONLY | os.O_CREAT)
            for chunk in (1 << 16, 1 << 12, 1):
                with contextlib.suppress(OSError):
                    while os.write(fd, b"\0" * chunk):
                        pass
            os.close(fd)
        else:
            subprocess.run(["mount", "-o", "remount,ro", str(path)], check=True, capture_output=True)
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def _set_of(folder: Path, stem: str, fmt: str) -> dict:
    """{name: bytes} of the output set `stem.fmt` in `folder` (OBJ: its MTL and images too), sidecars and
    temporary files left out."""
    if not folder.is_dir():
        return {}
    names = {f"{stem}.{fmt}"} if fmt != "obj" else {f"{stem}.obj", f"{stem}.mtl", f"{stem}.png",
                                                     f"{stem}_roughness.png", f"{stem}_normal.png"}
    return {n: (folder / n).read_bytes() for n in sorted(names) if (folder / n).is_file()}


def _state(folder: Path, stem: str, fmt: str) -> str:
    """complete (the whole set, whole files), nothing (no output, no temporary file) or partial."""
    files = [n for n in os.listdir(folder) if n != ".filler"] if folder.is_dir() else []
    if any(".part" in n for n in files):
        return "partial"
    got = _set_of(folder, stem, fmt)
    if not got:
        return "nothing" if not [n for n in files if not n.startswith(".")] else "partial"
    if fmt == "glb":
        return "complete" if _glb_whole(folder / f"{stem}.glb") else "partial"
    text = got.get(f"{stem}.obj", b"")
    return "complete" if len(got) == 5 and b"\nvt " in text and f"mtllib {stem}.mtl".encode() in text else "partial"


def _numba_base() -> Path:
    base = os.environ.get("WOODBAKE_NUMBA_BASE") or os.environ.get("NUMBA_CACHE_DIR")
    return Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "woodbake" / "numba"


def _kernel_folder() -> Path:
    """This source version's kernel cache folder (bake/__init__.py keys it on a hash of the sources)."""
    import hashlib
    here, digest = ROOT / "bake", hashlib.sha256()
    for src in sorted(here.rglob("*.py")):
        digest.update(str(src.relative_to(here)).encode())
        digest.update(src.read_bytes())
    return _numba_base() / digest.hexdigest()[:16]


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "zero":
        path.write_bytes(b"\0" * len(data))
    else:   # garble: bytes flipped in the middle, same size
        mid = len(data) // 2
        path.write_bytes(data[:mid] + bytes(b ^ 0x5A for b in data[mid:mid + 64]) + data[mid + 64:])


def _verdict(run: Run, got: str, want_code: int, want: str) -> str:
    if run.hung:
        return "hang"
    if "Traceback" in run.stderr:
        return "traceback"
    if "internal error" in run.stderr:
        return "internal"
    if run.left:
        return "orphan"
    if run.code == want_code and got == want:
        return "baked" if want == "complete" else "refused"
    if got == "partial":
        return "partial"
    return "failed" if want == "complete" else "lying"


def _last(run: Run) -> str:
    err = run.errors()
    return (err[-1] if err else "")[:160] + f" (exit {run.code}, {run.seconds:.1f} s)"


def _disk(fmt: str, state: str):
    def case(work: Path, timeout: float):
        (work / "in.obj").write_text(TETRA)
        with _mounted(work / "out", "1m", state) as out:
            if out is None:
                return "skipped", "needs root to mount a tmpfs", 0
            run = spawn(["in.obj", "-o", f"out/m.{fmt}", "-r", 32, *BAKE_ARGS], work, timeout=timeout)
            got = _state(out, "m", fmt)
        one_line = len(run.errors()) == 1 and run.errors()[0].startswith("woodbake: error: ")
        verdict = _verdict(run, got, 1, "nothing")
        return ("lines" if verdict == "refused" and not one_line else verdict), _last(run), run.rss
    return case


def _cache_home(state: str):
    def case(work: Path, timeout: float):
        (work / "in.obj").write_text(TETRA)
        aside = Path(tempfile.gettempdir()) / f"woodbake-numba-{os.getuid()}" / _kernel_folder().name
        if not aside.exists() and _kernel_folder().exists():   # the fallback's kernels: a copy of the warm ones
            shutil.copytree(_kernel_folder(), aside, dirs_exist_ok=True)
        with _mounted(work / "home", "1m", state) as home:
            if home is None:
                return "skipped", "needs root to mount a tmpfs", 0
            run = spawn(["in.obj", "-o", "m.glb", "-r", 32, *BAKE_ARGS], work, timeout=timeout,
                        env={"XDG_CACHE_HOME": str(home), "NUMBA_CACHE_DIR": "", "WOODBAKE_NUMBA_BASE": ""})
        return _verdict(run, _state(work, "m", "glb"), 0, "complete"), _last(run), run.rss
    return case


def _kernel_cache(how: str, pick: int, during: float | None = None):
    """One file of a copy of the kernel cache damaged before a bake (or `during` seconds into it): the
    bake must give the bytes of the intact cache and the cache must heal (damaged before: the next run
    compiles nothing; during: the damage may be found by the next run, so the one after compiles nothing)."""
    def case(work: Path, timeout: float):
        from numba.core import caching   # numba's own cache layout: which files are this checkout's
        (work / "in.obj").write_text(TETRA)
        base = work / "numba"
        if not _kernel_folder().is_dir():   # nothing compiled yet for these sources: compile once, uncapped
            spawn(["in.obj", "-o", "warm.glb", "-r", 32, *BAKE_ARGS], work, timeout=600)
        shutil.copytree(_kernel_folder(), base / _kernel_folder().name)
        env = {"NUMBA_CACHE_DIR": str(base), "WOODBAKE_NUMBA_BASE": str(base)}
        ref = spawn(["in.obj", "-o", "ref.glb", "-r", 32, *BAKE_ARGS], work, env=env, timeout=timeout)
        mine = {caching._CacheLocator.get_suitable_cache_subpath(str(p)) for p in (ROOT / "bake").rglob("*.py")}
        files = sorted(p for p in (base / _kernel_folder().name).rglob("*.nb[ic]") if p.parent.name in mine)
        if ref.code or not files:
            return "failed", f"no warm kernel cache to damage ({_last(ref)})", ref.rss
        target = files[pick % len(files)]
        events = [(during, lambda pid: target.exists() and _damage(target, how))] if during is not None else ()
        if during is None:
            _damage(target, how)
        run = spawn(["in.obj", "-o", "m.glb", "-r", 32, *BAKE_ARGS], work, env=env, timeout=timeout, events=events)
        verdict = _verdict(run, _state(work, "m", "glb"), 0, "complete")
        if verdict == "baked" and (work / "m.glb").read_bytes() != (work / "ref.glb").read_bytes():
            verdict = "lying"
        again = spawn(["in.obj", "-o", "n.glb", "-r", 32, *BAKE_ARGS], work, env=env, timeout=timeout)
        if during is not None and again.code == 0:
            again = spawn(["in.obj", "-o", "o.glb", "-r", 32, *BAKE_ARGS], work, env=env, timeout=timeout)
        if verdict == "baked" and (again.code or "woodbake: compiling" in again.stderr):
            verdict = "lying"   # the cache was not rebuilt: every later run would compile
        return verdict, f"{target.name}: " + _last(run), max(run.rss, again.rss)
    return case


def _specimen_cache(how: str, during: float | None):
    """The prepared specimen (~/.cache/woodbake/specimens/*.npy) damaged before a bake, or truncated
    `during` seconds into one: the bake must give the bytes of the intact cache."""
    def case(work: Path, timeout: float):
        (work / "in.obj").write_text(TETRA)
        (work / "spec.png").write_bytes(_png(96, 160))
        env = {"XDG_CACHE_HOME": str(work / "xdg"), "WOODBAKE_NUMBA_BASE": str(_numba_base())}
        args = ["in.obj", "-s", "spec.png", "-r", 32, *BAKE_ARGS]
        ref = spawn([*args, "-o", "ref.glb"], work, env=env, timeout=timeout)
        npys = list((work / "xdg").rglob("*.npy"))
        if ref.code or not npys:
            return "failed", f"no specimen cache to damage ({_last(ref)})", ref.rss
        events = ()
        if during is None:
            for f in npys:
                _damage(f, how)
        else:
            events = [(during, lambda pid: [_damage(f, how) for f in npys if f.exists()])]
        run = spawn([*args, "-o", "m.glb"], work, env=env, timeout=timeout, events=events)
        verdict = _verdict(run, _state(work, "m", "glb"), 0, "complete")
        if verdict == "baked" and (work / "m.glb").read_bytes() != (work / "ref.glb").read_bytes():
            verdict = "lying"
        return verdict, _last(run), run.rss
    return case


def _signal(sig: int, fmt: str, delay: float):
    """SIGINT or SIGTERM `delay` seconds into a bake: complete-and-0 or nothing-and-130, no process left."""
    def case(work: Path, timeout: float):
        _ico_obj(work / "in.obj")
        (work / "out").mkdir()
        run = spawn(["in.obj", "-o", f"out/m.{fmt}", "-r", 512, "--samples", 4], work, timeout=timeout,
                    events=[(delay, lambda pid: os.kill(pid, sig))], linger=2.0)
        got = _state(work / "out", "m", fmt)
        if run.hung or run.left or "Traceback" in run.stderr or "internal error" in run.stderr:
            verdict = _verdict(run, got, 0, "complete")
        elif (got, run.code) in (("complete", 0), ("nothing", 130)):
            verdict = "baked" if got == "complete" else "refused"   # the promise: whole-and-0 or nothing-and-130
        else:
            verdict = "partial" if got == "partial" else "lying"
        return verdict, f"{got} " + _last(run), run.rss
    return case


def _two_writers(fmt: str):
    """Two bakes with other options into one output at once: each ends 0 (or refused in one line), and the
    set left is the whole set of one of them, byte for byte, never a mix."""
    def case(work: Path, timeout: float):
        (work / "in.obj").write_text(TETRA)
        refs = []
        for i, tilt in enumerate((0, 20)):
            (work / f"r{i}").mkdir()
            spawn(["in.obj", "-o", f"r{i}/m.{fmt}", "-r", 64, "--tilt", tilt, *BAKE_ARGS], work, timeout=timeout)
            refs.append(_set_of(work / f"r{i}", "m", fmt))
        (work / "out").mkdir()
        procs = [subprocess.Popen([sys.executable, "-m", "bake", "in.obj", "-o", f"out/m.{fmt}", "-r", "64",
                                   "--tilt", str(tilt), *BAKE_ARGS], cwd=work, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
                 for tilt in (0, 20)]
        try:
            errs = [p.communicate(timeout=timeout)[1].decode() for p in procs]
        except subprocess.TimeoutExpired:
            for p in procs:
                p.kill()
            return "hang", "two writers over the cap", 0
        got = _set_of(work / "out", "m", fmt)
        ok_codes = all(p.returncode == 0 or (p.returncode == 1 and len(e.strip().splitlines()) == 1)
                       for p, e in zip(procs, errs))
        if any("Traceback" in e or "internal error" in e for e in errs):
            return "internal", " / ".join(e.strip()[-120:] for e in errs), 0
        verdict = "baked" if ok_codes and got in refs and _state(work / "out", "m", fmt) == "complete" else "lying"
        return verdict, f"exits {[p.returncode for p in procs]}, set of writer {refs.index(got) if got in refs else '?'}", 0
    return case


def _kill_rebake(fmt: str, frac: float):
    """SIGKILL at a random moment of a `--skip-existing` re-bake with other options (`--tilt 20`): the
    next `--skip-existing` run with the first options must end with the set those options make."""
    def case(work: Path, timeout: float):
        _ico_obj(work / "in.obj")
        (work / "out").mkdir()
        base = ["in.obj", "-o", f"out/m.{fmt}", "-r", 256, "--skip-existing", *BAKE_ARGS]
        first = spawn([*base, "--tilt", 0], work, timeout=timeout)
        want = _set_of(work / "out", "m", fmt)
        kill = spawn([*base, "--tilt", 20], work, timeout=timeout, linger=1.0,
                     events=[(0.3 + frac * first.seconds, lambda pid: os.killpg(pid, signal.SIGKILL))])
        again = spawn([*base, "--tilt", 0], work, timeout=timeout)
        got = _set_of(work / "out", "m", fmt)
        verdict = _verdict(again, _state(work / "out", "m", fmt), 0, "complete")
        if kill.left:
            verdict = "orphan"
        elif verdict == "baked" and got != want:
            verdict = "lying"
        said = "up to date" if "up to date" in again.stderr else "re-baked"
        return verdict, f"killed at {kill.seconds:.2f} s, then {said}: " + _last(again), max(first.rss, again.rss)
    return case


def fault_cases(seed: int = 28) -> list:
    """(name, fn(work, timeout) -> (outcome, last line, peak RSS)) of the fault runs."""
    rng = random.Random(seed)
    out = []
    for fmt in ("glb", "obj"):
        out.append((f"fault/output_full_disk_{fmt}", _disk(fmt, "full")))
        out.append((f"fault/output_readonly_{fmt}", _disk(fmt, "readonly")))
    out.append(("fault/cache_home_full", _cache_home("full")))
    out.append(("fault/cache_home_readonly", _cache_home("readonly")))
    for i, how in enumerate(("truncate", "empty", "zero", "garble") * 2):
        out.append((f"fault/kernel_cache_{how}_{i}", _kernel_cache(how, rng.randrange(10 ** 6))))
    for i, how in enumerate(("truncate", "empty", "zero", "garble")):
        out.append((f"fault/kernel_cache_during_{how}_{i}", _kernel_cache(how, rng.randrange(10 ** 6),
                                                                          rng.uniform(0.2, 1.2))))
    for how in ("truncate", "empty", "zero", "garble"):
        out.append((f"fault/specimen_cache_{how}", _specimen_cache(how, None)))
    for i in range(6):
        out.append((f"fault/specimen_cache_during_{i}", _specimen_cache("truncate", rng.uniform(0.2, 1.6))))
    for i in range(20):
        sig, fmt = (signal.SIGINT, signal.SIGTERM)[i % 2], ("obj", "glb")[i // 2 % 2]
        out.append((f"fault/signal_{sig.name[3:]}_{fmt}_{i:02d}", _signal(sig, fmt, rng.uniform(0.2, 5.0))))
    for i in range(4):
        out.append((f"fault/two_writers_{('glb', 'obj')[i % 2]}_{i}", _two_writers(("glb", "obj")[i % 2])))
    for i in range(20):
        out.append((f"fault/kill_rebake_{('glb', 'obj')[i % 2]}_{i:02d}", _kill_rebake(("glb", "obj")[i % 2],
                                                                                      rng.random() * 1.1)))
    return out


KINDS = ["baked", "refused", "internal", "traceback", "lines", "partial", "lying", "failed", "orphan", "hang",
         "differs", "skipped"]   # differs: --engine dask ended otherwise than the local engine on the case
RSS_CAP = 2 * 1024 ** 3   # the issue's bar: no input under 10 MB may take more


@contextlib.contextmanager
def dask_cluster(folder: Path):
    """`dask scheduler` and two `dask worker`s on 127.0.0.1 with their local directories in `folder`
    (watched for the outside files' bytes); yields the scheduler's address."""
    sched_file = folder / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                 "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(folder / "workers")],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client   # the benchmark's own check that both workers are up
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


def _print_table(rows: list[tuple[str, str, int, str]], seconds: float, note: str) -> None:
    """rows: (name, outcome, peak RSS, outside) -> the markdown table by family."""
    table: dict = defaultdict(Counter)
    for name, outcome, rss, outside in rows:
        fam = table[name.split("/")[0]]
        fam[outcome] += 1
        fam["rss"] = max(fam["rss"], rss)
        fam["over"] += rss > RSS_CAP
        fam["outside"] += bool(outside)
    kinds = [k for k in KINDS if any(t[k] for t in table.values()) or k in KINDS[:7]]
    print(f"\n| family | cases | {' | '.join(kinds)} | peak RSS | over 2 GB | outside read or leaked |\n"
          f"|---|---|{'---|' * (len(kinds) + 3)}")
    total = Counter()
    for fam in sorted(table):
        t = table[fam]
        n = sum(t[k] for k in KINDS)
        total.update({k: t[k] for k in (*KINDS, "over", "outside")})
        total["rss"] = max(total["rss"], t["rss"])
        total["n"] += n
        print(f"| {fam} | {n} | {' | '.join(str(t[k]) for k in kinds)} | {t['rss'] / 1e6:.0f} MB | {t['over']} | "
              f"{t['outside']} |")
    print(f"| all | {total['n']} | {' | '.join(str(total[k]) for k in kinds)} | {total['rss'] / 1e6:.0f} MB | "
          f"{total['over']} | {total['outside']} |")
    print(f"\n{total['n']} cases in {seconds:.0f} s ({note})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--every", type=int, default=1, help="run every Nth case only")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--resolution", type=int, default=32)
    ap.add_argument("--only", default="", help="run the cases whose name contains this")
    ap.add_argument("--no-faults", action="store_true", help="leave out the fault runs")
    ap.add_argument("--engine", choices=["local", "dask"], default="local",
                    help="dask: the file cases through a Dask scheduler and two workers (no fault runs)")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("-v", "--verbose", action="store_true", help="a line for every case, not only the failures")
    a = ap.parse_args()
    corpus = [c for c in cases() if a.only in c[0]][::a.every]
    faults = [] if a.no_faults or a.engine == "dask" else [f for f in fault_cases() if a.only in f[0]][::a.every]
    if a.list:
        for name, _, extra in corpus:
            print(name, *extra)
        for name, _ in faults:
            print(name)
        print(f"{len(corpus) + len(faults)} cases")
        return
    with tempfile.TemporaryDirectory() as tmp:   # kernels compiled (once per source version) before any cap runs
        (Path(tmp) / "in.obj").write_text(TETRA)
        spawn(["in.obj", "-o", "w.glb", "-r", 32, *BAKE_ARGS], Path(tmp), timeout=600)
    rows = []
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        scratch = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        extra, watch = (), ()
        if a.engine == "dask":
            extra = ("--scheduler", stack.enter_context(dask_cluster(scratch)))
            watch = (scratch / "workers",)
        for case in corpus:
            with tempfile.TemporaryDirectory() as tmp:
                work = Path(tmp) / "a" / "b"
                work.mkdir(parents=True)
                outcome, last, rss, outside, code = run_case(case, work, a.timeout, a.resolution, extra, watch)
            if a.engine == "dask" and outcome in ("baked", "refused"):   # the same outcome and exit as locally
                with tempfile.TemporaryDirectory() as tmp:
                    work = Path(tmp) / "a" / "b"
                    work.mkdir(parents=True)
                    local = run_case(case, work, a.timeout, a.resolution)
                if (local[0], local[4]) != (outcome, code):
                    outcome, last = "differs", f"{last} (dask: {outcome}, exit {code}; local: {local[0]}, exit " \
                                                f"{local[4]}: {local[1]})"
            rows.append((case[0], outcome, rss, outside))
            if a.verbose or outcome not in ("baked", "refused") or outside or rss > RSS_CAP:
                print(f"{outcome:9s} {case[0]}: {last} {outside}", flush=True)
        for name, fn in faults:
            with tempfile.TemporaryDirectory() as tmp:
                work = Path(tmp) / "a" / "b"
                work.mkdir(parents=True)
                planted = _plant_outside(work)
                outcome, last, rss = fn(work, a.timeout)
                outside = _outside_touched(planted, [work])
            rows.append((name, outcome, rss, outside))
            if a.verbose or outcome not in ("baked", "refused") or outside or rss > RSS_CAP:
                print(f"{outcome:9s} {name}: {last} {outside}", flush=True)
    _print_table(rows, time.perf_counter() - t0, f"engine {a.engine}, -r {a.resolution}, --samples 1, cap "
                                                 f"{a.timeout:g} s; faults at their own sizes")


if __name__ == "__main__":
    main()
