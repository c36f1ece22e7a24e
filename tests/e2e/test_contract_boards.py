"""The contract holds within every board: each board's texels are the solid texture (eq. 1-5) at the
board's own placement, computed here from its entry of the cut list (tests/contract.py), not from
woodbake's code; a wrong reading of any part of the cut (sawing, offset, spin, rise, tilt) fails."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from bake.options import BakeOptions
from bake.pipeline import bake_file
from contract import board_texture_space, in_board, solid, srgb_encode
from helpers import ROOT, load_baked, psnr, specimen_linear, surface_samples, texture_lookup

spec = importlib.util.spec_from_file_location("furniture", ROOT / "examples" / "furniture.py")
furniture = importlib.util.module_from_spec(spec)
spec.loader.exec_module(furniture)


def _board_of_faces(mesh, cuts) -> np.ndarray:
    """The board of each baked face: a box that holds all three of its corners, preferring one the face
    lies on and faces out of (the end face of a plank against a post is the plank's), -1: none."""
    corners = mesh.vertices[mesh.faces].reshape(-1, 3)
    centroid = mesh.vertices[mesh.faces].mean(axis=1)
    board = np.full(len(mesh.faces), -1)
    outward = np.zeros(len(mesh.faces), bool)
    for i, c in enumerate(cuts):
        inside = in_board(corners, c, tol=1e-5).reshape(-1, 3).all(axis=1)
        axes, half = np.asarray(c["axes"]), np.asarray(c["size"]) / 2
        lc, ln = (centroid - c["centre"]) @ axes.T, mesh.face_normals @ axes.T
        k = np.argmax(np.abs(ln), axis=1)
        rows = np.arange(len(k))
        out = (np.abs(np.abs(lc[rows, k]) - half[k]) < 1e-5) & (np.sign(ln[rows, k]) == np.sign(lc[rows, k]))
        take = inside & ((board < 0) | (out & ~outward))
        board[take], outward[take] = i, out[take]
    return board


def _board_psnr(texture, pts, uv, board, cuts, spec_lin, s, centre_u, mode, alter=None):
    """PSNR (dB, sRGB) of the texture at the points against the contract, each point by its face's board."""
    want = np.full((len(pts), 3), np.nan)
    for i, c in enumerate(cuts):
        inside = board == i
        if inside.any():
            c = alter(c) if alter else c
            want[inside] = solid(board_texture_space(pts[inside], c, s), spec_lin, mode, centre_u=centre_u)
    keep = ~np.isnan(want[:, 0])
    assert keep.mean() > 0.98, keep.mean()
    return psnr(srgb_encode(texture_lookup(texture, uv[keep])), srgb_encode(want[keep]))


@pytest.mark.parametrize("name,sawing", [("stool", "mixed"), ("crate", "mixed"), ("planks", "quarter"),
                                         ("planks", "rift"), ("table", "mixed")])
def test_every_board_is_the_contract_at_its_cut(tmp_path, rich_specimen, name, sawing):
    spec_path, uc = rich_specimen
    src = furniture.write(name, tmp_path)
    out = tmp_path / "b.glb"
    summary = bake_file(src, out, BakeOptions(specimen=str(spec_path), centre_u=uc, mode="blend", resolution=1024,
                                              samples=4, padding=4, filter="none", sawing=sawing))
    assert summary["grain"] == "boards" and summary["specimen"]["enlarge"] == 1.0
    cuts, s = summary["boards"], summary["specimen"]["px_per_unit"]
    mesh, texture = load_baked(out)
    pts, uv, face = surface_samples(mesh, 20000, seed=7)
    board = _board_of_faces(mesh, cuts)[face]
    lin = specimen_linear(spec_path)
    good = _board_psnr(texture, pts, uv, board, cuts, lin, s, uc, "blend")
    print(f"{name} {sawing}: {good:.1f} dB")
    assert good >= 45.0, good
    # every part of the cut moves the colours: a cut read wrongly is far from the bake
    wrong = {
        "spin": lambda c: {**c, "spin": c["spin"] + 25.0},
        "offset": lambda c: {**c, "offset": c["offset"] * 1.3},
        "rise": lambda c: {**c, "rise": c["rise"] + 0.02},
        "sawing": lambda c: {**c, "sawing": {"flat": "quarter", "quarter": "flat", "rift": "flat"}[c["sawing"]]},
        "tilt": lambda c: {**c, "tilt": c["tilt"] + 4.0},
    }
    for what, alter in wrong.items():
        bad = _board_psnr(texture, pts, uv, board, cuts, lin, s, uc, "blend", alter)
        assert bad < good - 10.0, (what, bad, good)
