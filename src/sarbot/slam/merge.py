"""Merging the occupancy grids of a team whose maps share one frame (known start poses: each robot's SLAM starts
at its start pose in the building's frame, so their maps differ only in extent and in what each has seen).

Per cell the maps vote: free where more of them mark it free than occupied, occupied where at least as many mark
it occupied (a tie keeps the wall: a wall one robot saw beats the free space another robot's stale map holds
there, the safe side for planning), unknown where none knows it: the counting form of adding the maps' log-odds
with equal weights.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid


def merge_grids(grids: Sequence[OccupancyGrid]) -> OccupancyGrid:
    """One grid over the union of ``grids`` (same resolution, origins on one lattice of cells); one grid is
    returned as it is."""
    if not grids:
        raise ValueError("merge_grids: no grids")
    if len(grids) == 1:
        return grids[0]
    res = grids[0].resolution_m
    for g in grids[1:]:
        if abs(g.resolution_m - res) > 1e-9 * res:
            raise ValueError(f"merge_grids: resolutions differ ({res:g} and {g.resolution_m:g} m)")
    cells = [(round(g.origin_x_m / res), round(g.origin_y_m / res)) for g in grids]
    for g, (i, j) in zip(grids, cells, strict=True):
        if abs(i * res - g.origin_x_m) > 1e-6 or abs(j * res - g.origin_y_m) > 1e-6:
            raise ValueError(f"merge_grids: origin ({g.origin_x_m:g}, {g.origin_y_m:g}) is off the cell lattice")
    i0 = min(i for i, _ in cells)
    j0 = min(j for _, j in cells)
    i1 = max(i + g.width for g, (i, _) in zip(grids, cells, strict=True))
    j1 = max(j + g.height for g, (_, j) in zip(grids, cells, strict=True))
    occupied = np.zeros((j1 - j0, i1 - i0), dtype=np.int16)
    free = np.zeros_like(occupied)
    for g, (i, j) in zip(grids, cells, strict=True):
        window = (slice(j - j0, j - j0 + g.height), slice(i - i0, i - i0 + g.width))
        occupied[window] += g.data == OCCUPIED
        free[window] += g.data == FREE
    data = np.full(occupied.shape, UNKNOWN, dtype=np.int8)
    data[free > occupied] = FREE
    data[(occupied >= free) & (occupied > 0)] = OCCUPIED
    return OccupancyGrid(data, res, i0 * res, j0 * res)
