"""What an exploration strategy may look at (:class:`Context`): the map, the costmap, the pose, time, a seeded
generator, the explorer's memory, a team's claims; path lengths from the robot over windows of the map
(:class:`WindowCosts`); and the goal a strategy returns (:class:`Goal`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from skimage.graph import MCP_Geometric

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import Costmap
from sarbot.nav.planner import reachable_from


@dataclass(frozen=True, slots=True)
class Goal:
    xy: tuple[float, float]
    score: float = 0.0
    reason: str = ""
    # the viewpoints a strategy means to visit after ``xy`` (the ``tour``'s next stretch): a team's claims
    route: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class WindowCosts:
    """Path lengths (m) from the robot over a window of the map (rows from ``j0``, columns from ``i0``), kept on
    the search's lattice (``coarse``, ``stride`` map cells per lattice cell) with the window's cells the robot can
    reach (``open_cells``, at the map's resolution); every cell outside the window, or not open, is inf."""

    coarse: npt.NDArray[np.float64]
    open_cells: npt.NDArray[np.bool_]
    j0: int
    i0: int
    stride: int = 1

    @property
    def lengths(self) -> npt.NDArray[np.float64]:
        """The window's lengths at the map's resolution (computed on each call)."""
        s = self.stride
        h, w = self.open_cells.shape
        fine = np.repeat(np.repeat(self.coarse, s, axis=0), s, axis=1)[:h, :w]
        return np.where(self.open_cells, fine, np.inf)

    def at(self, cells_ij: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """The length at each cell of an (N, 2) array of (i column, j row) map cells."""
        h, w = self.open_cells.shape
        jj, ii = cells_ij[:, 1] - self.j0, cells_ij[:, 0] - self.i0
        inside = (jj >= 0) & (jj < h) & (ii >= 0) & (ii < w)
        jj, ii = jj[inside], ii[inside]
        out = np.full(len(cells_ij), np.inf)
        s = self.stride
        out[inside] = np.where(self.open_cells[jj, ii], self.coarse[jj // s, ii // s], np.inf)
        return out


def _max_pool(fine: npt.NDArray[np.bool_], s: int) -> npt.NDArray[np.bool_]:
    """The coarse lattice: a cell True where any of its ``s`` x ``s`` cells is (an OR of the strided views: a
    max-pool without numpy's slow any(axis))."""
    fh, fw = fine.shape
    coarse = np.zeros((-(-fh // s), -(-fw // s)), dtype=bool)
    for dj in range(s):
        for di in range(s):
            part = fine[dj::s, di::s]
            coarse[: part.shape[0], : part.shape[1]] |= part
    return coarse


@dataclass
class Context:
    """What a strategy may look at: the map, the costmap, the pose, time, a seeded generator, and the explorer's
    memory (blacklist of failed goals with their expiry times, the current goal)."""

    grid: OccupancyGrid
    costmap: Costmap
    pose: Pose2D
    now_s: float
    rng: np.random.Generator
    sensor_range_m: float
    blacklist: dict[tuple[float, float], float] = field(default_factory=dict)
    current: Goal | None = None
    plan_max_cost: int = 220  # the navigator's planner keeps out of cells at or above this cost
    path_stride: int = 2  # path lengths are searched on a lattice this many cells coarse
    # a team's other robots' goals (map frame) and how much of a goal's value a claim takes at its centre
    claims: tuple[tuple[float, float], ...] = ()
    claim_weight: float = 0.9
    teammates: tuple[tuple[float, float], ...] = ()  # where they stand; a goal nearer one of them than to the
    nearer_weight: float = 1.0  # robot keeps this much of its value (a Voronoi split of the frontier; 1: off)
    partners: tuple[tuple[float, float], ...] = ()  # where the teammates still exploring stand (map frame)
    _dist: WindowCosts | None = None
    _lengths: npt.NDArray[np.float64] | None = None

    def path_cost(self) -> npt.NDArray[np.float64]:
        """Path length (m) from the robot to every cell over traversable space (inf where unreachable)."""
        if self._lengths is None:
            if self._dist is None:
                self._dist, _ = self.path_cost_within(math.inf)
            self._lengths = self._dist.lengths
        return self._lengths

    def path_cost_within(self, radius_m: float, stride: int | None = None) -> tuple[WindowCosts, float]:
        """Path lengths (m) up to a bound, and that bound: the search runs in the square window of half-size
        ``radius_m`` around the robot, on that window alone. Every path shorter than the distance R from the robot
        to the window's nearest inner edge stays inside the window (each step costs at least its length), so
        lengths below R are what the whole-map search gives; cells at R or more, or outside, or reachable only by
        leaving the window, get inf, and their length is >= R. R is inf when the window holds the whole map (then
        this is :meth:`path_cost`).

        The search runs on a lattice ``stride`` (default ``path_stride``) cells coarse (0.1 m on the 0.05 m map: a
        quarter of the cells, the largest single cost of a mission otherwise); a coarse cell is passable where any
        of its cells is (a blocked stretch here is an inflated obstacle, several cells thick, so this opens no
        wall), and each fine cell takes its coarse cell's length: goals are ranked, not driven to, so 0.1 m is
        plenty. Fine cells not 8-connected to the robot's at the map's own resolution get inf (a cell that shares a
        coarse cell with reachable ones may itself lie in a pocket the planner cannot enter: it would snap the goal
        to the nearest reachable cell, reach that, and the frontier would stay, chosen again forever)."""
        if self._dist is not None:
            return self._dist, math.inf
        s = max(1, int(self.path_stride if stride is None else stride))
        fh, fw = self.costmap.shape
        h, w = -(-fh // s), -(-fw // s)
        res = self.grid.resolution_m * s
        fi, fj = (int(v) for v in self.costmap.world_to_cell(self.pose.x, self.pose.y))
        j, i = min(max(fj // s, 0), h - 1), min(max(fi // s, 0), w - 1)
        n = h + w if math.isinf(radius_m) else max(1, int(radius_m / res))
        j0, j1, i0, i1 = max(0, j - n), min(h, j + n + 1), max(0, i - n), min(w, i + n + 1)
        inner = [
            k for k, edge in ((j - j0, j0 > 0), (j1 - 1 - j, j1 < h), (i - i0, i0 > 0), (i1 - 1 - i, i1 < w)) if edge
        ]
        bound_m = min(inner) * res if inner else math.inf
        fj0, fj1, fi0, fi1 = j0 * s, min(fh, j1 * s), i0 * s, min(fw, i1 * s)
        fine = np.asarray(self.costmap.costs[fj0:fj1, fi0:fi1] < self.plan_max_cost)
        window = np.where(_max_pool(fine, s), 1.0, np.inf)
        start = (j - j0, i - i0)
        window[start] = 1.0  # a robot standing in the inscribed zone still starts its paths here
        d, _ = MCP_Geometric(window, fully_connected=True).find_costs([start])
        coarse = np.asarray(d, dtype=np.float64) * res
        if not math.isinf(bound_m):
            coarse[coarse >= bound_m] = np.inf
        robot = (min(max(fj, fj0), fj1 - 1) - fj0, min(max(fi, fi0), fi1 - 1) - fi0)
        reach = reachable_from(np.where(fine, 1.0, np.inf), robot, max(1, round(0.3 / self.grid.resolution_m)))
        costs = WindowCosts(coarse, fine if reach is None else reach, fj0, fi0, s)
        if math.isinf(bound_m):
            self._dist = costs
        return costs, bound_m

    def blacklisted_many(
        self, x_m: npt.NDArray[np.floating[Any]], y_m: npt.NDArray[np.floating[Any]], radius_m: float = 0.6
    ) -> npt.NDArray[np.bool_]:
        """Per point: within ``radius_m`` of a goal blacklisted now."""
        out = np.zeros(np.shape(x_m), dtype=bool)
        for (bx, by), t in self.blacklist.items():
            if t > self.now_s:
                out |= np.hypot(x_m - bx, y_m - by) < radius_m
        return out

    def claim_factor(
        self, x_m: npt.NDArray[np.floating[Any]], y_m: npt.NDArray[np.floating[Any]]
    ) -> npt.NDArray[np.float64]:
        """Per point: what is left of a goal's value where teammates are headed (Burgard et al. 2005: a target d
        from a teammate's is seen by it with P(d) = 1 - d / sensor range, so its utility shrinks by
        ``claim_weight`` P(d); claims multiply)."""
        out = np.ones(np.shape(x_m))
        for cx, cy in self.claims:
            p = np.clip(1.0 - np.hypot(x_m - cx, y_m - cy) / self.sensor_range_m, 0.0, 1.0)
            out *= 1.0 - self.claim_weight * p
        if self.teammates and self.nearer_weight != 1.0:
            mine = np.hypot(x_m - self.pose.x, y_m - self.pose.y)
            theirs = np.min([np.hypot(x_m - tx, y_m - ty) for tx, ty in self.teammates], axis=0)
            out *= np.where(theirs < mine, self.nearer_weight, 1.0)
        return out

    def blacklisted(self, xy: tuple[float, float], radius_m: float = 0.6) -> bool:
        return bool(self.blacklisted_many(np.array([xy[0]]), np.array([xy[1]]), radius_m)[0])
