"""Costmap from an occupancy grid plus the obstacles in the latest scan (Nav2's static + obstacle + inflation
layers, Lu et al. "Layered costmaps", IROS 2014).

Inflation (Nav2 ``InflationLayer``): 254 on obstacles, 253 within the inscribed radius of the footprint,
``252 exp(-k (d - r_inscribed))`` beyond it up to the inflation radius, 0 farther; d from a Euclidean distance
transform. Unknown cells get a configurable cost (free for optimistic planning into the unknown, or lethal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import OCCUPIED, UNKNOWN, OccupancyGrid, cell_to_world, distance_to, world_to_cell

LETHAL = np.uint8(254)
INSCRIBED = np.uint8(253)
MAX_NON_OBSTACLE = 252

CostArray = npt.NDArray[np.uint8]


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


def build_costmap(
    grid: OccupancyGrid,
    inscribed_radius_m: float,
    inflation_radius_m: float,
    cost_scaling: float,
    scan_points_xy: npt.NDArray[np.float64] | None = None,
    unknown_is_lethal: bool = False,
) -> Costmap:
    """Inflated costs of the map's occupied cells plus scan end points (world frame) falling inside the map."""
    obstacles = grid.data == OCCUPIED
    if scan_points_xy is not None and len(scan_points_xy):
        i, j = grid.world_to_cell(scan_points_xy[:, 0], scan_points_xy[:, 1])
        ok = grid.in_bounds(i, j)
        obstacles = obstacles.copy()
        obstacles[j[ok], i[ok]] = True
    if unknown_is_lethal:
        obstacles = obstacles | (grid.data == UNKNOWN)
    d = distance_to(obstacles) * grid.resolution_m
    costs = inflate_distance(d, inscribed_radius_m, inflation_radius_m, cost_scaling)
    return Costmap(costs, grid.resolution_m, grid.origin_x_m, grid.origin_y_m, d.astype(np.float32))
