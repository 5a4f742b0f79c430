"""Global planners on the 8-connected costmap, behind a small registry.

Edge cost: step length x (1 + weight x cost / 252), so that paths keep to the middle of passages (Nav2
NavFn/Smac's cost-aware search). Cells at or above the inscribed cost are not traversable.
- ``dijkstra``: the reference's planner, by scikit-image's minimum-cost-path search (``MCP_Geometric``, a
  Dijkstra in Cython), stopped at the goal, in a window around start and goal that widens until it proves the
  path the least-cost one of the whole map.
- ``astar``: A* (Hart, Nilsson, Raphael 1968) with the octile-distance heuristic, in Python (heapq); slower per
  expanded cell, expands fewer.
A goal in an obstacle or unknown space snaps to the nearest traversable cell within a tolerance; a goal that
cannot be reached fails at once with a reason.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from skimage.graph import MCP_Geometric

from sarbot.core.registry import Registry
from sarbot.nav.costmap import INSCRIBED, MAX_NON_OBSTACLE, Costmap


class PlanningError(RuntimeError):
    """No path: the message says why (start blocked, goal unreachable, ...)."""


@dataclass(frozen=True, slots=True)
class Path:
    """World-frame waypoints (Nx2) from start to goal, and the goal actually used (after snapping)."""

    points_xy: npt.NDArray[np.float64]
    goal_xy: tuple[float, float]

    @property
    def length_m(self) -> float:
        d = np.diff(self.points_xy, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum()) if len(d) else 0.0


Cell = tuple[int, int]  # (j, i): row, column
PlannerFn = Callable[[npt.NDArray[np.float64], Cell, Cell], list[Cell]]
_PLANNERS: Registry[PlannerFn] = Registry("planner")
register_planner = _PLANNERS.register
planner_names = _PLANNERS.names


def traversal_cost(costmap: Costmap, cost_weight: float, max_cost: int = int(INSCRIBED)) -> npt.NDArray[np.float64]:
    """Per-cell multiplier of step length; inf where not traversable (cost >= ``max_cost``)."""
    # one entry per cost value, looked up per cell (costs are uint8): the same numbers as per-cell arithmetic
    table = 1.0 + cost_weight * np.arange(256, dtype=np.float64) / MAX_NON_OBSTACLE
    table[max(0, max_cost) :] = np.inf
    return np.asarray(table[costmap.costs])


@register_planner("dijkstra")
def dijkstra(cost: npt.NDArray[np.float64], start: Cell, goal: Cell) -> list[Cell]:
    """The least-cost path, searched in a window around start and goal first (widened until it proves itself).

    A path that leaves the window passes a cell p just outside it and costs at least |s - p| + |p - g| (each step
    costs at least its length: cost multipliers are >= 1), so a path found inside that costs no more than the
    smallest such sum over the cells around the window is the whole map's least cost; else the window grows to
    hold the ellipse of cheaper paths (|s - p| + |p - g| <= the cost found), which proves the next search, or
    triples where no path was found. A window of half the map or more is the whole map. Most paths are proven in
    the first window: the search (and its set-up, in proportion to the area) is spared the rest of the map."""
    h, w = cost.shape
    (sj, si), (gj, gi) = start, goal
    window = _box(start, goal, max(10, max(abs(sj - gj), abs(si - gi)) // 2), (h, w))
    while True:
        j0, j1, i0, i1 = window
        if (j1 - j0) * (i1 - i0) >= 0.5 * h * w:
            j0, j1, i0, i1 = 0, h, 0, w  # most of the map: search it all at once
        whole = j0 == 0 and i0 == 0 and j1 == h and i1 == w
        mcp = MCP_Geometric(cost[j0:j1, i0:i1], fully_connected=True)
        acc, _ = mcp.find_costs([(sj - j0, si - i0)], [(gj - j0, gi - i0)])
        found = float(acc[gj - j0, gi - i0])
        if whole or (math.isfinite(found) and found <= _detour_bound(start, goal, (j0, j1, i0, i1), (h, w))):
            if not math.isfinite(found):
                return []
            return [(int(j) + j0, int(i) + i0) for j, i in mcp.traceback((gj - j0, gi - i0))]
        if math.isfinite(found):
            # every cheaper path lies in the ellipse |s - p| + |p - g| <= found: a window holding it proves the
            # next search (a larger window only finds a path as cheap or cheaper)
            window = _ellipse_box(start, goal, found, (h, w))
        else:
            m = max(j1 - j0, i1 - i0)
            window = (max(0, j0 - m), min(h, j1 + m), max(0, i0 - m), min(w, i1 + m))


def _box(start: Cell, goal: Cell, margin: int, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    (sj, si), (gj, gi) = start, goal
    h, w = shape
    return (
        max(0, min(sj, gj) - margin),
        min(h, max(sj, gj) + margin + 1),
        max(0, min(si, gi) - margin),
        min(w, max(si, gi) + margin + 1),
    )


def _ellipse_box(start: Cell, goal: Cell, cost: float, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """The cells' bounding box (one cell of margin) of the ellipse with foci start and goal and |s-p|+|p-g| <= cost."""
    (sj, si), (gj, gi) = start, goal
    h, w = shape
    cj, ci = 0.5 * (sj + gj), 0.5 * (si + gi)
    a = 0.5 * cost
    half = 0.5 * math.hypot(gj - sj, gi - si)
    b = math.sqrt(max(a * a - half * half, 0.0))
    phi = math.atan2(gj - sj, gi - si)
    ei = math.sqrt((a * math.cos(phi)) ** 2 + (b * math.sin(phi)) ** 2)
    ej = math.sqrt((a * math.sin(phi)) ** 2 + (b * math.cos(phi)) ** 2)
    return (
        max(0, math.floor(cj - ej) - 1),
        min(h, math.ceil(cj + ej) + 2),
        max(0, math.floor(ci - ei) - 1),
        min(w, math.ceil(ci + ei) + 2),
    )


def _detour_bound(start: Cell, goal: Cell, window: tuple[int, int, int, int], shape: tuple[int, int]) -> float:
    """The least |s - p| + |p - g| (cells) over the cells p just outside the window (inf where none is)."""
    j0, j1, i0, i1 = window
    h, w = shape
    rings = []
    cols = np.arange(max(0, i0 - 1), min(w, i1 + 1))
    rows = np.arange(max(0, j0 - 1), min(h, j1 + 1))
    if j0 > 0:
        rings.append(np.stack([np.full(len(cols), j0 - 1), cols], axis=1))
    if j1 < h:
        rings.append(np.stack([np.full(len(cols), j1), cols], axis=1))
    if i0 > 0:
        rings.append(np.stack([rows, np.full(len(rows), i0 - 1)], axis=1))
    if i1 < w:
        rings.append(np.stack([rows, np.full(len(rows), i1)], axis=1))
    if not rings:
        return math.inf
    p = np.concatenate(rings).astype(np.float64)
    return float(
        np.min(np.hypot(p[:, 0] - start[0], p[:, 1] - start[1]) + np.hypot(p[:, 0] - goal[0], p[:, 1] - goal[1]))
    )


_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@register_planner("astar")
def astar(cost: npt.NDArray[np.float64], start: Cell, goal: Cell) -> list[Cell]:
    h, w = cost.shape
    gj, gi = goal
    sqrt2 = math.sqrt(2.0)

    def heuristic(j: int, i: int) -> float:
        dj, di = abs(j - gj), abs(i - gi)
        return (dj + di) + (sqrt2 - 2.0) * min(dj, di)  # octile distance, admissible (cost >= 1 per step)

    g = {start: 0.0}
    parent: dict[Cell, Cell] = {}
    openq = [(heuristic(*start), 0.0, start)]
    closed: set[Cell] = set()
    while openq:
        _, gc, cur = heapq.heappop(openq)
        if cur in closed:
            continue
        if cur == goal:
            path = [cur]
            while cur in parent:
                cur = parent[cur]
                path.append(cur)
            return path[::-1]
        closed.add(cur)
        cj, ci = cur
        for dj, di in _NEIGHBOURS:
            nj, ni = cj + dj, ci + di
            if not (0 <= nj < h and 0 <= ni < w):
                continue
            c = cost[nj, ni]
            if not math.isfinite(c):
                continue
            step = (sqrt2 if dj and di else 1.0) * 0.5 * (c + cost[cj, ci])
            ng = gc + step
            nxt = (nj, ni)
            if ng < g.get(nxt, math.inf):
                g[nxt] = ng
                parent[nxt] = cur
                heapq.heappush(openq, (ng + heuristic(nj, ni), ng, nxt))
    return []


def snap_goal(
    cost: npt.NDArray[np.float64], goal: Cell, tolerance_cells: int, among: npt.NDArray[np.bool_] | None = None
) -> Cell | None:
    """The traversable cell nearest to ``goal`` within the tolerance (the goal itself when traversable); with
    ``among`` (the cost's shape), only its cells count."""
    h, w = cost.shape
    j, i = goal
    j0, j1 = max(0, j - tolerance_cells), min(h, j + tolerance_cells + 1)
    i0, i1 = max(0, i - tolerance_cells), min(w, i + tolerance_cells + 1)
    if j0 >= j1 or i0 >= i1:
        return None
    window = np.isfinite(cost[j0:j1, i0:i1])
    if among is not None:
        window &= among[j0:j1, i0:i1]
    if not window.any():
        return None
    jj, ii = np.nonzero(window)
    d2 = (jj + j0 - j) ** 2 + (ii + i0 - i) ** 2
    k = int(np.argmin(d2))
    if d2[k] > tolerance_cells**2:
        return None
    return int(jj[k] + j0), int(ii[k] + i0)


def plan(
    costmap: Costmap,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    planner: str = "dijkstra",
    cost_weight: float = 3.0,
    goal_tolerance_m: float = 0.5,
    start_tolerance_m: float = 0.3,
    max_cost: int = int(INSCRIBED),
    keep_out: npt.NDArray[np.bool_] | None = None,
) -> Path:
    """A path from start to goal (snapped), or :class:`PlanningError` saying why there is none. Cells of
    ``keep_out`` (the costmap's shape) are closed to the path, as obstacles are, but not to the controller."""
    if planner not in _PLANNERS:
        raise PlanningError(f"unknown planner {planner!r}; known: {', '.join(planner_names())}")
    cost = traversal_cost(costmap, cost_weight, max_cost)
    if keep_out is not None:
        cost[keep_out] = np.inf
    h, w = cost.shape
    si, sj = (int(v) for v in costmap.world_to_cell(*start_xy))
    gi, gj = (int(v) for v in costmap.world_to_cell(*goal_xy))
    if not (0 <= si < w and 0 <= sj < h):
        raise PlanningError(f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) is outside the map")
    res = costmap.resolution_m
    start = snap_goal(cost, (sj, si), max(1, round(start_tolerance_m / res)))
    if start is None:
        raise PlanningError(f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) is inside an obstacle")
    goal_cell = (min(max(gj, 0), h - 1), min(max(gi, 0), w - 1))
    tolerance = max(1, round(goal_tolerance_m / res))
    if snap_goal(cost, goal_cell, tolerance) is None:
        raise PlanningError(f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) has no free cell within {goal_tolerance_m} m")
    # the goal snaps to the nearest cell that the robot can reach (Nav2's goal tolerance): a goal in a free pocket
    # that obstacles close off (a frontier behind an object the map has not recorded yet) is approached, not failed
    reach = reachable(cost, start)
    goal = snap_goal(cost, goal_cell, tolerance, among=reach)
    if goal is None:
        raise PlanningError(f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) is not reachable from the start")
    cells = _PLANNERS.get(planner)(cost, start, goal)
    if not cells:
        raise PlanningError(f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) is not reachable from the start")
    jj = np.array([c[0] for c in cells])
    ii = np.array([c[1] for c in cells])
    x, y = costmap.cell_to_world(ii, jj)
    pts = np.stack([x, y], axis=1)
    pts[0] = start_xy
    gx, gy = costmap.cell_to_world(goal[1], goal[0])
    return Path(pts, (float(gx), float(gy)))


def reachable(cost: npt.NDArray[np.float64], start: Cell) -> npt.NDArray[np.bool_]:
    """Traversable cells 8-connected to ``start`` (a flood fill: fails fast for enclosed goals)."""
    # OpenCV's labelling (Bolelli et al.'s Spaghetti), five times faster than scipy.ndimage.label: one component's
    # cells are the same whatever the labels' numbering
    _, labels = cv2.connectedComponents(np.isfinite(cost).astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    lab = labels[start]
    return np.asarray(labels == lab) if lab else np.zeros(cost.shape, dtype=bool)


def reachable_from(cost: npt.NDArray[np.float64], cell: Cell, tolerance_cells: int) -> npt.NDArray[np.bool_] | None:
    """Traversable cells 8-connected to the traversable cell nearest ``cell`` within the tolerance, as the planner
    starts (a robot stalled in the inscribed zone still reaches what it can drive out to); None without one."""
    start = snap_goal(cost, cell, tolerance_cells)
    return None if start is None else reachable(cost, start)
