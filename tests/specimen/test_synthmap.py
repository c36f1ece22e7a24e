"""Eq. 7 by synthesis: the enlarged specimen is synthesised, not tiled, and bounded.

The measures (bake.specimen.measure) compare the extension with the specimen's own rim zone: repetition
along the trunk, block steps of the row mean, ring frequency, and copies of knots. The enlarged
specimen is looked at through `synthesis.materialise` (what `woodbake specimens prepare` writes),
whose agreement with the bake kernel's lookups is tested here too.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

from contract import solid, srgb_encode, to_texture_space
from helpers import SHARED as SHARED_DATA
from helpers import (RICH_CENTRE_U, load_baked, mesh_bounds, psnr, rich_specimen_srgb, seam_rms, surface_samples,
                     synthetic_specimen, texture_lookup, write_png)

from bake.colour import srgb_to_linear
from bake.options import BakeOptions
from bake.pipeline import bake_file
from bake.specimen import library as sp
from bake.specimen import measure as me
from bake.specimen import procedural as synth
from bake.specimen import synthesis
from bake.specimen.synthesis_rings import column_rings
from bake.wood import prefilter
from bake.wood.model import Lookup, prepare_specimen
from bake.wood.prefilter import no_prefilter
from bake.wood.synthesis import (KNOT_PHI, KNOT_R_START, KNOT_RAMP, KNOT_SCALE_X, KNOT_SLOPE, KNOT_SOURCE, KNOT_Z0,
                                 synthesis_points)

SHARED = SHARED_DATA / "specimens"


def _prepared_slice(spec, c, seed=0, ext_cols=512, inner=True):
    """The enlarged specimen's columns from the centre line (`inner`; else from the specimen's
    radius) out to `ext_cols` px of the extension (all rows), its map and centre line."""
    smap = synthesis.build(spec.pixels, spec.uc, c, seed=seed)
    ucr = spec.uc * c
    c0 = int(math.floor(ucr))
    c1 = c0 + int(spec.usable_radius) + ext_cols
    if not inner:
        c0 = c0 + int(spec.usable_radius)
    img, _ = synthesis.materialise(spec.pixels, spec.uc, smap, columns=(c0, c1))
    return smap, img, ucr - c0


def _rim(spec, smap):
    lo, hi = smap.rim
    u = int(round(spec.uc))
    return spec.pixels[:, u + lo:u + hi]


_CACHE: dict = {}


def _case(name, c):
    if (name, c) not in _CACHE:
        _CACHE.clear()                     # one case at a time in memory
        spec = sp.load(name)            # the knots are in the specimen's radius: rendered for the knotty one
        _CACHE[(name, c)] = (spec, *_prepared_slice(spec, c, inner=name == "walnut_knotty"))
    return _CACHE[(name, c)]


@pytest.mark.parametrize("c", [2.0, 3.3])
@pytest.mark.parametrize("name", ["pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"])
def test_extension_is_synthesised_not_tiled(name, c):
    """The synthesis's promise on a bundled specimen (1024 x 2048) enlarged C times: the extension
    (512 px of radius beyond the specimen's, all C x 2048 rows) re-rises along the trunk no more
    than the rim + 0.1, has row-mean steps within 1.2 x the rim's (in windows of the rim's 2048 rows,
    their median; the median over seeds 0-2), the rim's ring frequency within 10 % (read in strips of the rim's width, as the rim
    is), and no knot twice (the specimen's own knots stay, once each)."""
    spec, smap, img, uc = _case(name, c)
    r_in = int(spec.usable_radius)
    ext = img[:, max(0, int(round(uc)) + r_in):]
    rim = _rim(spec, smap)
    rr, er = me.repetition_rerise(rim), me.repetition_rerise(ext)
    # the row-mean step is the largest of some thousand near-Gaussian steps over their median: it
    # grows with the number of rows, so the extension is read in windows of the rim's height (the
    # median over them; a block structure steps in every window); and, a maximum, it varies with the
    # seed (benchmarks/synthesis_measures.py: windowed 0.38-1.17 x over seeds 0-2 and both halves): the
    # median over seeds 0-2
    hr = rim.shape[0]
    rs = me.row_mean_step(rim)
    steps = []
    for seed in (0, 1, 2):
        e = ext if seed == 0 else _prepared_slice(spec, c, seed=seed, inner=False)[1]
        steps.append(float(np.median([me.row_mean_step(e[i * hr:(i + 1) * hr]) for i in range(e.shape[0] // hr)])))
    es = float(np.median(steps))
    hp = max(8.0, rim.shape[1] / 8)
    fr, fe = me.ring_frequency(rim, highpass_px=hp), me.ring_frequency_in_strips(ext, rim.shape[1], hp)
    print(f"{name} C={c}: re-rise {rr:.3f} -> {er:.3f}, step {rs:.2f} -> {es:.2f} (seeds 0-2: "
          f"{', '.join(f'{x / rs:.2f}' for x in steps)} x), rings {fr:.4f} -> {fe:.4f}")
    assert er <= rr + 0.1, (rr, er)
    assert es <= 1.2 * rs, (rs, es)
    assert abs(fe - fr) / fr < 0.10, (fr, fe)
    found = me.knots(img)
    assert me.knot_similarity(img, found) <= 0.9, found
    if name != "walnut_knotty":
        return
    own = me.knots(spec.pixels[:, int(round(spec.uc)):])
    h = spec.height
    inside = [(r, cc) for r, cc in found if abs(r + 0.5 - img.shape[0] / 2) < h / 2 and cc < r_in]
    assert len(inside) >= len(own), (own, found)     # the specimen's knots are still there


def test_measures_catch_tiling_steps_copies_and_ring_scale():
    """The measures can fail: the rim tiled along v re-rises to ~1; blocks of different brightness
    step; a knot pasted twice correlates ~1; the B-spline enlargement's rings are C times too wide."""
    spec = sp.load("walnut_knotty")
    smap = synthesis.build(spec.pixels, spec.uc, 2.0)
    rim = _rim(spec, smap)
    tiled = np.concatenate([rim] * 3, axis=0)
    assert me.repetition_rerise(tiled) > me.repetition_rerise(rim) + 0.5
    blocks = np.concatenate([rim[:512] * g for g in (1.0, 1.08, 0.95, 1.05)], axis=0)
    assert me.row_mean_step(blocks) > 1.2 * me.row_mean_step(rim[:2048])
    own = me.knots(spec.pixels)
    r, c = own[0]
    pasted = spec.pixels.copy()
    pasted[r + 600 - 40:r + 600 + 40, c - 40:c + 40] = spec.pixels[r - 40:r + 40, c - 40:c + 40]
    assert me.knot_similarity(pasted, me.knots(pasted)) > 0.9
    big = sp.enlarge_bspline(spec, 2.0)
    u = int(round(big.uc))
    grown = big.pixels[:, u + 2 * smap.rim[0]:u + 2 * smap.rim[1]]
    hp = max(8.0, rim.shape[1] / 8)
    assert me.ring_frequency(grown, highpass_px=hp) < 0.75 * me.ring_frequency(rim, highpass_px=hp)


def test_middle_is_the_specimen_and_seed_decides():
    """Away from the blends at its border, the middle of the enlarged specimen is the specimen itself,
    pixel for pixel; the same seed gives the same bytes, another seed another extension."""
    spec = synthetic_specimen("walnut_knotty", 512, 768)
    smap = synthesis.build(spec.pixels, spec.uc, 2.0, seed=5)
    img, uc = synthesis.materialise(spec.pixels, spec.uc, smap)
    assert img.shape == (2 * spec.height, 2 * spec.width, 3) and uc == 2 * spec.uc
    cr, cv, ovr, ovv = smap.params.cr, smap.params.cv, smap.params.overlap_r, smap.params.overlap_v
    rmax = int(smap.band[-1] * cr - ovr / 2 - 2)           # inner columns, minus their blend
    zc = int(spec.height / 2 - ovv / 2 - 2)
    hh, u = img.shape[0] // 2, int(uc)
    mid = img[hh - zc:hh + zc, u - rmax:u + rmax]
    ref = spec.pixels[spec.height // 2 - zc:spec.height // 2 + zc, int(spec.uc) - rmax:int(spec.uc) + rmax]
    assert rmax > spec.uc / 2 and np.abs(mid - ref).max() <= 1e-6 * ref.max()
    again, _ = synthesis.materialise(spec.pixels, spec.uc, synthesis.build(spec.pixels, spec.uc, 2.0, seed=5))
    assert np.array_equal(img, again)
    other, _ = synthesis.materialise(spec.pixels, spec.uc, synthesis.build(spec.pixels, spec.uc, 2.0, seed=6))
    assert np.abs(other - img).mean() > 0.01 * img.mean()
    # the extension is mirrored about the centre line, as the specimen's halves are (eq. 1 reads both)
    r_out = int(uc)
    right = img[:, r_out + spec.width // 2:]
    left = img[:, :r_out - spec.width // 2][:, ::-1]
    assert np.abs(right - left[:, :right.shape[1]]).mean() < 0.05 * right.mean()


def _row_dips(img, zone):
    """Per row of `img`'s rows `zone` (slice), how far its mean luminance falls below the median of the
    31 rows round it (fraction: a dark line across the wood is a dip of its darkness)."""
    from scipy import ndimage
    m = me.luminance(img).mean(axis=1)
    ref = ndimage.median_filter(m, size=31, mode="nearest")
    return (1.0 - m / ref)[zone]


def test_the_photos_frame_lines_are_not_read():
    """A photo's end rows that are a frame line (here painted: a dark bottom row, two light top rows)
    are found (`synthesis.frame_rows`) and never read: the enlarged specimen shows no line where its
    cells read the specimen's ends (they are mirrored inside them); read, they show as a dip of
    ~10 % in the row mean. Smooth end gradients of the bundled specimens are no frame."""
    spec = synthetic_specimen("pine_straight", 384, 512)
    px = spec.pixels.copy()
    px[0] *= 0.5
    px[-2:] = np.minimum(px[-2:] * 1.6, 1.0)
    lined = sp.Specimen(pixels=px, path="mem", centre_u=spec.uc)
    assert synthesis.frame_rows(px) == (1, 2)
    assert synthesis.frame_rows(spec.pixels) == (0, 0)
    for name in ("pine_straight", "oak_twisted", "ash_dense", "walnut_knotty"):
        assert synthesis.frame_rows(sp.load(name).pixels) == (0, 0), name
    smap = synthesis.build(lined.pixels, lined.uc, 2.0, seed=1)
    img, _ = synthesis.materialise(lined.pixels, lined.uc, smap)
    dips = _row_dips(img, slice(None))
    read = synthesis.SynthesisMap(**{**smap.__dict__, "params": smap.params._replace(   # the frame read as wood
        first_row=0.5, end_row=lined.height - 0.5)})
    shown = _row_dips(synthesis.materialise(lined.pixels, lined.uc, read)[0], slice(None))
    print(f"largest row dip: {dips.max():.3f} (frame read: {shown.max():.3f})")
    assert shown.max() > 0.08
    assert dips.max() < 0.03


def _join_mismatch(smap):
    """(median inside the specimen's radius, median beyond it) px: how far apart the two taps of each
    cell join along the trunk place the rings of the cell's radii (mean over them; each tap places
    ring k at its source row's tracked position less the column's wander). The specimen's own rows
    read on are no join."""
    cr, cv = smap.params.cr, smap.params.cv
    h = smap.ring_track.shape[0]
    r_in = int(smap.params.r_in)
    inner, outer = [], []
    for a in range(smap.offsets.shape[0]):
        _, rp = column_rings(a, cr, smap.params.overlap_r, smap.shift, r_in, smap.ring_b, smap.ring_track,
                             smap.wander[smap.band[a]])
        if rp.shape[1] == 0:
            continue
        va = np.clip(smap.offsets[a, :-1] + cv, 0, h - 1).astype(int)
        vb = np.clip(smap.offsets[a, 1:], 0, h - 1).astype(int)
        joins = np.abs(va - vb) >= 2
        m = np.abs(rp[va[joins]] - rp[vb[joins]]).mean(axis=1)
        (outer if a >= smap.band[-1] else inner).extend(m.tolist())
    return float(np.median(inner)) if inner else 0.0, float(np.median(outer)) if outer else 0.0


def test_cell_joins_meet_the_rings():
    """Windows are chosen where their rings meet those of the cell below (`synthesis.track_rings`): the
    median ring mismatch at a join (`_join_mismatch`) on pine_straight at C = 3.3 is well
    under that of the same cells reading random windows (measured 0.40 against 0.74 px inside the
    specimen's radius, 0.62 against 0.97 beyond it, which the level-only choice gave)."""
    spec = sp.load("pine_straight")
    smap = synthesis.build(spec.pixels, spec.uc, 3.3, seed=0)
    rng = np.random.default_rng(5)
    offs = smap.offsets.copy()
    cv = smap.params.cv
    moved = np.abs(np.diff(offs, axis=1)) >= 2                    # not the specimen itself read on
    idx = np.nonzero(np.concatenate([moved, np.zeros((offs.shape[0], 1), bool)], axis=1) |
                     np.concatenate([np.zeros((offs.shape[0], 1), bool), moved], axis=1))
    ident = np.zeros(offs.shape, bool)
    for a in range(smap.band[-1]):                       # keep the identity cells: they read in place
        z = smap.params.z0 + smap.phase[a] + np.arange(offs.shape[1]) * cv
        ident[a] = (z >= -0.5 * spec.height - 1e-6) & (z < 0.5 * spec.height - 1e-6)
    pick = ~ident[idx]
    offs[idx[0][pick], idx[1][pick]] = rng.choice(np.unique(smap.offsets[~ident]), int(pick.sum()))
    rand = synthesis.SynthesisMap(**{**smap.__dict__, "offsets": offs})
    (mi, me_), (ri, re_) = _join_mismatch(smap), _join_mismatch(rand)
    print(f"ring mismatch at joins: inside {mi:.2f} px (random windows {ri:.2f}), beyond {me_:.2f} px ({re_:.2f})")
    assert mi < 0.7 * ri and me_ < 0.8 * re_, (mi, ri, me_, re_)


def test_bake_reads_the_prepared_specimen(tmp_path):
    """A bake with --enlarge synthesize (filter none, mode blend) equals the contract's lookups in the
    enlarged specimen `materialise` builds (the same map, evaluated per sample in the kernel)."""
    spec = synthetic_specimen("walnut_knotty", 384, 512)
    path = write_png(tmp_path / "s.png", np.clip(synth.synthesize("walnut_knotty", 3, 384, 512), 0, 1))
    mesh_path = tmp_path / "box.obj"
    trimesh.creation.box((0.8, 0.8, 1.8)).export(mesh_path)
    out = tmp_path / "b.glb"
    summary = bake_file(mesh_path, out, BakeOptions(specimen=str(path), specimen_width=0.5, centre_u=192.0,
                                                    grain="whole", mode="blend", resolution=512, samples=4, uv="unwrap",
                                                    padding=4, filter="none", enlarge="synthesize", seed=2))
    s = summary["specimen"]
    assert s["enlarge_method"] == "synthesize" and s["enlarge"] > 1.5
    assert s["px_per_unit"] == pytest.approx(384 / 0.5)          # ring scale kept
    spec = sp.load(str(path), centre_u=192.0)
    smap = synthesis.build(spec.pixels, spec.uc, s["enlarge"], seed=2)
    big, ucb = synthesis.materialise(spec.pixels, spec.uc, smap)
    mesh, texture = load_baked(out)
    bounds = mesh_bounds(mesh_path)
    pts, uv, _ = surface_samples(mesh, 20000, seed=5)
    tpts = to_texture_space(pts, bounds, summary["placement"]["axis"], s["px_per_unit"])
    want = solid(tpts, big, "blend", (), centre_u=ucb)
    got = texture_lookup(texture, uv)
    value = psnr(srgb_encode(got), srgb_encode(want))
    plain = psnr(srgb_encode(got), srgb_encode(solid(tpts, spec.pixels, "blend", (), centre_u=spec.uc)))
    print(f"bake vs prepared specimen: {value:.1f} dB (vs the specimen clamped: {plain:.1f} dB)")
    assert value >= 28.0 and value > plain + 8.0, (value, plain)   # measured 29.8 dB against 18.3 dB


def test_prepare_cli(tmp_path):
    """`woodbake specimens prepare` writes the enlarged specimen (C times the size), refuses sizes over
    the memory bound and bad factors with one line and a non-zero exit."""
    spec = synthetic_specimen("walnut_knotty", 256, 256)
    src = tmp_path / "s.png"
    synth.write_png(src, synth.synthesize("pine_straight", 3, 256, 256))
    env = dict(os.environ)
    run = lambda *a: subprocess.run([sys.executable, "-m", "bake", "specimens", "prepare", *map(str, a)],  # noqa: E731
                                    capture_output=True, text=True, env=env, timeout=300)
    out = tmp_path / "big.png"
    r = run(src, "--enlarge", 2.5, "--seed", 3, "-o", out)
    assert r.returncode == 0, r.stderr
    im = Image.open(out)
    assert im.size == (640, 640)
    r2 = run(src, "--enlarge", 2.5, "--method", "bspline", "-o", tmp_path / "b.png")
    assert r2.returncode == 0 and Image.open(tmp_path / "b.png").size == (640, 640)
    assert np.asarray(Image.open(tmp_path / "b.png")).std() > 0 and spec.width == 256
    for bad in ((src, "--enlarge", 1000, "-o", tmp_path / "x.png"), (src, "--enlarge", 0.5, "-o", tmp_path / "x.png"),
                (src, "--enlarge", 2, "-o", tmp_path / "x.jpg")):
        r = run(*bad)
        assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "x.png").exists()


def test_20m_beam_synthesize_within_memory(tmp_path):
    """The 20 m beam (C ~ 17 on the default specimen) bakes with --enlarge synthesize; the whole
    process stays under 1.5 GB peak RSS (here at 256^2; also measured at the default 2048^2)."""
    mesh_path = tmp_path / "beam.glb"
    trimesh.creation.box((20.0, 3.0, 2.0)).export(mesh_path)
    out = tmp_path / "beam_wood.glb"
    r = subprocess.run([sys.executable, "-m", "bake", "bake", str(mesh_path), "-o", str(out), "-r", "256",
                        "--enlarge", "synthesize", "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["specimen"]["enlarge"] > 10 and s["specimen"]["enlarge_method"] == "synthesize"
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    assert peak < 1.5e9, peak


def _extension_side(spec, smap, c, n, wt):
    """The enlarged specimen's half at theta = wt pi (0: the right half, 1: the left), all C x H rows,
    radii from the specimen's usable radius out n px, looked up as a bake looks it up (mode blend)."""
    z = np.arange(int(c * spec.height)) + 0.5 - 0.5 * c * spec.height
    return synthesis.lookup(spec.pixels, spec.uc, smap, spec.usable_radius + np.arange(n)[None, :] + 0.5, z[:, None], wt)


SHARED_RADIAL = [
    "mokume_H11_E_quartersawn_face.png",
    "douglasfir_C08d_crosssection.jpeg",
    "urudendro_F02c_pinus_taeda_crosssection.jpg",
]


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared specimens are not here")
@pytest.mark.parametrize("fname", SHARED_RADIAL)
def test_shared_photos_extension(fname):
    """The real photos of ../shared (a quarter-sawn face; end-grain discs, baked as their radial
    profile) at C = 2, each half of the log on its own: the extension re-rises along the trunk no
    more than that half's rim + 0.1, and its ring frequency is within 10 % of the rim's, both halves
    pooled (the ring sequence is the pooled rim's, one for both halves as eq. 1 reads them: the
    quarter-sawn face has no pith, so its halves about the centre line found differ, 0.070 against
    0.054 rings/px; a disc's radial specimen has two equal halves)."""
    path = SHARED / fname
    if not path.is_file():
        pytest.skip(f"{path} is not here")
    spec = sp.load(str(path))
    c = 2.0
    smap = synthesis.build(spec.pixels, spec.uc, c, seed=0)
    lo, hi = smap.rim
    u = int(round(spec.uc))
    rims = (spec.pixels[:, u + lo:u + hi], spec.pixels[:, u - hi:u - lo][:, ::-1])
    right, left = (_extension_side(spec, smap, c, 256, wt) for wt in (0.0, 1.0))
    hp = max(8.0, (hi - lo) / 8)
    fr = sum(me.ring_frequency(r, highpass_px=hp) for r in rims)
    fe = sum(me.ring_frequency_in_strips(e, hi - lo, hp) for e in (right, left))
    rr = [me.repetition_rerise(r) for r in rims]
    er = [me.repetition_rerise(e) for e in (right, left)]
    print(f"{fname}: rings {fr / 2:.4f} -> {fe / 2:.4f} ({100 * (fe / fr - 1):+.1f} %), re-rise right {rr[0]:.3f} -> "
          f"{er[0]:.3f}, left {rr[1]:.3f} -> {er[1]:.3f}")
    assert abs(fe - fr) / fr < 0.10, (fr, fe)
    assert er[0] <= rr[0] + 0.1 and er[1] <= rr[1] + 0.1, (rr, er)


def _predicted_knots(smap, d, half_w, z_range, angle, margin=40):
    """Where each placed branch crosses the flat board (`synthesis.board` at distance d, normal at
    `angle`) as (row, col), on both sides of eq. 3's fold (azimuths +-phi pi), with its radius there,
    where it starts growing and where it is grown (r_start + ramp)."""
    out = []
    for kn in smap.knots:
        z0, phi, slope, r_start, ramp = kn[KNOT_Z0], kn[KNOT_PHI], kn[KNOT_SLOPE], kn[KNOT_R_START], kn[KNOT_RAMP]
        for beta in (phi * math.pi, -phi * math.pi):
            cosd = math.cos(beta - angle)
            if cosd < 0.2:
                continue                   # the ray at this azimuth misses the board
            r = d / cosd
            t = r * math.sin(beta - angle)
            z = z0 + slope * r
            if abs(t) < half_w - margin and z_range[0] + margin < z < z_range[1] - margin:
                out.append((z - z_range[0], t + half_w, r, r_start, r_start + ramp))
    return out


def _ring_surface(spec, smap, r, zr):
    """The ring surface of radius r of the enlarged log unrolled (rows z, columns arc length 0 .. pi r,
    theta 0 .. pi), looked up as a bake looks it up (mode blend)."""
    z = np.arange(int(zr[0]), int(zr[1])) + 0.5
    arc = np.arange(int(math.pi * r)) + 0.5
    return synthesis.lookup(spec.pixels, spec.uc, smap, r, z[:, None], (arc / (math.pi * r))[None, :])


def _boards(smap, spec, c, angle, knots=None):
    """(board with the placed knots (or `knots`), the same board without knots, predicted crossings
    grown from their buds, board geometry) beyond the specimen's radius (all extension)."""
    d = 1.15 * spec.usable_radius
    half_w = 600
    zr = (-0.5 * c * spec.height, 0.5 * c * spec.height)
    kn = smap.knots if knots is None else knots
    with_k = synthesis.SynthesisMap(**{**smap.__dict__, "knots": kn})
    none = synthesis.SynthesisMap(**{**smap.__dict__, "knots": kn[:0], "knot_z": smap.knot_z[:0]})
    b = synthesis.board(spec.pixels, spec.uc, with_k, d, half_w, zr, angle=angle)
    b0 = synthesis.board(spec.pixels, spec.uc, none, d, half_w, zr, angle=angle)
    want = [p for p in _predicted_knots(with_k, d, half_w, zr, angle) if p[2] > p[4]]
    return b, b0, want, (d, half_w, zr)


@pytest.mark.parametrize("c", [2.0, 3.3])
def test_knots_are_placed_branches_distinct_and_aperiodic(c):
    """Knots in the extension are branches placed in the log: three flat-sawn boards cut beyond the
    specimen's radius (all extension; normals at 0, 90 and 180 degrees: every azimuth) are darkened
    exactly where the placed branches cross them (their heights, azimuths and rise outward from the
    pith) and nowhere else; the knots found on them are those branches, no two alike (no two knot
    patches correlate above 0.9 on a board, nor above 0.8 in the knots' own signal, board / board
    without knots, at the crossings); their heights have no period (gaps as irregular as a Poisson
    process's: a grid's would have none); a specimen with no knots gets none."""
    spec = sp.load("walnut_knotty")
    smap = synthesis.build(spec.pixels, spec.uc, c, seed=0)
    assert len(synthesis.source_knots(spec.pixels, spec.uc)) >= len(me.knots(spec.pixels)) // 2 > 0
    n_want = n_found = 0
    for angle in (0.0, math.pi / 2, math.pi):
        b, b0, want, (d, half_w, zr) = _boards(smap, spec, c, angle)
        every = _predicted_knots(smap, d, half_w, zr, angle, margin=-200)
        lr = np.log(np.maximum(me.luminance(b), 1e-6) / np.maximum(me.luminance(b0), 1e-6))
        # the knots the detector finds where the branches darken the board (it also takes a few
        # flecks of the plain wood for knots, there and on the board without knots)
        found = [p for p in me.knots(b) if lr[max(0, p[0] - 6):p[0] + 7, max(0, p[1] - 6):p[1] + 7].min() < -0.2]
        print(f"C={c} board at {math.degrees(angle):.0f} deg: {len(smap.knots)} branches, {len(want)} crossings, "
              f"{len(found)} knots found, similarity {me.knot_similarity(b, found):.3f}")
        near = np.zeros(lr.shape, bool)
        for zz, yy, *_ in every:
            near[max(0, int(zz) - 90):int(zz) + 90, max(0, int(yy) - 90):int(yy) + 90] = True
        for zz, yy, *_ in want:       # every branch that crosses the board darkens it there
            assert lr[int(zz) - 4:int(zz) + 5, int(yy) - 4:int(yy) + 5].min() < math.log(0.6), (zz, yy)
        assert np.abs(lr[~near]).max() < 1e-6            # and nothing else does
        assert me.knot_similarity(b, found) <= 0.9
        n_want += len(want)
        n_found += len(found)
    assert n_want >= 6 and n_found >= 6, (n_want, n_found)
    # on a ring surface of the extension a branch shows undistorted (no board's obliquity): still
    # no two knots alike, in the wood and in the knots' own signal (the wood's log ratio to the
    # same surface without knots: the rings round a knot do not make two knots alike)
    rs, lr, found = _knot_signal(spec, smap, 0.8 * c * spec.usable_radius, zr)
    print(f"  ring surface r = {0.8 * c * spec.usable_radius:.0f}: {len(found)} knots, similarity "
          f"{me.knot_similarity(rs, found):.3f}, in the knots' own signal {me.knot_similarity(lr, found):.3f}")
    assert len(found) >= 6 and me.knot_similarity(rs, found) <= 0.9 and me.knot_similarity(lr, found) <= 0.9
    gaps = np.diff(np.sort(smap.knots[:, KNOT_Z0]))
    assert gaps.size >= 8 and gaps.std() / gaps.mean() > 0.5, gaps      # a grid: 0, Poisson: 1
    plain = sp.load("pine_straight")
    assert synthesis.build(plain.pixels, plain.uc, c).knots.shape[0] == 0


def _knot_signal(spec, smap, r, zr):
    """(ring surface of radius r, the knots' own signal there: log luminance ratio to the same surface
    without knots, the knots found on it where that signal is a knot's)."""
    rs = _ring_surface(spec, smap, r, zr)
    none = synthesis.SynthesisMap(**{**smap.__dict__, "knots": smap.knots[:0], "knot_z": smap.knot_z[:0]})
    lr = np.log(np.maximum(me.luminance(rs), 1e-6) / np.maximum(me.luminance(_ring_surface(spec, none, r, zr)), 1e-6))
    found = [p for p in me.knots(rs) if lr[max(0, p[0] - 6):p[0] + 7, max(0, p[1] - 6):p[1] + 7].min() < -0.2]
    return rs, lr, found


def test_knot_similarity_catches_copied_knots_on_a_ring_surface():
    """The distinctness measure can fail: every branch given the same source knot, scale, aspect,
    flips and full size, its knots on a ring surface correlate above 0.9, in the wood and in the
    knots' own signal."""
    spec = sp.load("walnut_knotty")
    smap = synthesis.build(spec.pixels, spec.uc, 3.3, seed=0)
    kn = smap.knots.copy()
    kn[:, KNOT_SCALE_X:KNOT_SOURCE + 1] = kn[0, KNOT_SCALE_X:KNOT_SOURCE + 1]   # scales, flips and source
    kn[:, KNOT_RAMP] = 1e-3        # no bud: every knot at full size
    rs, lr, found = _knot_signal(spec, synthesis.SynthesisMap(**{**smap.__dict__, "knots": kn}),
                                 0.8 * 3.3 * spec.usable_radius, (-0.5 * 3.3 * spec.height, 0.5 * 3.3 * spec.height))
    print(f"the same knot everywhere: similarity {me.knot_similarity(rs, found):.3f}, "
          f"in the knots' own signal {me.knot_similarity(lr, found):.3f}")
    assert len(found) >= 4 and me.knot_similarity(rs, found) > 0.9 and me.knot_similarity(lr, found) > 0.9


def test_filtered_taps_through_the_map_equal_point_taps_under_one_px():
    """Each cell's tap is filtered at its own source window and blended with the point path's
    weights, so a footprint within 1 px gives the point sample (every filter), a larger one differs."""
    spec = sp.load("walnut_knotty")
    smap = synthesis.build(spec.pixels, spec.uc, 2.0)
    rng = np.random.default_rng(0)
    n = 4000
    r = rng.uniform(0, 2 * spec.usable_radius, n).astype(np.float32)
    u1, u2 = (spec.uc - r).astype(np.float32), (spec.uc + r).astype(np.float32)
    v = rng.uniform(-spec.height / 2, 1.5 * spec.height, n).astype(np.float32)
    wt = rng.uniform(0, 1, n).astype(np.float32)
    spec4 = prepare_specimen(spec.pixels)
    point = np.empty((n, 3), np.float32)
    synthesis_points(spec4, smap.args(), no_prefilter().args(spec4), 1, Lookup(u1, u2, v, wt), 0.0, point)
    for name in ("box", "sat", "aniso", "trilinear"):
        pf = prefilter.prepare(name, spec.pixels)
        for half, same in ((0.5, True), (2.0, False)):
            got = np.empty((n, 3), np.float32)
            synthesis_points(spec4, smap.args(), pf.args(spec4), 1, Lookup(u1, u2, v, wt), half, got)
            err = float(np.abs(got - point).max())
            assert (err < 1e-5) if same else (err > 0.01), (name, half, err)


@pytest.fixture(scope="module")
def filter_bakes(tmp_path_factory):
    """--enlarge synthesize bakes of a box (C = 2.7) on the rich specimen with every --filter, 1024^2,
    4 samples (cells under ~1 specimen px), and the point-sampled one without gutters."""
    tmp = tmp_path_factory.mktemp("synth_filter")
    spec = write_png(tmp / "rich.png", rich_specimen_srgb())
    m = trimesh.creation.box((0.8, 0.8, 1.8))
    m.unmerge_vertices()
    m.export(tmp / "box.obj")
    out = {}
    for f, pad in (("none", 4), ("box", 4), ("sat", 4), ("aniso", 4), ("trilinear", 4), ("none", 0)):
        path = tmp / f"{f}_{pad}.glb"
        s = bake_file(tmp / "box.obj", path, BakeOptions(specimen=str(spec), specimen_width=0.5, centre_u=RICH_CENTRE_U,
                                                         grain="whole", resolution=1024, samples=4, filter=f, enlarge="synthesize",
                                                         uv="unwrap", padding=pad, seed=2))
        assert s["specimen"]["enlarge_method"] == "synthesize" and s["specimen"]["enlarge"] > 2
        out[(f, pad)] = (load_baked(path)[1].astype(np.float64) / 255.0, seam_rms(path, trim=0.01))
    return out


@pytest.mark.parametrize("name", ["box", "sat", "aniso", "trilinear"])
def test_synthesize_bake_with_filter_agrees_and_has_no_steps(filter_bakes, name):
    """A synthesize bake with --filter agrees with the point-sampled bake where footprints are small
    (>= 50 dB, box >= 45 dB: its 2 x 2 cells merged; measured 47.7 box, 61.7 sat, 67.1 aniso, 61.2
    trilinear with square texels) and has no steps between charts: the two sides of every UV seam
    differ no more than in the point bake (RMS of all but the worst 1 % of seam points, within 1.2 x +
    0.0005; measured 0.0020 point, 0.0020 box, 0.0021 sat); the bound decides: the point bake without
    gutters measures above it (0.034)."""
    tex, seam = filter_bakes[(name, 4)]
    ref, ref_seam = filter_bakes[("none", 4)]
    _, bare_seam = filter_bakes[("none", 0)]
    value = psnr(tex, ref)
    bound = 1.2 * ref_seam + 0.0005
    print(f"{name}: {value:.1f} dB against point samples, seam rms {seam:.4f} (point {ref_seam:.4f}, "
          f"no gutters {bare_seam:.4f})")
    assert value >= (45.0 if name == "box" else 50.0), value
    assert seam <= bound, (seam, ref_seam)
    assert bare_seam > bound, (bare_seam, bound)


def _ring_slope(img, x0, bounds):
    """Slope (per px of radius) of the log mean luminance of each whole ring against its centre, the
    image's columns at radii x0 + 1/2, x0 + 3/2, ... (whole rings: a line through the raw profile
    follows the phase of the last ring)."""
    prof = me.luminance(img).mean(axis=0)
    x = np.arange(prof.size) + x0 + 0.5
    cen, val = [], []
    for b0, b1 in zip(bounds[:-1], bounds[1:]):
        m = (x >= b0) & (x < b1)
        if m.sum() >= 2:
            cen.append(0.5 * (b0 + b1))
            val.append(math.log(prof[m].mean()))
    assert len(cen) >= 3, bounds
    return float(np.polyfit(cen, val, 1)[0])


def test_extension_continues_the_rims_colour_drift():
    """Radial growth with the colour drift of the rim: on a specimen whose colour drifts
    outward (pine, times exp(+-0.003 r)) the extension's first rim width of rings drifts as the rim
    does (slope of the rings' log mean luminance, 3 seeds, within 35 % of the rim's, bounded to 0.25
    over the rim's width by design), and is flat beyond it (the drift stops after one rim width).
    Without the drift (its table entries zeroed) the extension's rings are flat: the test fails."""
    w, h = 1024, 768
    base = srgb_to_linear(synth.synthesize("pine_straight", 3, w, h)).astype(np.float32)[::-1]
    r = np.abs(np.arange(w) + 0.5 - w / 2)
    for k in (0.003, -0.003):
        spec = sp.Specimen(pixels=np.ascontiguousarray(base * np.exp(k * (r - 400))[None, :, None]).astype(np.float32),
                           path="mem", centre_u=w / 2)
        got, flat, none = [], [], []
        for seed in (0, 1, 2):
            smap = synthesis.build(spec.pixels, spec.uc, 2.0, seed=seed)
            lo, hi = smap.rim
            wd, e0, u = hi - lo, smap.ext_start, int(round(spec.uc))
            rim = _ring_slope(spec.pixels[:, u + lo:u + hi], lo, smap.rings)
            want = float(np.clip(rim, -0.25 / wd, 0.25 / wd))
            sh = smap.shift                       # the extension's rings: runs of one shift in the ring table
            eb = np.array([i for i in range(e0 + 1, e0 + 3 * wd) if sh[i] != sh[i - 1]], np.float64)
            c0 = int(math.floor(spec.uc * 2)) + e0
            ext, _ = synthesis.materialise(spec.pixels, spec.uc, smap, columns=(c0, c0 + 3 * wd))
            got.append(_ring_slope(ext, e0, eb[eb < e0 + wd + 3]))
            flat.append(_ring_slope(ext, e0, eb[eb > hi + wd]))
            off = synthesis.SynthesisMap(**{**smap.__dict__, "params": smap.params._replace(drift_r=0.0, drift_g=0.0,
                                                                                            drift_b=0.0)})
            ext0, _ = synthesis.materialise(spec.pixels, spec.uc, off, columns=(c0, c0 + wd + 3))
            none.append(_ring_slope(ext0, e0, eb[eb < e0 + wd + 3]))
        g, f, n = np.mean(got), np.mean(flat), np.mean(none)
        print(f"k={k}: rim slope x width {rim * wd:.3f} (bounded {want * wd:.3f}), extension {g * wd:.3f}, "
              f"beyond a rim width {f * wd:.3f}, without the drift {n * wd:.3f}")
        assert abs(want) * wd > 0.15                      # the rim does drift
        assert abs(g - want) <= 0.35 * abs(want), (g, want)
        assert abs(f) * wd < 0.06, f
        assert abs(n - want) > 0.35 * abs(want), (n, want)    # the measure sees a missing drift
