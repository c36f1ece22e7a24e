#!/usr/bin/env python
"""Hash every output woodbake makes for a fixed matrix of inputs and options (a refactoring check).

Runs the CLI (``python -m bake``) as a user would, on the examples, the bundled specimens and, when
``../shared`` is there, the shared meshes; writes ``{case: {file: sha256}, case/summary: ...}`` as JSON.
Run it once before a change that must not alter behaviour and once after, then ``--compare`` the two:

    python .ci/output_digest.py -o /tmp/before.json          # on the old tree
    python .ci/output_digest.py -o /tmp/after.json           # on the new tree
    python .ci/output_digest.py --compare /tmp/before.json /tmp/after.json

The --json summaries are compared too, without their timings (fields ending in ``_s``), versions and
the temporary folder's name.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "meshes"
SMALL = ["-r", "256", "--samples", "4", "-q", "--json"]

CASES: list[tuple[str, list[str]]] = []
for stem in ("box", "sphere", "torus", "vase"):
    for fmt in ("glb", "gltf", "obj"):
        CASES.append((f"{stem}.{fmt}", [f"examples/{stem}.obj", "-o", f"{{out}}/{stem}.{fmt}"]))
VARIANTS = {
    "revolve": ["--mode", "revolve"], "blend": ["--mode", "blend"], "noperturb": ["--perturb", "none"],
    "terms": ["--perturb", "0.05:3,0.02:7"], "placed": ["--offset", "0.1,-0.05", "--tilt", "7", "--spin", "20"],
    "sat": ["--filter", "sat"], "aniso": ["--filter", "aniso"], "trilinear": ["--filter", "trilinear"],
    "point": ["--filter", "none"], "spp1": ["--samples", "1"], "pad2": ["--padding", "2"],
    "axisx": ["--axis", "x"], "upz": ["--up", "z"], "xatlas": ["--charts", "xatlas"],
    "oak": ["-s", "oak_twisted"], "ash": ["-s", "ash_dense"], "walnut": ["-s", "walnut_knotty"],
    "centre": ["--centre-u", "480"], "flatten": ["--flatten"],
    "bspline": ["--specimen-width", "0.3"], "synthesize": ["--specimen-width", "0.3", "--enlarge", "synthesize"],
    "random": ["--random-placement", "--seed", "5"], "perpart": ["--per-part"], "norepair": ["--no-repair"],
    "unwrap": ["--uv", "unwrap"],
}
for name, extra in VARIANTS.items():
    CASES.append((f"torus-{name}", ["examples/torus.obj", "-o", f"{{out}}/torus-{name}.glb", *extra]))
CASES.append(("batch", ["examples/box.obj", "examples/sphere.obj", "-o", "{out}/batch", "--jobs", "2"]))
if SHARED.is_dir():
    for f in sorted(SHARED.iterdir()):
        if f.suffix.lower() in (".obj", ".ply", ".stl", ".glb", ".gltf", ".off"):
            CASES.append((f"shared-{f.name}", [str(f), "-o", f"{{out}}/shared-{f.stem}.glb"]))


def _clean(obj, tmp: str):
    """The summary without what legitimately changes between runs: timings, versions, the temp folder."""
    if isinstance(obj, dict):
        return {k: _clean(v, tmp) for k, v in obj.items()
                if not (k.endswith("_s") or k in ("timings", "version", "versions", "numba_threads", "seconds",
                                                  "asset_seconds"))}
    if isinstance(obj, list):
        return [_clean(v, tmp) for v in obj]
    if isinstance(obj, str):
        return obj.replace(tmp, "{out}").replace(str(ROOT), "{root}")
    return obj


def _hashes(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run(only: list[str] | None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result: dict = {}
    for name, args in CASES:
        if only and not any(o in name for o in only):
            continue
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "bake", "bake", *[a.replace("{out}", tmp) for a in args], *SMALL]
            p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
            entry: dict = {"rc": p.returncode}
            if p.returncode == 0:
                entry["files"] = _hashes(Path(tmp))
                try:
                    entry["summary"] = _clean(json.loads(p.stdout), tmp)
                except ValueError:
                    entry["stdout"] = p.stdout.replace(tmp, "{out}")
                glbs = sorted(Path(tmp).rglob("*.glb"))
                if glbs and name in ("torus-placed", "box.glb"):
                    png = Path(tmp) / "preview.png"
                    q = subprocess.run([sys.executable, "-m", "bake", "preview", str(glbs[0]), "-o", str(png),
                                        "--size", "200", "-q"], cwd=ROOT, env=env, capture_output=True)
                    entry["preview"] = (hashlib.sha256(png.read_bytes()).hexdigest() if q.returncode == 0
                                        else f"rc {q.returncode}")
            else:
                entry["stderr"] = p.stderr.strip().splitlines()[-1:] if p.stderr else []
            result[name] = entry
            print(f"{name}: rc {p.returncode}, {len(entry.get('files', {}))} files", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s.png"
        p = subprocess.run([sys.executable, "-m", "bake", "specimens", "synth", "--style", "oak_twisted", "--seed", "3",
                            "--width", "128", "--height", "256", "-o", str(out)], cwd=ROOT, env=env, capture_output=True)
        result["specimens-synth"] = {"rc": p.returncode, "files": _hashes(Path(tmp)) if p.returncode == 0 else {}}
    return result


def compare(a: dict, b: dict) -> int:
    bad = 0
    a, b = _clean(a, "\0"), _clean(b, "\0")     # files written by an older version of this script
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            bad += 1
            print(f"DIFFERS: {name}\n  before: {json.dumps(a.get(name))[:400]}\n  after:  {json.dumps(b.get(name))[:400]}")
    print(f"{len(set(a) | set(b)) - bad} cases identical, {bad} differ")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", help="JSON file to write (default: stdout)")
    ap.add_argument("--only", nargs="*", help="run only the cases whose names contain one of these")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    ns = ap.parse_args()
    if ns.compare:
        return compare(*(json.loads(Path(f).read_text()) for f in ns.compare))
    text = json.dumps(run(ns.only), indent=1, sort_keys=True, allow_nan=False)
    if ns.output:
        Path(ns.output).write_text(text + "\n")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
