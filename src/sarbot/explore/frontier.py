"""Frontier kernels (Yamauchi 1997; the reference's Algorithm 2), vectorised.

- frontier cells: free cells (0) with at least one 4-neighbour unknown (-1);
- safety filter: keep cells farther than ``d_safe`` cells from every occupied cell (a dilation by the disc of
  that radius: the distance transform's threshold, cell for cell);
- clusters: 8-connected components (OpenCV's labelling), those under ``min_size`` cells dropped;
- centroid -> world: x = x_origin + (i + 0.5) r, y = y_origin + (j + 0.5) r.

``FrontierTracker`` keeps the safe frontier of successive maps up to date where the map changed only (frontiers
change only where the map does: incremental frontier detection, Keidar and Kaminka 2014), so that the per-second
work follows the area the LiDAR touched, not the building's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, local_updates, within

BoolGrid = npt.NDArray[np.bool_]


def frontier_cells(data: npt.NDArray[np.int8]) -> BoolGrid:
    """Free cells with an unknown 4-neighbour (cells beyond the grid's edge do not count as unknown)."""
    unknown = data == UNKNOWN
    near = np.zeros_like(unknown)
    near[1:, :] |= unknown[:-1, :]
    near[:-1, :] |= unknown[1:, :]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return np.asarray((data == FREE) & near)


def safe(frontier: BoolGrid, data: npt.NDArray[np.int8], d_safe_cells: float) -> BoolGrid:
    """Frontier cells farther than ``d_safe_cells`` from every occupied cell."""
    occupied = data == OCCUPIED
    if not occupied.any():
        return frontier.copy()
    return np.asarray(frontier & ~within(occupied, d_safe_cells))


@dataclass(frozen=True, slots=True)
class Cluster:
    cells_ij: npt.NDArray[np.int64]  # (N, 2): i (column), j (row)
    centroid_ij: tuple[float, float]

    @property
    def size(self) -> int:
        return len(self.cells_ij)


def clusters(mask: BoolGrid, min_size: int = 5) -> list[Cluster]:
    """8-connected clusters of at least ``min_size`` cells, largest first (ties by centroid for determinism)."""
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return []
    flat = np.flatnonzero(mask)  # raster order; a scan of the mask is cheaper than one of the labels
    lab = labels.ravel()[flat]
    order = np.argsort(lab, kind="stable")
    lab, flat = lab[order], flat[order]
    jj, ii = np.divmod(flat, mask.shape[1])
    bounds = np.flatnonzero(np.diff(lab)) + 1
    out = []
    for j_part, i_part in zip(np.split(jj, bounds), np.split(ii, bounds), strict=True):
        if len(j_part) >= min_size:
            cells = np.stack([i_part, j_part], axis=1).astype(np.int64)
            out.append(Cluster(cells, (float(i_part.mean()), float(j_part.mean()))))
    # ties (same size and centroid) by the first cell in raster order, scipy.ndimage.label's numbering
    out.sort(key=lambda c: (-c.size, c.centroid_ij, int(c.cells_ij[0, 1]), int(c.cells_ij[0, 0])))
    return out


def to_world(grid: OccupancyGrid, i: float, j: float) -> tuple[float, float]:
    """Cell coordinates (possibly fractional, e.g. a centroid) to world, with the +0.5 cell-centre convention."""
    return (grid.origin_x_m + (i + 0.5) * grid.resolution_m, grid.origin_y_m + (j + 0.5) * grid.resolution_m)


def find_frontiers(grid: OccupancyGrid, d_safe_cells: float = 10, min_size: int = 5) -> list[Cluster]:
    """The reference's whole pipeline: frontier cells -> safety filter -> clusters."""
    return clusters(safe_frontier(grid.data, d_safe_cells), min_size)


def safe_frontier(data: npt.NDArray[np.int8], d_safe_cells: float) -> BoolGrid:
    """Frontier cells after the safety filter."""
    return safe(frontier_cells(data), data, d_safe_cells)


class FrontierTracker:
    """:func:`find_frontiers` of successive maps: the safe frontier is recomputed in the tiles where the map
    changed, grown by the reach of a change (the safety radius and the 4-neighbourhood), and kept elsewhere; a map
    of another shape or origin (it grew), or one that changed over more than ``whole_fraction`` of its area (a map
    rebuilt after a loop closure), is done whole. The clusters are those of the whole computation, cell for cell."""

    def __init__(self, d_safe_cells: float, min_size: int = 5, tile_cells: int = 16, whole_fraction: float = 0.5):
        self.d_safe_cells, self.min_size = d_safe_cells, min_size
        self.tile, self.whole_fraction = tile_cells, whole_fraction
        self._frame: tuple[float, float, float, tuple[int, ...]] | None = None
        self._data: npt.NDArray[np.int8] | None = None
        self._mask: BoolGrid | None = None
        self.whole_updates = 0

    def find(self, grid: OccupancyGrid) -> list[Cluster]:
        self._mask = self._update(grid)
        self._data = grid.data.copy()  # the caller may change its map in place
        return clusters(self._mask, self.min_size)

    def _update(self, grid: OccupancyGrid) -> BoolGrid:
        data = grid.data
        frame = (grid.origin_x_m, grid.origin_y_m, grid.resolution_m, data.shape)
        if frame != self._frame or self._data is None or self._mask is None:
            self._frame = frame
            return self._whole(data)
        changed = data != self._data
        if not changed.any():
            return self._mask
        margin = math.floor(max(self.d_safe_cells, 0.0)) + 2
        updates = local_updates(changed, self.tile, margin, self.whole_fraction)
        if updates is None:
            return self._whole(data)
        mask = self._mask.copy()
        for (j0, j1, i0, i1), (sj0, sj1, si0, si1) in updates:
            # the source window holds every cell within a change's reach of the box's cells
            sub = safe_frontier(data[sj0:sj1, si0:si1], self.d_safe_cells)
            mask[j0:j1, i0:i1] = sub[j0 - sj0 : j1 - sj0, i0 - si0 : i1 - si0]
        return mask

    def _whole(self, data: npt.NDArray[np.int8]) -> BoolGrid:
        self.whole_updates += 1
        return safe_frontier(data, self.d_safe_cells)


def visible_unknown_m2(
    data: npt.NDArray[np.int8],
    cells_ij: npt.NDArray[np.int64],
    range_cells: int,
    resolution_m: float,
    rays: int = 48,
) -> npt.NDArray[np.float64]:
    """Unknown area (m^2) a sensor at each cell could see: rays cast over the grid stop at the first occupied cell
    (and at the grid's edge); each unknown sample at radius s stands for its share 2 pi s / rays of the annulus.
    Unknown space behind walls or inside obstacles, which no pose can observe, does not count."""
    h, w = data.shape
    a = np.arange(rays) * (2 * np.pi / rays)
    s = np.arange(1, range_cells + 1)
    di = np.outer(np.cos(a), s)  # (rays, steps)
    dj = np.outer(np.sin(a), s)
    ii = np.rint(cells_ij[:, 0, None, None] + di[None]).astype(np.int64)  # (cells, rays, steps)
    jj = np.rint(cells_ij[:, 1, None, None] + dj[None]).astype(np.int64)
    inside = (ii >= 0) & (ii < w) & (jj >= 0) & (jj < h)
    v = np.where(inside, data[np.clip(jj, 0, h - 1), np.clip(ii, 0, w - 1)], OCCUPIED)
    blocked = np.cumsum(v == OCCUPIED, axis=2) > 0
    seen_unknown = (v == UNKNOWN) & ~blocked
    weights = s * (2 * np.pi / rays)
    return np.asarray((seen_unknown * weights).sum(axis=(1, 2)) * resolution_m**2, dtype=np.float64)
