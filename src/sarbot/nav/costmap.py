"""Costmap from an occupancy grid plus the obstacles in the latest scan (Nav2's static + obstacle + inflation
layers, Lu et al. "Layered costmaps", IROS 2014).

Inflation (Nav2 ``InflationLayer``): 254 on obstacles, 253 within the inscribed radius of the footprint,
``252 exp(-k (d - r_inscribed))`` beyond it up to the inflation radius, 0 farther; d from a Euclidean distance
transform. Unknown cells get a configurable cost (free for optimistic planning into the unknown, or lethal).

:class:`CostmapUpdater` keeps the last costmap and recomputes it only in the tiles whose obstacles changed, plus
the margin within which a change can reach (Nav2's layers likewise update only their bounds): between two maps a
second apart, what changed lies within the LiDAR's range of the robot, so the work per update stays the same as
the building grows. Distances are kept up to :data:`CLEARANCE_RANGE_M` (inf beyond: nothing near), which is what
bounds that margin; the result is the full build's, cell for cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import (
    OCCUPIED,
    UNKNOWN,
    OccupancyGrid,
    cell_to_world,
    distance_to,
    local_updates,
    world_to_cell,
)

LETHAL = np.uint8(254)
INSCRIBED = np.uint8(253)
MAX_NON_OBSTACLE = 252

CostArray = npt.NDArray[np.uint8]
# distances to the nearest obstacle are kept up to here (inf beyond): the inflation radius, and the clearance a
# recovery compares over its 0.4 m rollouts (nav/dwa.py), lie well within it
CLEARANCE_RANGE_M = 1.5


def inflate(
    obstacles: npt.NDArray[np.bool_],
    resolution_m: float,
    inscribed_radius_m: float,
    inflation_radius_m: float,
    cost_scaling: float,
) -> CostArray:
    """Cost per cell from an obstacle mask (Nav2's inflation formula)."""
    if not obstacles.any():
        return np.zeros(obstacles.shape, dtype=np.uint8)
    return inflate_distance(distance_to(obstacles) * resolution_m, inscribed_radius_m, inflation_radius_m, cost_scaling)


def inflate_distance(
    d: npt.NDArray[np.float64], inscribed_radius_m: float, inflation_radius_m: float, cost_scaling: float
) -> CostArray:
    """Cost per cell from each cell's distance (m) to the nearest obstacle cell (0 on obstacles). The decay is
    evaluated on the ring's cells only (a few in ten of a map; the rest cost 0, 253 or 254)."""
    out = np.zeros(d.shape, dtype=np.uint8)
    flat = d.ravel()
    ring = np.flatnonzero((flat > inscribed_radius_m) & (flat <= inflation_radius_m))
    decay = MAX_NON_OBSTACLE * np.exp(-cost_scaling * (flat[ring] - inscribed_radius_m))
    out.ravel()[ring] = np.floor(decay).astype(np.uint8)
    out[d <= inscribed_radius_m] = INSCRIBED
    out[d <= 0.0] = LETHAL
    return out


@dataclass(frozen=True, slots=True)
class Costmap:
    """Costs on the grid of the map they came from (``costs[j, i]``, same origin and resolution)."""

    costs: CostArray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    # distance (m) from each cell to the nearest obstacle cell (inf without one): inside the inscribed zone every
    # cost is 253, so this is the gradient that tells the robot the way out of it
    clearance_m: npt.NDArray[np.float32]

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.costs.shape[0]), int(self.costs.shape[1]))

    def world_to_cell(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        return world_to_cell(x, y, self.origin_x_m, self.origin_y_m, self.resolution_m)

    def cell_to_world(
        self, i: npt.ArrayLike, j: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return cell_to_world(i, j, self.origin_x_m, self.origin_y_m, self.resolution_m)

    def cost_at(self, x: npt.ArrayLike, y: npt.ArrayLike, outside: int = int(LETHAL)) -> npt.NDArray[np.uint8]:
        """Cost at world points (``outside`` beyond the grid)."""
        i, j = self.world_to_cell(x, y)
        h, w = self.shape
        ok = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        out = np.full(np.shape(i), outside, dtype=np.uint8)
        out[ok] = self.costs[j[ok], i[ok]]
        return out

    def clearance_at(self, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Distance (m) from the cells of world points to the nearest obstacle cell (0 beyond the grid)."""
        i, j = self.world_to_cell(x, y)
        h, w = self.shape
        ok = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        out = np.zeros(np.shape(i), dtype=np.float64)
        out[ok] = self.clearance_m[j[ok], i[ok]]
        return out


def obstacle_mask(
    grid: OccupancyGrid, scan_points_xy: npt.NDArray[np.float64] | None = None, unknown_is_lethal: bool = False
) -> npt.NDArray[np.bool_]:
    """The map's occupied cells, plus scan end points (world frame) inside the map, plus unknown cells if lethal."""
    obstacles = grid.data == OCCUPIED
    if scan_points_xy is not None and len(scan_points_xy):
        i, j = grid.world_to_cell(scan_points_xy[:, 0], scan_points_xy[:, 1])
        ok = grid.in_bounds(i, j)
        obstacles[j[ok], i[ok]] = True
    if unknown_is_lethal:
        obstacles |= grid.data == UNKNOWN
    return np.asarray(obstacles)


def _clearance(obstacles: npt.NDArray[np.bool_], resolution_m: float, range_m: float) -> npt.NDArray[np.float64]:
    """Distance (m) to the nearest obstacle cell, inf beyond ``range_m``. The transform's float32 result can differ
    in its last bit with the window it ran on; squared cell distances are integers, so rounding them gives every
    window the same, exact, value."""
    d = distance_to(obstacles)
    finite = np.isfinite(d)
    d[finite] = np.sqrt(np.rint(np.square(d[finite])))
    d *= resolution_m
    d[d > range_m] = np.inf
    return d


def build_costmap(
    grid: OccupancyGrid,
    inscribed_radius_m: float,
    inflation_radius_m: float,
    cost_scaling: float,
    scan_points_xy: npt.NDArray[np.float64] | None = None,
    unknown_is_lethal: bool = False,
) -> Costmap:
    """Inflated costs of the map's occupied cells plus scan end points (world frame) falling inside the map."""
    return _from_obstacles(
        obstacle_mask(grid, scan_points_xy, unknown_is_lethal), grid, inscribed_radius_m, inflation_radius_m,
        cost_scaling,
    )  # fmt: skip


def _from_obstacles(
    obstacles: npt.NDArray[np.bool_], grid: OccupancyGrid, inscribed_m: float, inflation_m: float, scaling: float
) -> Costmap:
    d = _clearance(obstacles, grid.resolution_m, max(CLEARANCE_RANGE_M, inflation_m))
    costs = inflate_distance(d, inscribed_m, inflation_m, scaling)
    return Costmap(costs, grid.resolution_m, grid.origin_x_m, grid.origin_y_m, d.astype(np.float32))


class CostmapUpdater:
    """Builds costmaps of successive maps, recomputing only where the obstacles changed (see the module
    docstring); a map of another shape or origin (it grew) is built whole, and so is one that changed over more
    than ``whole_fraction`` of its area (a map rebuilt after a loop closure)."""

    def __init__(
        self,
        inscribed_radius_m: float,
        inflation_radius_m: float,
        cost_scaling: float,
        tile_cells: int = 16,
        whole_fraction: float = 0.5,
    ) -> None:
        self.inscribed_m, self.inflation_m, self.scaling = inscribed_radius_m, inflation_radius_m, cost_scaling
        self.tile, self.whole_fraction = tile_cells, whole_fraction
        self._last: Costmap | None = None
        self._obstacles: npt.NDArray[np.bool_] | None = None
        self.full_builds = 0
        self.updated_cells = 0  # cells recomputed by partial updates, in all

    def build(
        self,
        grid: OccupancyGrid,
        scan_points_xy: npt.NDArray[np.float64] | None = None,
        unknown_is_lethal: bool = False,
    ) -> Costmap:
        obstacles = obstacle_mask(grid, scan_points_xy, unknown_is_lethal)
        last, before = self._last, self._obstacles
        same_frame = (
            last is not None
            and before is not None
            and before.shape == obstacles.shape
            and (last.resolution_m, last.origin_x_m, last.origin_y_m)
            == (grid.resolution_m, grid.origin_x_m, grid.origin_y_m)
        )
        if not same_frame:
            return self._whole(obstacles, grid)
        assert last is not None and before is not None
        changed = obstacles != before
        if not changed.any():
            return last
        range_m = max(CLEARANCE_RANGE_M, self.inflation_m)
        margin = math.ceil(range_m / grid.resolution_m) + 1
        updates = local_updates(changed, self.tile, margin, self.whole_fraction)
        if updates is None:
            return self._whole(obstacles, grid)
        d, costs = last.clearance_m.copy(), last.costs.copy()
        for (j0, j1, i0, i1), (sj0, sj1, si0, si1) in updates:
            # the source window holds every obstacle within range of the box's cells
            sub = _clearance(obstacles[sj0:sj1, si0:si1], grid.resolution_m, range_m)
            sub = sub[j0 - sj0 : j1 - sj0, i0 - si0 : i1 - si0]
            d[j0:j1, i0:i1] = sub
            costs[j0:j1, i0:i1] = inflate_distance(sub, self.inscribed_m, self.inflation_m, self.scaling)
            self.updated_cells += (j1 - j0) * (i1 - i0)
        return self._keep(obstacles, Costmap(costs, grid.resolution_m, grid.origin_x_m, grid.origin_y_m, d), False)

    def _whole(self, obstacles: npt.NDArray[np.bool_], grid: OccupancyGrid) -> Costmap:
        built = _from_obstacles(obstacles, grid, self.inscribed_m, self.inflation_m, self.scaling)
        return self._keep(obstacles, built, True)

    def _keep(self, obstacles: npt.NDArray[np.bool_], costmap: Costmap, whole: bool) -> Costmap:
        self._last, self._obstacles = costmap, obstacles
        self.full_builds += whole
        return costmap
