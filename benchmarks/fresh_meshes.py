"""Meshes the unwrap was not tuned on, gathered into one folder for benchmarks/corpus.py: public
scans and models from alecjacobson/common-3d-test-models (listed here by SHA-256, copied from a
local clone; the files are not in this repository) and assets made here with trimesh.

    git clone https://github.com/alecjacobson/common-3d-test-models CLONE
    python benchmarks/fresh_meshes.py OUT [--from CLONE]
    python benchmarks/corpus.py -r 2048 --samples 1 OUT
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
from pathlib import Path

import trimesh

REPO = "https://github.com/alecjacobson/common-3d-test-models"
FETCHED = (   # data/NAME of its main branch (December 2026) and its SHA-256; the ones also in the corpus left out
    ("woody.obj",
     "8f9c1657fd4ed2e5d5cc0f65ae35ff49d338cf09ae51f57c496353c0b2c53209"),
    ("beetle.obj",
     "46ee9dcbec84b8d1b8f0d743ab1c91b1ed81378672fc0516e7afff5172d7c9b7"),
    ("cow.obj",
     "69afce548640bc2beb0c44894d1a24d5766cc9cd3fd74f3ec55b4e229104b23f"),
    ("alligator.obj",
     "108a1f4319e4a069b2bfbee3b5f278551501d75c473bb705c62e2bef872ad544"),
    ("homer.obj",
     "b20b1391fd62964f65703d748514d86d747d1202d38e55e0f1addac7a5a10e8b"),
    ("cheburashka.obj",
     "b2ac59bc1112f1b3e086ac0285d9be7fdefef278a32151a79e650414b2244f3f"),
    ("rocker-arm.obj",
     "590257e6d01e689354821d807854306c3bfbb02d9cca73404d5a4924f105c287"),
    ("beetle-alt.obj",
     "4528700590e20363b27e8ab77a4af6199a59b94ab6b849c9ba5a4a36f7c5b8cd"),
    ("beast.obj",
     "74c5fecd883b761bc1b2bb6c82fe94d3b3b450297ab561e83c0e63c7ed46abe8"),
    ("nefertiti.obj",
     "19e39748b145092878cc4faafd050505eb5991c5d3e497be2b4575673fa87968"),
    ("ogre.obj",
     "b72e270246ec3bd91bd8e082c4acf462352680f09067813322903b4e1a3f6967"),
)


def _at(x, y, z):
    return trimesh.transformations.translation_matrix((x, y, z))


def made_here() -> dict[str, trimesh.Trimesh]:
    """Assets made for this check: a bench of separate boards (seat, four legs, two stretchers), a pipe
    (annulus) and a cone: boards, a thin-walled tube and a fan of slivers."""
    parts = [trimesh.creation.box((1.2, 0.35, 0.04), _at(0, 0, 0.45))]
    for x in (-0.55, 0.55):
        parts += [trimesh.creation.box((0.05, 0.05, 0.43), _at(x, y, 0.215)) for y in (-0.14, 0.14)]
        parts.append(trimesh.creation.box((0.03, 0.28, 0.04), _at(x, 0, 0.12)))
    return {"gen_bench.obj": trimesh.util.concatenate(parts),
            "gen_pipe.obj": trimesh.creation.annulus(0.3, 0.35, 2.0, sections=48),
            "gen_cone.obj": trimesh.creation.cone(0.4, 1.2, sections=40)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--from", dest="clone", type=Path, help=f"a clone of {REPO}")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, mesh in made_here().items():
        mesh.export(args.out / name)
    if args.clone:
        for name, digest in FETCHED:
            data = subprocess.run(["git", "-C", str(args.clone), "show", f"HEAD:data/{name}"],
                                  capture_output=True, check=True).stdout
            got = hashlib.sha256(data).hexdigest()
            if got != digest:
                print(f"{name}: SHA-256 {got}, expected {digest}: not copied", file=sys.stderr)
                continue
            (args.out / name).write_bytes(data)
    print(f"wrote {len(list(args.out.iterdir()))} meshes to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
