"""The measures of eq. 7 by synthesis over seeds: the seed sweeps of docs/specimens.md.

    python benchmarks/synthesis_measures.py [--c 2] [--seeds 8] [--cols 256] SPECIMEN [SPECIMEN ...]
    PYTHONPATH=<another checkout> python benchmarks/synthesis_measures.py ...   (run from outside a checkout)

SPECIMEN is a bundled name or a photo's path. Per seed, for the enlarged specimen's extension (`--cols`
px of radius beyond the usable radius, all C x H rows, each half of the log looked up as a bake looks
it up, `synthesis.lookup`) against the specimen's rim zone (each half, less a photo's frame lines): the repetition re-rise of each
half, the row-mean step over the rim's (windows of the rim's height, their median; and all rows at
once) and the ring frequency (both halves pooled; the extension in strips of the rim's width, where
the tree has `measure.ring_frequency_in_strips`); then the range over the seeds. The tests check seed
0 (tests/specimen/test_synthmap.py); this shows how much a maximum-type measure moves with the seed.
"""

from __future__ import annotations

import argparse

import numpy as np

from bake.specimen import library as sp
from bake.specimen import measure as me
from bake.specimen import synthesis
from bake.specimen.synthesis_rings import frame_rows

STRIPS = getattr(me, "ring_frequency_in_strips", None)     # older trees: the frequency is not shown


def sides(spec, smap, c: float, n: int):
    """The extension's right (theta 0) and left (theta pi) halves, rows z bottom-up, radii outward."""
    z = np.arange(int(c * spec.height)) + 0.5 - 0.5 * c * spec.height
    r = spec.usable_radius + np.arange(n)[None, :] + 0.5
    return [synthesis.lookup(spec.pixels, spec.uc, smap, r, z[:, None], wt) for wt in (0.0, 1.0)]


def measures(spec, c: float, seed: int, n: int) -> dict:
    smap = synthesis.build(spec.pixels, spec.uc, c, seed=seed)
    lo, hi = smap.rim
    u = int(round(spec.uc))
    f0, f1 = frame_rows(spec.pixels)
    wood = spec.pixels[f0:spec.height - f1]           # a photo's frame lines are no wood
    rims = (wood[:, u + lo:u + hi], wood[:, u - hi:u - lo][:, ::-1])
    ext = sides(spec, smap, c, n)
    hr = spec.height
    step = [me.row_mean_step(r) for r in rims]
    out = {"rerise": [(me.repetition_rerise(r), me.repetition_rerise(e)) for r, e in zip(rims, ext)],
           "step_windowed": [float(np.median([me.row_mean_step(e[i * hr:(i + 1) * hr]) for i in range(e.shape[0] // hr)]))
                             / s for e, s in zip(ext, step)],
           "step_all": [me.row_mean_step(e) / s for e, s in zip(ext, step)]}
    if STRIPS is not None:
        hp = max(8.0, (hi - lo) / 8)
        fr = sum(me.ring_frequency(r, highpass_px=hp) for r in rims)
        out["rings"] = sum(STRIPS(e, hi - lo, hp) for e in ext) / fr - 1.0
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specimens", nargs="+")
    ap.add_argument("--c", type=float, default=2.0)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--cols", type=int, default=256)
    args = ap.parse_args(argv)
    for name in args.specimens:
        spec = sp.load(name)
        rows = [measures(spec, args.c, seed, args.cols) for seed in range(args.seeds)]
        print(f"{name} C={args.c:g} (seeds 0-{args.seeds - 1}; right / left half)")
        for seed, m in enumerate(rows):
            (rr, er), (rl, el) = m["rerise"]
            rings = f"  rings {100 * m['rings']:+.1f} %" if "rings" in m else ""
            print(f"  seed {seed}: re-rise {rr:.3f} -> {er:.3f} / {rl:.3f} -> {el:.3f}   row-mean step "
                  f"{m['step_windowed'][0]:.2f} / {m['step_windowed'][1]:.2f} x windowed, "
                  f"{m['step_all'][0]:.2f} / {m['step_all'][1]:.2f} x all rows{rings}")
        er = [e for m in rows for _, e in m["rerise"]]
        sw = [x for m in rows for x in m["step_windowed"]]
        line = f"  range: re-rise {min(er):.3f}-{max(er):.3f}, windowed step {min(sw):.2f}-{max(sw):.2f} x"
        if STRIPS is not None:
            line += f", rings {100 * min(m['rings'] for m in rows):+.1f} to {100 * max(m['rings'] for m in rows):+.1f} %"
        print(line, flush=True)


if __name__ == "__main__":
    main()
