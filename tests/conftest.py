"""Shared fixtures: generated specimens. Plain helpers are in helpers.py, the mapping contract in
contract.py, the external tools in external.py (this folder is on sys.path for all of them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import RICH_CENTRE_U, rich_specimen_srgb, write_png


@pytest.fixture(scope="session")
def smooth_specimen(tmp_path_factory) -> Path:
    """A smooth, asymmetric 256 x 512 specimen (sRGB PNG): low-frequency patterns, halves differ."""
    h, w = 512, 256
    u = (np.arange(w) + 0.5)[None, :]
    v = (np.arange(h) + 0.5)[::-1, None]   # v up: row 0 is the top, v = h - 0.5 there
    r = 0.5 + 0.3 * np.sin(2 * np.pi * u / 170.0) * np.cos(2 * np.pi * v / 410.0)
    g = 0.45 + 0.25 * np.cos(2 * np.pi * (u + 0.4 * v) / 230.0)
    b = 0.3 + 0.2 * (u / w) + 0.1 * np.sin(2 * np.pi * v / 300.0)
    img = np.stack(np.broadcast_arrays(r, g, b), axis=-1)
    return write_png(tmp_path_factory.mktemp("spec") / "smooth.png", img)


@pytest.fixture(scope="session")
def rich_specimen(tmp_path_factory) -> tuple[Path, float]:
    """(sRGB PNG path, centre_u) of `helpers.rich_specimen_srgb`: 320 x 480, detail everywhere, asymmetric."""
    return write_png(tmp_path_factory.mktemp("rich") / "rich.png", rich_specimen_srgb()), RICH_CENTRE_U
