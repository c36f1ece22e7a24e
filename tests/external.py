"""Helpers for tests that check woodbake's exports with external tools.

* ``validate_gltf(path)`` -- the Khronos glTF-Validator (npm ``gltf-validator``)
  run by ``tests/js/validate.mjs``; returns its report as a dict.
* ``render_in_browser(path, kind, size, camera)`` -- three.js (npm ``three``)
  loads the asset (GLTFLoader, or OBJLoader with MTLLoader) in Debian's headless
  Chromium driven by npm ``playwright-core``, renders it unlit with a fixed
  camera and returns the canvas screenshot as an (H, W, 3) uint8 array.
* ``Camera`` and ``expected_colors(...)`` -- the same camera in Python, and a
  ground truth for a rendered pixel computed by ray-casting the mesh with
  trimesh and sampling its texture.

Every asset is just a path, so any exporter's output can be checked.

Missing tools (node, the node packages in tests/js/node_modules, chromium)
make the calling test skip -- unless WOODBAKE_REQUIRE_EXTERNAL=1 is set (as
.ci/run does), in which case they make it fail, so CI cannot go green by
skipping.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import json
import math
import os
import shutil
import struct
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pytest

JS_DIR = Path(__file__).resolve().parent / "js"
NODE_MODULES = JS_DIR / "node_modules"
DEFAULT_CHROMIUM = "/usr/bin/chromium"


# --------------------------------------------------------------------------
# Tool discovery


def _missing(reason: str):
    """Skip the running test, or fail it when external tools are required."""
    if os.environ.get("WOODBAKE_REQUIRE_EXTERNAL", "") not in ("", "0"):
        pytest.fail(f"external tool missing (WOODBAKE_REQUIRE_EXTERNAL is set): {reason}")
    pytest.skip(reason)


def node_executable() -> str:
    node = shutil.which("node")
    if node is None:
        _missing("node is not installed")
    return node


def require_node_packages(*names: str) -> str:
    """Return the node executable; skip if node or a package is missing."""
    node = node_executable()
    for name in names:
        if not (NODE_MODULES / name / "package.json").is_file():
            _missing(f"node package {name!r} missing: run `npm ci` in {JS_DIR}")
    return node


def chromium_executable() -> str:
    path = os.environ.get("WOODBAKE_CHROMIUM", DEFAULT_CHROMIUM)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        _missing(f"chromium not found at {path} (apt-get install -y chromium)")
    return path


def have_browser() -> bool:
    """True if everything render_in_browser needs is installed (no skipping)."""
    return (
        shutil.which("node") is not None
        and (NODE_MODULES / "playwright-core" / "package.json").is_file()
        and (NODE_MODULES / "three" / "package.json").is_file()
        and os.access(os.environ.get("WOODBAKE_CHROMIUM", DEFAULT_CHROMIUM), os.X_OK)
    )


# --------------------------------------------------------------------------
# glTF-Validator


def validate_gltf(path: str | os.PathLike, *, max_issues: int = 0, timeout: float = 120) -> dict:
    """Validate a .glb/.gltf with the Khronos glTF-Validator.

    Returns the validator's report (``report["issues"]["numErrors"]``,
    ``["numWarnings"]``, ``["numInfos"]``, ``["numHints"]``, ``["messages"]``:
    each with ``code``, ``message``, ``severity`` 0=error 1=warning 2=info
    3=hint, ``pointer`` or ``offset``).  If the validator rejects the input
    outright (e.g. not glTF at all), a report with one error of code
    ``VALIDATOR_FATAL`` is returned instead, so a caller can always check
    ``numErrors``.
    """
    node = require_node_packages("gltf-validator")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    cmd = [node, str(JS_DIR / "validate.mjs"), str(path.resolve())]
    if max_issues:
        cmd += ["--max-issues", str(int(max_issues))]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=JS_DIR)
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"validate.mjs failed ({proc.returncode}): {proc.stderr.strip()}")
    report = json.loads(proc.stdout)
    if "fatal" in report:
        report = {
            "uri": path.name,
            "fatal": report["fatal"],
            "issues": {
                "numErrors": 1, "numWarnings": 0, "numInfos": 0, "numHints": 0,
                "messages": [{"code": "VALIDATOR_FATAL", "message": report["fatal"], "severity": 0}],
                "truncated": False,
            },
        }
    return report


KTX2_ID = b"\xabKTX 20\xbb\r\n\x1a\n"
MODEL = {163: "etc1s", 166: "uastc"}       # KHR_DF_MODEL_ETC1S, KHR_DF_MODEL_UASTC
TRANSFER = {1: "linear", 2: "srgb"}         # KHR_DF_TRANSFER_LINEAR, KHR_DF_TRANSFER_SRGB
SCHEME = {0: "none", 1: "basislz", 2: "zstd"}


def ktx2_header(data: bytes) -> dict:
    """The KTX2 header, level index and basic data format descriptor, read by the specification's layout."""
    assert data[:12] == KTX2_ID, data[:12]
    vk, type_size, w, h, d, layers, faces, levels, scheme = struct.unpack_from("<9I", data, 12)
    dfd_off, dfd_len, kvd_off, kvd_len = struct.unpack_from("<4I", data, 48)
    sgd_off, sgd_len = struct.unpack_from("<2Q", data, 64)
    index = [struct.unpack_from("<3Q", data, 80 + 24 * i) for i in range(levels)]
    model, primaries, transfer, flags = struct.unpack_from("<4B", data, dfd_off + 4 + 8)
    return {"vkFormat": vk, "width": w, "height": h, "depth": d, "layers": layers, "faces": faces,
            "levels": levels, "scheme": SCHEME.get(scheme, scheme), "model": MODEL.get(model, model),
            "transfer": TRANSFER.get(transfer, transfer), "index": index, "size": len(data)}


def decode_ktx2(path: str | os.PathLike, workdir: str | os.PathLike, timeout: float = 300) -> tuple[dict, list]:
    """Decode a .ktx2 file with the Basis Universal transcoder of the three package (js/ktx2_decode.mjs):
    (its info: width, height, levels, uastc, sizes, gpu_bytes; the RGBA8 image (H, W, 4) of every level)."""
    node = require_node_packages("three")
    prefix = Path(workdir) / (Path(path).stem + ".dec")
    proc = subprocess.run([node, str(JS_DIR / "ktx2_decode.mjs"), str(Path(path).resolve()), str(prefix)],
                          capture_output=True, text=True, timeout=timeout, cwd=JS_DIR)
    if proc.returncode != 0:
        raise RuntimeError(f"ktx2_decode.mjs failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    info = json.loads(proc.stdout)
    levels = [np.fromfile(f"{prefix}.{i}.rgba", np.uint8).reshape(h, w, 4) for i, (w, h) in enumerate(info["sizes"])]
    return info, levels


def assert_valid_gltf(path: str | os.PathLike, *, allow_warnings: bool = False) -> dict:
    """Validate ``path``; fail with the issue list unless it has 0 errors (and 0 warnings).

    Returns the report, so a test can check infos and hints too.
    """
    report = validate_gltf(path)
    issues = report["issues"]
    bad = issues["numErrors"] > 0 or (not allow_warnings and issues["numWarnings"] > 0)
    if bad:
        lines = "\n  ".join(issue_summary(report, max_severity=1 if not allow_warnings else 0))
        raise AssertionError(
            f"glTF-Validator: {issues['numErrors']} errors, {issues['numWarnings']} warnings "
            f"in {path}:\n  {lines}")
    return report


def issue_summary(report: dict, max_severity: int = 3) -> list[str]:
    """Human-readable lines 'SEVERITY CODE pointer: message' of a report."""
    names = {0: "ERROR", 1: "WARNING", 2: "INFO", 3: "HINT"}
    out = []
    for m in report["issues"]["messages"]:
        if m["severity"] <= max_severity:
            where = m.get("pointer", m.get("offset", ""))
            out.append(f"{names.get(m['severity'], m['severity'])} {m['code']} {where}: {m['message']}")
    return out


# --------------------------------------------------------------------------
# Camera (shared by the browser and the Python ground truth)


def _normalize(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Camera:
    """A three.js camera: ``position`` looking at ``target`` with ``up``.

    Perspective with vertical field of view ``fov`` (degrees), or orthographic
    when ``half_height`` is given (world units from the view centre to the top
    edge).  The aspect ratio is the canvas's.
    """

    position: tuple = (1.6, 1.25, 2.1)
    target: tuple = (0.0, 0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)
    fov: float = 40.0
    half_height: float | None = None
    near: float = 0.01
    far: float = 100.0

    @classmethod
    def framing(cls, bounds, direction=(1.0, 0.8, 1.3), fov=40.0, margin=1.1,
                orthographic=False, up=(0.0, 1.0, 0.0)) -> "Camera":
        """A camera seeing the whole axis-aligned ``bounds`` (2x3) from ``direction``."""
        bounds = np.asarray(bounds, dtype=np.float64)
        center = bounds.mean(axis=0)
        radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0])) * margin
        d = _normalize(direction)
        if orthographic:
            dist = 3.0 * radius
            return cls(tuple(center + d * dist), tuple(center), tuple(up), fov, radius,
                       near=dist * 0.01, far=dist * 3)
        dist = radius / math.sin(math.radians(fov) / 2)
        return cls(tuple(center + d * dist), tuple(center), tuple(up), fov, None,
                   near=max(dist - radius * 2, dist * 1e-3), far=dist + radius * 2)

    def to_json(self) -> dict:
        d = {
            "type": "orthographic" if self.half_height is not None else "perspective",
            "position": [float(x) for x in self.position],
            "target": [float(x) for x in self.target],
            "up": [float(x) for x in self.up],
            "fov": float(self.fov),
            "near": float(self.near),
            "far": float(self.far),
        }
        if self.half_height is not None:
            d["halfHeight"] = float(self.half_height)
        return d

    def basis(self):
        """(right, up, back) unit vectors, as three.js Object3D.lookAt builds them."""
        back = _normalize(np.subtract(self.position, self.target))
        right = np.cross(self.up, back)
        if np.linalg.norm(right) < 1e-12:  # up parallel to view: three.js nudges z
            right = np.cross(self.up, back + np.array([0.0, 0.0, 1e-4]))
        right = _normalize(right)
        up = np.cross(back, right)
        return right, up, back

    def rays(self, pixels, width: int, height: int):
        """World-space rays through pixel centres.

        ``pixels`` is (N, 2) of (x=column, y=row) in the screenshot (row 0 at
        the top).  Returns (origins, directions), each (N, 3).
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        ndc_x = (px[:, 0] + 0.5) / width * 2.0 - 1.0
        ndc_y = 1.0 - (px[:, 1] + 0.5) / height * 2.0
        aspect = width / height
        right, up, back = self.basis()
        pos = np.asarray(self.position, dtype=np.float64)
        if self.half_height is None:
            t = math.tan(math.radians(self.fov) / 2.0)
            dirs = (ndc_x[:, None] * t * aspect) * right + (ndc_y[:, None] * t) * up - back
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            origins = np.broadcast_to(pos, dirs.shape).copy()
        else:
            h = self.half_height
            origins = pos + (ndc_x[:, None] * h * aspect) * right + (ndc_y[:, None] * h) * up
            dirs = np.broadcast_to(-back, origins.shape).copy()
        return origins, dirs

    def project(self, points, width: int, height: int):
        """World points (N, 3) -> screenshot pixel coordinates (N, 2) (x, y), continuous."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.asarray(self.position)
        right, up, back = self.basis()
        xc, yc, zc = p @ right, p @ up, p @ back
        aspect = width / height
        if self.half_height is None:
            t = math.tan(math.radians(self.fov) / 2.0)
            ndc_x = xc / (-zc * t * aspect)
            ndc_y = yc / (-zc * t)
        else:
            ndc_x = xc / (self.half_height * aspect)
            ndc_y = yc / self.half_height
        return np.stack([(ndc_x + 1) / 2 * width, (1 - ndc_y) / 2 * height], axis=1)


DEFAULT_CAMERA = Camera()


# --------------------------------------------------------------------------
# Browser rendering


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - stdlib signature
        pass

    def end_headers(self):
        self.send_header("Cache-Control", "no-store")
        super().end_headers()


@contextlib.contextmanager
def serve_directory(root: str | os.PathLike):
    """Serve ``root`` over http on 127.0.0.1 (a free port) in a thread; yields the base URL."""
    handler = functools.partial(_QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, name="woodbake-http", daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def _kind_of(path: Path, kind: str | None) -> str:
    if kind is None:
        kind = path.suffix.lower().lstrip(".")
    kind = kind.lower()
    if kind not in ("glb", "gltf", "obj"):
        raise ValueError(f"unsupported asset kind {kind!r} for {path}")
    return kind


def _size_of(size) -> tuple[int, int]:
    if isinstance(size, (int, np.integer)):
        return int(size), int(size)
    w, h = size
    return int(w), int(h)


@dataclass
class RenderJob:
    asset: str | os.PathLike
    kind: str | None = None
    size: int | tuple[int, int] = 256
    camera: Camera = field(default_factory=Camera)
    background: tuple[int, int, int] = (0, 0, 0)
    filter: str = "nearest"
    side: str = "front"  # 'front' (back faces culled) or 'double'
    name: str | None = None  # file name stem for keep_dir
    lit: bool = False        # the file's PBR material (as MeshPhysicalMaterial) under lights, not unlit
    normal_map: bool = True  # lit: keep the material's normal map (False: drop it)


def render_many(jobs: Sequence[RenderJob], *, timeout: float = 60.0, keep_dir=None,
                return_info: bool = False):
    """Render several assets in one Chromium launch; returns a list of (H, W, 3) uint8.

    With ``return_info`` a list of (image, info) pairs, info being what the
    page reported (``glRenderer``, ``meshes``, ``textured``, ``console``...).
    ``keep_dir``: also copy the screenshots there (<job.name or render_i>.png).
    """
    from PIL import Image

    node = require_node_packages("playwright-core", "three")
    chromium = chromium_executable()
    with tempfile.TemporaryDirectory(prefix="woodbake-render-") as tmp:
        tmp = Path(tmp)
        site = tmp / "site"
        site.mkdir()
        shutil.copy(JS_DIR / "render.html", site / "render.html")
        os.symlink(NODE_MODULES / "three", site / "three")
        (site / "assets").mkdir()
        spec_jobs = []
        for i, job in enumerate(jobs):
            asset = Path(job.asset).resolve()
            if not asset.is_file():
                raise FileNotFoundError(asset)
            # The asset's folder, so sidecar files (.mtl, textures, .bin) resolve.
            os.symlink(asset.parent, site / "assets" / str(i))
            w, h = _size_of(job.size)
            spec_jobs.append({
                "out": str(tmp / f"render_{i}.png"),
                "config": {
                    "asset": f"/assets/{i}/{asset.name}",
                    "kind": _kind_of(asset, job.kind),
                    "width": w, "height": h,
                    "background": [int(c) for c in job.background],
                    "filter": job.filter,
                    "side": job.side,
                    "camera": job.camera.to_json(),
                    **({"lit": True, "normalMap": bool(job.normal_map)} if job.lit else {}),
                },
            })
        with serve_directory(site) as base_url:
            spec = {"chromium": chromium, "baseUrl": base_url,
                    "timeoutMs": int(timeout * 1000), "jobs": spec_jobs}
            (tmp / "jobs.json").write_text(json.dumps(spec))
            proc = subprocess.run([node, str(JS_DIR / "render.mjs"), str(tmp / "jobs.json")],
                                  capture_output=True, text=True, cwd=JS_DIR,
                                  timeout=timeout * (len(jobs) + 1) + 30)
        try:
            result = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            raise RuntimeError(f"render.mjs failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        if not result.get("ok"):
            raise RuntimeError("browser render failed:\n" + json.dumps(result, indent=1)
                               + "\n" + proc.stderr)
        out = []
        for i, res in enumerate(result["results"]):
            with Image.open(res["out"]) as im:
                img = np.asarray(im.convert("RGB")).copy()
            w, h = _size_of(jobs[i].size)
            if img.shape[:2] != (h, w):
                raise RuntimeError(f"screenshot is {img.shape[1]}x{img.shape[0]}, wanted {w}x{h}")
            if keep_dir is not None:
                Path(keep_dir).mkdir(parents=True, exist_ok=True)
                stem = jobs[i].name or f"render_{i}"
                shutil.copy(res["out"], Path(keep_dir) / f"{stem}.png")
            res["chromiumVersion"] = result.get("chromiumVersion")
            out.append((img, res) if return_info else img)
        return out


def render_in_browser(asset_path: str | os.PathLike, kind: str | None = None, size=256,
                      camera: Camera | None = None, background=(0, 0, 0),
                      filter: str = "nearest", side: str = "front",
                      timeout: float = 60.0) -> np.ndarray:
    """Render one .glb/.gltf/.obj unlit in headless Chromium; (H, W, 3) uint8 screenshot.

    ``kind`` defaults to the file extension; ``size`` is an int (square) or
    (width, height); ``camera`` a :class:`Camera` (default ``DEFAULT_CAMERA``).
    """
    job = RenderJob(asset_path, kind, size, camera or DEFAULT_CAMERA, tuple(background), filter, side)
    return render_many([job], timeout=timeout)[0]


# --------------------------------------------------------------------------
# Ground truth by ray casting


def texture_of(mesh) -> np.ndarray:
    """The base-colour texture of a trimesh mesh with TextureVisuals, as (H, W, 3) uint8."""
    mat = mesh.visual.material
    img = getattr(mat, "baseColorTexture", None)
    if img is None:
        img = getattr(mat, "image", None)
    if img is None:
        raise ValueError("mesh material has no texture image")
    return np.asarray(img.convert("RGB"))


def nearest_texel(uv: np.ndarray, tex_shape) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) of the texel GL's NEAREST filter picks for V-up ``uv`` (N, 2)."""
    h, w = tex_shape[:2]
    uv = np.asarray(uv, dtype=np.float64)
    col = np.clip(np.floor(uv[:, 0] * w), 0, w - 1).astype(int)
    row = np.clip(np.floor((1.0 - uv[:, 1]) * h), 0, h - 1).astype(int)
    return row, col


def neighbourhood_match(tex: np.ndarray, uv: np.ndarray, got: np.ndarray, tol: int) -> np.ndarray:
    """Whether each colour of `got` equals (within tol) a texel of the 3x3 around the nearest texel of `uv`."""
    row, col = nearest_texel(uv, tex.shape)
    h, w = tex.shape[:2]
    ok = np.zeros(len(uv), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            t = tex[np.clip(row + dr, 0, h - 1), np.clip(col + dc, 0, w - 1)].astype(int)
            ok |= np.abs(t - got).max(axis=1) <= tol
    return ok


def ray_triangle_hits(triangles: np.ndarray, origins: np.ndarray, dirs: np.ndarray,
                      cull_back: bool = False, chunk_pairs: int = 4_000_000):
    """Nearest hit of each ray on a triangle soup (Moller-Trumbore, numpy).

    ``triangles`` (F, 3, 3); ``origins``/``dirs`` (N, 3).  With ``cull_back``
    only front faces count (counter-clockwise seen from the ray's origin, as
    three.js FrontSide).  Returns (t (N,), face (N,), bary (N, 3)), with
    t = inf and face = -1 for misses.  Brute force over rays x triangles, in
    chunks; :func:`raycast` first bins triangles by screen tile.  Used instead
    of trimesh's ``mesh.ray``, which needs the optional rtree or embree.
    """
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    o_all = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d_all = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    n, f = len(o_all), len(tri)
    t_best = np.full(n, np.inf)
    face = np.full(n, -1, dtype=np.int64)
    bary = np.zeros((n, 3))
    if n == 0 or f == 0:
        return t_best, face, bary
    v0 = tri[:, 0]
    e1 = tri[:, 1] - v0
    e2 = tri[:, 2] - v0
    eps = 1e-14
    step = max(1, chunk_pairs // f)
    for i in range(0, n, step):
        o = o_all[i:i + step, None, :]
        d = d_all[i:i + step, None, :]
        p = np.cross(d, e2[None])
        det = np.einsum("rfk,fk->rf", p, e1)   # = -dot(d, e1 x e2): > 0 for a front face
        ok = (det > eps) if cull_back else (np.abs(det) > eps)
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - v0[None]
        u = np.einsum("rfk,rfk->rf", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rfk,rfk->rf", d, q) * inv
        t = np.einsum("fk,rfk->rf", e2, q) * inv
        good = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9) & (t > 1e-9)
        t = np.where(good, t, np.inf)
        k = np.argmin(t, axis=1)
        rows = np.arange(len(k))
        tk = t[rows, k]
        hit = np.isfinite(tk)
        sl = slice(i, i + len(k))
        t_best[sl] = tk
        face[sl] = np.where(hit, k, -1)
        uk, vk = u[rows, k], v[rows, k]
        bary[sl] = np.where(hit[:, None], np.stack([1 - uk - vk, uk, vk], axis=1), 0.0)
    return t_best, face, bary


def raycast(mesh, camera: Camera, pixels, size, side: str = "front", tile: int = 16):
    """Rays through screen ``pixels`` ((N, 2) as x, y; centres at +0.5) against ``mesh``.

    ``side`` 'front' (back faces culled, as the browser render's default) or
    'double'.  Returns (t (N,), face (N,), bary (N, 3)) like
    :func:`ray_triangle_hits`; triangles are binned by ``tile``-pixel screen
    tiles first, so meshes of many thousand triangles stay fast.
    """
    w, h = _size_of(size)
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    origins, dirs = camera.rays(pixels, w, h)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    tris = verts[faces]
    cull = {"front": True, "double": False}[side]
    n = len(pixels)
    t_all = np.full(n, np.inf)
    face_all = np.full(n, -1, dtype=np.int64)
    bary_all = np.zeros((n, 3))
    if n == 0 or len(faces) == 0:
        return t_all, face_all, bary_all

    # Screen-space bounding boxes of the triangles (conservative: a triangle
    # with a corner at or behind the camera plane covers the whole screen).
    _, _, back = camera.basis()
    depth = (np.asarray(camera.position) - verts) @ back  # > 0 in front of the camera
    with np.errstate(divide="ignore", invalid="ignore"):
        sv = camera.project(verts, w, h)
    fs = sv[faces]  # (F, 3, 2)
    lo = fs.min(axis=1) - 1.0
    hi = fs.max(axis=1) + 1.0
    if camera.half_height is None:
        unsafe = (depth[faces] <= 1e-9).any(axis=1) | ~np.isfinite(fs).all(axis=(1, 2))
        lo[unsafe] = -np.inf
        hi[unsafe] = np.inf

    screen = pixels + 0.5
    tx = np.floor(screen[:, 0] / tile).astype(np.int64)
    ty = np.floor(screen[:, 1] / tile).astype(np.int64)
    key = tx * 1_000_003 + ty
    order = np.argsort(key, kind="stable")
    uniq, starts = np.unique(key[order], return_index=True)
    ends = np.append(starts[1:], n)
    for s0, s1 in zip(starts, ends):
        idx = order[s0:s1]
        x0, y0 = screen[idx].min(axis=0)
        x1, y1 = screen[idx].max(axis=0)
        sel = np.nonzero((hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1))[0]
        if len(sel) == 0:
            continue
        t, f, b = ray_triangle_hits(tris[sel], origins[idx], dirs[idx], cull_back=cull)
        got = f >= 0
        t_all[idx[got]] = t[got]
        face_all[idx[got]] = sel[f[got]]
        bary_all[idx[got]] = b[got]
    return t_all, face_all, bary_all


def raycast_uv(mesh, camera: Camera, pixels, size, side: str = "front"):
    """Cast rays through ``pixels`` (N, 2 as x, y); returns (hit mask (N,), uv (N, 2), face (N,)).

    ``mesh``: a trimesh.Trimesh whose ``visual.uv`` holds per-vertex UVs
    (V up, as trimesh keeps them).  Uses the nearest hit along each ray.
    """
    pixels = np.asarray(pixels).reshape(-1, 2)
    _, face, bary = raycast(mesh, camera, pixels, size, side=side)
    hit = face >= 0
    uv = np.full((len(pixels), 2), np.nan)
    if hit.any():
        faces = np.asarray(mesh.faces)
        vuv = np.asarray(mesh.visual.uv, dtype=np.float64)
        uv[hit] = np.einsum("ij,ijk->ik", bary[hit], vuv[faces[face[hit]]])
    return hit, uv, face


def expected_colors(mesh, camera: Camera, pixels, size, texture: np.ndarray | None = None,
                    background=(0, 0, 0), side: str = "front"):
    """Ground-truth colours of screen ``pixels`` for an unlit, nearest-sampled render.

    Returns (colors (N, 3) uint8, hit (N,) bool, uv (N, 2), face (N,)); pixels
    that miss the mesh get ``background``.
    """
    tex = texture_of(mesh) if texture is None else np.asarray(texture)[..., :3]
    hit, uv, face = raycast_uv(mesh, camera, pixels, size, side=side)
    colors = np.tile(np.asarray(background, dtype=np.uint8), (len(hit), 1))
    if hit.any():
        row, col = nearest_texel(uv[hit], tex.shape)
        colors[hit] = tex[row, col]
    return colors, hit, uv, face


def min_texel_distance(colors: np.ndarray, texture: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """For each colour (N, 3), the Euclidean RGB distance to the nearest texel colour."""
    palette = np.unique(np.asarray(texture)[..., :3].reshape(-1, 3), axis=0).astype(np.float32)
    colors = np.asarray(colors, dtype=np.float32).reshape(-1, 3)
    out = np.empty(len(colors), dtype=np.float32)
    try:
        from scipy.spatial import cKDTree
    except ImportError:
        cKDTree = None
    if cKDTree is not None:
        out[:] = cKDTree(palette).query(colors)[0]
        return out
    for i in range(0, len(colors), chunk):
        c = colors[i:i + chunk]
        d2 = ((c[:, None, :] - palette[None, :, :]) ** 2).sum(-1)
        out[i:i + chunk] = np.sqrt(d2.min(axis=1))
    return out


def grid_pixels(size, step: int = 8, offset: int | None = None) -> np.ndarray:
    """Pixel (x, y) positions on a regular grid over a canvas of ``size``."""
    w, h = _size_of(size)
    o = step // 2 if offset is None else offset
    xs, ys = np.meshgrid(np.arange(o, w, step), np.arange(o, h, step))
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def uv_charts(mesh) -> np.ndarray:
    """Per-face chart label: faces joined by edges whose vertices (and so UVs) are shared.

    trimesh keeps vertices apart where UVs differ, so on a loaded textured
    mesh these components are the UV charts, bounded by the seams.
    """
    import trimesh

    return trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))


def interior_pixels(mesh, camera: Camera, pixels, size, margin: float = 1.5,
                    depth_tol: float = 4.0, side: str = "front"):
    """Of ``pixels``, those clear of silhouettes, occlusion edges and UV seams.

    A pixel is kept when the rays through it and through 8 points ``margin``
    pixels around it all hit the mesh, all in the same UV chart
    (:func:`uv_charts`), at depths within ``depth_tol`` x margin pixel
    footprints of each other.  There, rasterisation and the ray cast agree on
    the texel (edges, where either may pick the other side, are left out).
    """
    w, h = _size_of(size)
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    offs = np.array([[0, 0], [-margin, 0], [margin, 0], [0, -margin], [0, margin],
                     [-margin, -margin], [margin, margin], [-margin, margin], [margin, -margin]])
    allp = (pixels[:, None, :] + offs[None]).reshape(-1, 2)
    t, face, _ = raycast(mesh, camera, allp, (w, h), side=side)
    t = t.reshape(len(pixels), -1)
    face = face.reshape(len(pixels), -1)
    hit = (face >= 0).all(axis=1)
    charts = uv_charts(mesh)
    chart = np.where(face >= 0, charts[np.maximum(face, 0)], -1)
    same_chart = (chart == chart[:, :1]).all(axis=1)
    if camera.half_height is None:
        footprint = t[:, :1] * 2.0 * math.tan(math.radians(camera.fov) / 2.0) / h
    else:
        footprint = np.full((len(pixels), 1), 2.0 * camera.half_height / h)
    with np.errstate(invalid="ignore"):
        smooth = (np.abs(t - t[:, :1]) <= depth_tol * margin * footprint).all(axis=1)
    keep = hit & same_chart & smooth
    return pixels[keep].astype(int)


# --------------------------------------------------------------------------
# Sample assets (until woodbake's own bakes are used)

CELL = 64
TEXTURE_CELLS = (2, 4)  # rows, cols


def make_test_texture() -> np.ndarray:
    """A 256x128 RGB texture of 8 cells of 64x64: flat colours, a checker and gradients.

    The box uses six of them (see :func:`textured_box`).  No colour is near black or white, so object pixels separate from either
    background.
    """
    rows, cols = TEXTURE_CELLS
    img = np.zeros((rows * CELL, cols * CELL, 3), dtype=np.uint8)

    def cell(r, c):
        return img[r * CELL:(r + 1) * CELL, c * CELL:(c + 1) * CELL]

    ramp = np.linspace(40, 240, CELL).round().astype(np.uint8)
    cell(0, 0)[:] = (220, 40, 40)
    cell(0, 1)[:] = (40, 200, 60)
    g = cell(0, 2)
    g[..., 0] = ramp[None, :]
    g[..., 1] = 120
    g[..., 2] = 200
    cell(1, 0)[:] = (50, 70, 230)
    yy, xx = np.mgrid[0:CELL, 0:CELL]
    checker = ((yy // 8 + xx // 8) % 2).astype(bool)
    c = cell(1, 1)
    c[checker] = (240, 220, 40)
    c[~checker] = (150, 60, 170)
    g = cell(1, 2)
    g[..., 0] = 200
    g[..., 1] = ramp[:, None]
    g[..., 2] = 120
    cell(0, 3)[:] = (170, 170, 60)
    g = cell(1, 3)
    g[..., 0] = ramp[None, :]
    g[..., 1] = ramp[::-1][:, None]
    g[..., 2] = 90
    return img


def textured_box(texture: np.ndarray | None = None, margin: int = 6):
    """A unit box (24 unshared corners) whose 6 faces each map to one texture cell.

    Each face's UVs cover its cell less ``margin`` texels on every side, so
    nearest sampling never bleeds across cells.  Returns a trimesh.Trimesh
    with TextureVisuals and a PBRMaterial (metallic 0, roughness 0.6).
    """
    import trimesh
    from PIL import Image

    tex = make_test_texture() if texture is None else np.asarray(texture, dtype=np.uint8)
    th, tw = tex.shape[:2]
    mesh = trimesh.creation.box()
    mesh.unmerge_vertices()
    normals = mesh.face_normals
    uv = np.zeros((len(mesh.vertices), 2))
    # face id -> (cell row, cell col); in-plane axes (a to the right, b up) seen from outside
    layout = {
        (0, +1): ((0, 0), lambda p: (-p[:, 2], p[:, 1])),
        (0, -1): ((0, 1), lambda p: (p[:, 2], p[:, 1])),
        (1, +1): ((0, 2), lambda p: (p[:, 0], -p[:, 2])),
        (1, -1): ((1, 0), lambda p: (p[:, 0], p[:, 2])),
        (2, +1): ((1, 1), lambda p: (p[:, 0], p[:, 1])),
        (2, -1): ((1, 2), lambda p: (-p[:, 0], p[:, 1])),
    }
    inner = CELL - 2 * margin
    for fi, face in enumerate(mesh.faces):
        axis = int(np.argmax(np.abs(normals[fi])))
        sign = 1 if normals[fi][axis] > 0 else -1
        (cr, cc), proj = layout[(axis, sign)]
        a, b = proj(mesh.vertices[face])
        x = cc * CELL + margin + (a + 0.5) * inner        # texel columns
        y = cr * CELL + margin + (0.5 - b) * inner        # texel rows, 0 at top
        uv[face, 0] = x / tw
        uv[face, 1] = 1.0 - y / th                          # V up
    material = trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.fromarray(tex), metallicFactor=0.0, roughnessFactor=0.6)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return mesh


__all__: Iterable[str] = [
    "Camera", "DEFAULT_CAMERA", "RenderJob", "validate_gltf", "assert_valid_gltf", "issue_summary",
    "render_in_browser", "render_many", "expected_colors",
    "raycast", "raycast_uv", "ray_triangle_hits", "nearest_texel", "texture_of", "min_texel_distance", "grid_pixels",
    "interior_pixels", "uv_charts", "have_browser", "require_node_packages", "chromium_executable",
    "serve_directory", "make_test_texture", "textured_box",
]
