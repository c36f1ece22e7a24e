"""The square of pages that several atlases of one asset are baked in (bake.atlas.pages): page k is
cell (k mod grid, k div grid) from the bottom left, each a texture of its own at export."""

from __future__ import annotations

import math

import numpy as np


def grid_for(pages: int) -> int:
    """The side of the square of cells that holds `pages` pages."""
    return max(1, math.ceil(math.sqrt(pages)))


def face_pages(uv: np.ndarray, faces: np.ndarray, grid: int) -> np.ndarray:
    """The page (cell, row-major from the bottom left) of every face, from its UV centroid."""
    c = np.asarray(uv, np.float64)[np.asarray(faces, np.int64)].mean(axis=1) * grid
    cell = np.clip(np.floor(c).astype(np.int64), 0, grid - 1)
    return cell[:, 1] * grid + cell[:, 0]


def crop(image: np.ndarray, grid: int, page: int) -> np.ndarray:
    """Page `page`'s cell of an image of the whole square (rows top-down: cell row 0 is the bottom)."""
    side = image.shape[0] // grid
    col, row = page % grid, page // grid
    top = (grid - 1 - row) * side
    return np.ascontiguousarray(image[top:top + side, col * side:(col + 1) * side])
