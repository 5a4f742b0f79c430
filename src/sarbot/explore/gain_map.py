"""Map kernels of the information-gain strategies: the unknown area around cells (a disc count, ``DiscGain``:
row prefix sums, evaluated only at the cells asked for) and the unknown space behind the walls seen so far
(``behind_walls``)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, distance_to


@dataclass(frozen=True, slots=True)
class DiscGain:
    """The weighted count of cells within a disc of ``radius_cells`` (x^2 + y^2 <= r^2) around a cell, times
    ``cell_area_m2``: the unknown area (m^2) in a sensor's range, asked for at the frontier's cells only.

    A disc is 2r + 1 rows, each a run of cells; a run's sum is the difference of two row prefix sums, so one cell
    costs 2r + 1 look-ups and the map only one cumulative sum (linear in its area, a few ms on a 64 m map) where
    a convolution of the whole map by FFT costs tens of times more, once a second. Cells beyond the grid count 0
    (a convolution's zero padding); with weights on a 1/2^k lattice (0/1, quarters) the sums are exact."""

    prefix: npt.NDArray[np.float64]  # (h, w + 1): prefix[j, i] = sum of weights[j, :i]
    radius_cells: int
    cell_area_m2: float

    @classmethod
    def of(cls, weights: npt.NDArray[np.floating[Any]], radius_cells: int, cell_area_m2: float) -> DiscGain:
        # OpenCV's integral image (a zero row and column first), differenced over rows: the row prefix sums, with
        # their zero column, several times faster than numpy's cumulative sum into a padded array
        integral = cv2.integral(np.ascontiguousarray(weights, dtype=np.float32), sdepth=cv2.CV_64F)
        return cls(np.asarray(integral[1:] - integral[:-1]), int(radius_cells), float(cell_area_m2))

    def at(self, cells_ij: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """The area (m^2) at each cell of an (N, 2) array of (i column, j row)."""
        r = self.radius_cells
        h, w1 = self.prefix.shape
        dy = np.arange(-r, r + 1)
        half = _half_widths(r)
        rows = cells_ij[:, 1, None] + dy[None, :]
        inside = (rows >= 0) & (rows < h)
        base = np.clip(rows, 0, h - 1) * w1
        lo = base + np.clip(cells_ij[:, 0, None] - half[None, :], 0, w1 - 1)
        hi = base + np.clip(cells_ij[:, 0, None] + half[None, :] + 1, 0, w1 - 1)
        flat = self.prefix.ravel()
        runs = np.where(inside, flat[hi] - flat[lo], 0.0)
        return np.asarray(runs.sum(axis=1) * self.cell_area_m2, dtype=np.float64)


@functools.lru_cache(maxsize=8)
def _half_widths(r: int) -> npt.NDArray[np.int64]:
    """Per row offset -r..r of a disc of radius r: the half-width of its run of cells, floor(sqrt(r^2 - dy^2))."""
    out = np.array([math.isqrt(r * r - d * d) for d in range(-r, r + 1)], dtype=np.int64)
    out.flags.writeable = False  # shared by every call: read-only
    return out


def behind_walls(data: npt.NDArray[np.int8], pocket_cells: int = 15) -> npt.NDArray[np.bool_]:
    """Unknown cells nearer to an occupied cell than to every free cell (the nearest-known-cell split of the
    unknown region; two distance transforms), less the pockets: the unknown cells that a morphological closing
    of the known cells with a disc of radius ``pocket_cells`` fills. What is left is the space behind the walls
    seen so far. A pocket is unknown space with known cells on both sides, such as the shadow a LiDAR leaves
    behind an object (up to twice the radius wide); behind a wall, known cells lie on one side only."""
    occupied = data == OCCUPIED
    if not occupied.any():
        return np.zeros(data.shape, dtype=bool)
    unknown = data == UNKNOWN
    split = unknown & (distance_to(occupied) < distance_to(data == FREE))
    if pocket_cells > 0 and split.any():
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pocket_cells + 1, 2 * pocket_cells + 1))
        known = (~unknown).astype(np.uint8)
        # pad so that the grid's edge counts as unknown (the closing's erosion would otherwise see it as known)
        pad = pocket_cells + 1
        closed = cv2.morphologyEx(
            cv2.copyMakeBorder(known, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0), cv2.MORPH_CLOSE, disc
        )[pad:-pad, pad:-pad]
        split &= closed == 0
    return np.asarray(split)
