"""Exploration strategies behind a small registry (``--strategy``).

- ``largest`` (the reference, Algorithm 2): the centroid of the largest safe frontier cluster.
- ``nearest`` (baseline): the frontier cluster with the smallest path cost from the robot.
- ``random`` (baseline): a random reachable free cell 1-4 m away (a seeded random walk).
- ``gain`` (sarbot): for each cluster, the reachable frontier cell with the best information gain per metre:
  gain = unknown area within 80 % of the sensor range of the cell (a disc count by row prefix sums; optionally
  the area a sensor there could see, by rays over the map that stop at occupied cells), cost = path length from
  the robot + a turn penalty; goals that failed are blacklisted for a while; the current goal is kept unless
  another is clearly better (hysteresis), and dropped as soon as the area around it has become known.
- ``tour`` (sarbot): the frontier cut into pieces, one viewpoint each (as ``gain`` picks cells), ordered into the
  least-cost open tour from the robot (FUEL's global tour, Zhou et al. 2021; explore/tour.py); the goal is the
  tour's first viewpoint.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import FREE, UNKNOWN
from sarbot.core.registry import Registry
from sarbot.core.transforms import wrap_angles
from sarbot.explore.context import Context as Context
from sarbot.explore.context import Goal as Goal
from sarbot.explore.context import WindowCosts as WindowCosts
from sarbot.explore.frontier import Cluster, FrontierTracker, find_frontiers, to_world, visible_unknown_m2
from sarbot.explore.gain_map import DiscGain, behind_walls
from sarbot.explore.tour import open_tour, split_tours, tour_cost


class StrategyBase:
    """One method: :meth:`choose` returns the next goal or None (nothing left to explore). Options (settings by
    name) override the class's attributes of the same name; others are ignored (each strategy has its own)."""

    reconsiders = False  # chooses again every period while a goal runs (else only when the robot is idle)

    def __init__(self, options: Mapping[str, float | bool] | None = None) -> None:
        for name, v in (options or {}).items():
            if hasattr(type(self), name):
                setattr(self, name, v)

    def choose(self, ctx: Context) -> Goal | None:  # pragma: no cover - interface
        raise NotImplementedError


_STRATEGIES: Registry[type[StrategyBase]] = Registry("strategy")
register_strategy = _STRATEGIES.register
strategy_names = _STRATEGIES.names


def strategy_class(name: str) -> type[StrategyBase]:
    return _STRATEGIES.get(name)


def make_strategy(name: str, options: Mapping[str, float | bool] | None = None) -> StrategyBase:
    return _STRATEGIES.get(name)(options)


@register_strategy("largest")
class LargestFrontier(StrategyBase):
    """The reference (Algorithm 2): the centroid of the largest cluster after the safety filter (d_safe = 10
    cells), clusters taken largest first.

    Two settings make the variants the reproduction compares (docs/reproduce.md):
    - ``min_goal_distance_m`` (1.0; 0 is the reference's rule): skip a centroid the robot already stands on. On a
      map whose beams without a return clear a disc, the first frontier is a ring centred on the robot, whose
      centroid is the robot's own position: the goal would be reached at once, forever.
    - ``goal_at_cell`` (false: the reference's centroid): the cluster's cell nearest its centroid instead, which
      lies on the frontier whatever the cluster's shape (a ring's, an L's centroid lies off it)."""

    d_safe_cells = 10
    min_goal_distance_m = 1.0
    goal_at_cell = False

    def choose(self, ctx: Context) -> Goal | None:
        for c in find_frontiers(ctx.grid, self.d_safe_cells):
            ci, cj = c.centroid_ij
            if self.goal_at_cell:
                k = int(np.argmin((c.cells_ij[:, 0] - ci) ** 2 + (c.cells_ij[:, 1] - cj) ** 2))
                ci, cj = float(c.cells_ij[k, 0]), float(c.cells_ij[k, 1])
            xy = to_world(ctx.grid, ci, cj)
            if math.hypot(xy[0] - ctx.pose.x, xy[1] - ctx.pose.y) < self.min_goal_distance_m:
                continue
            if not ctx.blacklisted(xy):
                return Goal(xy, float(c.size), "largest cluster")
        return None


def _reachable_cells(
    ctx: Context, c: Cluster, dist: WindowCosts | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    d = (dist if dist is not None else ctx.path_cost_within(math.inf)[0]).at(c.cells_ij)
    ok = np.isfinite(d)
    return c.cells_ij[ok], d[ok]


@register_strategy("nearest")
class NearestFrontier(StrategyBase):
    """Baseline: the cluster whose nearest reachable cell has the smallest path cost (goal: that cell)."""

    d_safe_cells = 10

    def choose(self, ctx: Context) -> Goal | None:
        best: tuple[float, tuple[float, float]] | None = None
        for c in find_frontiers(ctx.grid, self.d_safe_cells):
            cells, d = _reachable_cells(ctx, c)
            if not len(cells):
                continue
            k = int(np.argmin(d))
            xy = to_world(ctx.grid, float(cells[k, 0]), float(cells[k, 1]))
            if ctx.blacklisted(xy):
                continue
            if best is None or d[k] < best[0]:
                best = (float(d[k]), xy)
        return None if best is None else Goal(best[1], -best[0], "nearest frontier")


@register_strategy("random")
class RandomWalk(StrategyBase):
    """Baseline: a random reachable free cell 1-4 m (path) away, while any frontier is left."""

    def choose(self, ctx: Context) -> Goal | None:
        if not find_frontiers(ctx.grid, 10):
            return None
        dist = ctx.path_cost()
        jj, ii = np.nonzero((ctx.grid.data == FREE) & (dist >= 1.0) & (dist <= 4.0) & (ctx.costmap.costs < 100))
        if not len(jj):
            return None
        k = int(ctx.rng.integers(len(jj)))
        return Goal(to_world(ctx.grid, float(ii[k]), float(jj[k])), 0.0, "random walk")


@register_strategy("gain")
class InformationGain(StrategyBase):
    """sarbot's strategy: best unknown-area-in-range per metre, with hysteresis and blacklisting."""

    reconsiders = True

    turn_cost_m_per_rad = 0.8  # a radian of turning towards a goal counts as 0.8 m of path (tuned: 3 seeds)
    hysteresis = 1.5  # a new goal must be this much better than the current one
    range_fraction = 0.8  # the gain disc's radius as a share of the sensor range
    min_gain_m2 = 0.5
    d_safe_cells = 4  # the costmap already keeps goals off walls; a small margin keeps frontiers honest
    candidates_per_cluster = 24
    # Ray-cast gain (unknown space behind walls does not count) gave steadier paths (63 m, 75 % at 116 s over 3
    # seeds) but lower final coverage here (0.985-1.0 against 0.998-1.0 for the disc count, 5 seeds): off for now.
    ray_cast_gain = False
    ray_cast_disc_weight = 0.05  # with the ray-cast gain: the share of the disc count added to what rays see
    # Unknown cells behind the walls seen so far (nearer to an occupied cell than to any free one, and no pocket)
    # count this much (1: like any other unknown cell): the disc count pulls goals towards walls, whose far side
    # stays unknown for good
    behind_walls_weight = 1.0
    pocket_m = 0.75  # unknown pockets up to twice this wide, known on both sides, are not behind a wall

    # Path costs are searched in a window around the robot first, then in windows twice as large each time, and
    # over the whole map only when no window can prove its best goal (a full-map search was the largest single
    # cost of a mission, and in a large building the best goal is mostly far nearer than the map's far end). The
    # first window's half-size is twice the sensor range: frontiers lie about a range from where the robot has
    # been, and a smaller window's bound (its inner edge) lies short of them, so it can rarely prove anything
    window_radii_m: tuple[float, ...] = ()  # the windows' half-sizes instead (then doubling on)
    window_growth = 2.0  # <= 1: after the first windows, the whole map
    # While a goal runs, the windows beyond the first are searched only this often (s); between, the running goal
    # is kept unless the first window's best beats its score (from the last whole search) by the hysteresis. Late
    # in a mission the frontier lies far off and every choice would search most of the map; what changes within a
    # second lies within the robot's sensor range, which the first window holds. 1 s: every period
    far_period_s = 5.0
    far_stride = 2  # the windows beyond the first search a lattice this many map cells coarse (2: as the first)
    _tracker: FrontierTracker | None = None  # the frontier of this mission's successive maps
    _far: tuple[float, tuple[float, float], float] | None = None  # the last whole search: when, its goal, score

    def _windows(self, ctx: Context) -> Iterator[float]:
        if self.ray_cast_gain:
            yield math.inf
            return
        radii = self.window_radii_m or (2.0 * ctx.sensor_range_m,)
        yield from radii
        extent_m = max(ctx.grid.data.shape) * ctx.grid.resolution_m
        radius_m = radii[-1]
        while self.window_growth > 1.0 and radius_m < extent_m:
            radius_m *= self.window_growth
            yield radius_m
        yield math.inf

    def gain_and_frontiers(self, ctx: Context) -> tuple[DiscGain, list[Cluster], int]:
        """The unknown area (m^2) within range of a cell (a disc count, evaluated at the cells asked for), the
        frontier clusters, and the disc's radius in cells; no clusters when nothing is unknown."""
        grid = ctx.grid
        res = grid.resolution_m
        unknown_mask = grid.data == UNKNOWN
        r = max(1, round(ctx.sensor_range_m * self.range_fraction / res))
        if not unknown_mask.any():
            return DiscGain.of(np.zeros(grid.data.shape), r, res * res), [], r
        unknown = unknown_mask.astype(np.float32)
        if self.behind_walls_weight != 1.0:
            unknown[behind_walls(grid.data, round(self.pocket_m / res))] = self.behind_walls_weight
        if self._tracker is None or self._tracker.d_safe_cells != self.d_safe_cells:
            self._tracker = FrontierTracker(self.d_safe_cells, min_size=5)
        return DiscGain.of(unknown, r, res * res), self._tracker.find(grid), r

    def choose(self, ctx: Context) -> Goal | None:
        grid = ctx.grid
        res = grid.resolution_m
        gain_map, frontiers, r = self.gain_and_frontiers(ctx)
        if not frontiers:
            return None
        # every frontier cell's gain in one look-up (a large building has hundreds of clusters), then per cluster
        cells = np.concatenate([c.cells_ij for c in frontiers])
        all_gains = gain_map.at(cells)
        gains = np.split(all_gains, np.cumsum([len(c.cells_ij) for c in frontiers])[:-1])
        # what bounds a cell's score without its path length: its gain, its turn, and the straight line to it
        keep = ctx.costmap.costs[cells[:, 1], cells[:, 0]] < min(200, ctx.plan_max_cost)
        cells, gain = cells[keep], all_gains[keep]
        x = grid.origin_x_m + (cells[:, 0] + 0.5) * res - ctx.pose.x
        y = grid.origin_y_m + (cells[:, 1] + 0.5) * res - ctx.pose.y
        line_m = np.hypot(x, y)
        turn_m = self.turn_cost_m_per_rad * np.abs(wrap_angles(np.arctan2(y, x) - ctx.pose.theta))
        margin = self.hysteresis if ctx.current is not None else 1.0
        for k, radius_m in enumerate(self._windows(ctx)):
            dist, bound_m = ctx.path_cost_within(radius_m, int(self.far_stride) if k else None)
            best, current_score = self._rank(ctx, frontiers, gains, dist, r)
            if math.isinf(bound_m):
                break
            # A cell whose path length the window does not know has one >= bound and >= the straight line, so
            # it scores at most gain / (max(bound, line) + turn + 0.5). When the best goal inside beats every such
            # bound (by the hysteresis margin while a goal runs), no cell outside can change the choice, nor the
            # kept goal's score: the windowed answer is the whole-map answer.
            out = ~np.isfinite(dist.at(cells))
            upper = gain[out] / (np.maximum(bound_m, line_m[out]) + turn_m[out] + 0.5)
            if best is not None and (not len(upper) or best.score > margin * float(upper.max())):
                break
            far_score = self._far_score(ctx) if k == 0 else None
            if far_score is not None:
                # the search beyond is not due: the first window's best against the running goal's last score
                kept = max(far_score, current_score)
                if best is not None and best.score > self.hysteresis * kept:
                    return best
                return Goal(ctx.current.xy, kept, "keep current goal") if ctx.current is not None else best
        if best is None:
            return None
        # hysteresis: keep heading for the current goal while it is still worth it and not clearly beaten
        chosen = best
        if ctx.current is not None and current_score > -math.inf and best.score < self.hysteresis * current_score:
            chosen = Goal(ctx.current.xy, current_score, "keep current goal")
        if k >= 1:
            self._far = (ctx.now_s, chosen.xy, chosen.score)
        return chosen

    def _far_score(self, ctx: Context) -> float | None:
        """The running goal's score from the last search beyond the first window, while the next is not due."""
        if ctx.current is None or self._far is None:
            return None
        far_s, far_xy, far_score = self._far
        if far_xy != ctx.current.xy or ctx.now_s - far_s >= self.far_period_s - 1e-9:
            return None
        return far_score

    def _rank(
        self,
        ctx: Context,
        frontiers: list[Cluster],
        gains: list[npt.NDArray[np.float64]],
        dist: WindowCosts,
        r: int,
    ) -> tuple[Goal | None, float]:
        """The best goal (each cluster's best cell by gain per metre; ``gains``: the clusters' cells' gains) and
        the current goal's score (-inf when no cluster's best cell lies within 1 m of it)."""
        grid = ctx.grid
        res = grid.resolution_m
        best: Goal | None = None
        current_score = -math.inf
        for c, cluster_gain in zip(frontiers, gains, strict=True):
            d = dist.at(c.cells_ij)
            ok = np.isfinite(d) & (ctx.costmap.costs[c.cells_ij[:, 1], c.cells_ij[:, 0]] < min(200, ctx.plan_max_cost))
            if not ok.any():
                continue
            cells, d, upper = c.cells_ij[ok], d[ok], cluster_gain[ok]
            g = upper
            if self.ray_cast_gain:
                # the disc count preselects; rays cast over the map then measure what a sensor there could see.
                # Rays are sparse far out: a small pocket between two rays still counts a little (5 % of the
                # disc count by default), so that the last bits of a room are visited rather than declared unseeable
                keep = np.argsort(-upper / (d + 0.5), kind="stable")[: self.candidates_per_cluster]
                cells, d, upper = cells[keep], d[keep], upper[keep]
                g = visible_unknown_m2(grid.data, cells, r, res) + self.ray_cast_disc_weight * upper
            x = grid.origin_x_m + (cells[:, 0] + 0.5) * res
            y = grid.origin_y_m + (cells[:, 1] + 0.5) * res
            turn = np.abs(wrap_angles(np.arctan2(y - ctx.pose.y, x - ctx.pose.x) - ctx.pose.theta))
            score = g / (d + self.turn_cost_m_per_rad * turn + 0.5)
            if ctx.claims or ctx.teammates:
                score = score * ctx.claim_factor(x, y)
            # cells near a blacklisted goal are left, not the whole cluster: a long frontier whose best cell the
            # robot could not reach may still be seen from another of its cells
            score = np.where(ctx.blacklisted_many(x, y), -np.inf, score)
            k = int(np.argmax(score))
            if not np.isfinite(score[k]) or upper[k] < self.min_gain_m2:
                continue
            xy = (float(x[k]), float(y[k]))
            if ctx.current is not None and math.hypot(xy[0] - ctx.current.xy[0], xy[1] - ctx.current.xy[1]) < 1.0:
                current_score = max(current_score, float(score[k]))
            if best is None or score[k] > best.score:
                best = Goal(xy, float(score[k]), f"gain {g[k]:.1f} m2 at {d[k]:.1f} m")
        return best, current_score


@register_strategy("tour")
class FrontierTour(InformationGain):
    """sarbot's tour strategy (after FUEL, Zhou et al. 2021): the frontier split into pieces at most ``piece_m`` on a
    side, each piece's viewpoint its reachable cell with the best gain per metre (as ``gain``), pieces with less than
    ``min_gain_m2`` of unknown area in range left; the viewpoints ordered into the least-cost open tour from the
    robot (path length + turn to the first, straight lines between the others), and the goal is the tour's first.
    Greedy gain leaves a nearby corner for later when a larger area beckons; in a tour, leaving it costs the way
    back to it. The running goal is kept while a tour starting there is at most ``hysteresis_m`` longer."""

    piece_m = 2.0
    hysteresis_m = 1.0
    # the tour's stretch after its first viewpoint, up to this many sensor ranges along it, is the goal's route: a
    # team's robots of higher index leave those viewpoints too. Off (0): in the warehouse (10 seeds) a 2-range
    # route took two robots 0.63x one robot's time against 0.55x with the goal alone, three 0.48x against 0.50x
    route_ranges = 0.0
    # a team: the viewpoints split among the robots still exploring, min-max (``tour.split_tours``); each robot
    # tours its own share (all of them when its share is empty)
    team_split = False
    detour_factor = 1.0  # straight lines between viewpoints, times this, stand for their path lengths
    # the space behind the walls seen so far counts a quarter (hall: the same hazards, missions 14 % shorter; the
    # warehouse and the office as with 1: docs/exploration.md)
    behind_walls_weight = 0.25

    def choose(self, ctx: Context) -> Goal | None:
        views = self.viewpoints(ctx)
        if self.team_split and ctx.partners and len(views) > 1:
            robots = np.array([(ctx.pose.x, ctx.pose.y), *ctx.partners])
            owner = split_tours(np.array([v[0] for v in views]), robots)
            if (owner == 0).any():
                views = [v for v, o in zip(views, owner, strict=True) if o == 0]
        if (ctx.claims or ctx.teammates) and views:
            # a tour leaves the viewpoints teammates are headed for (half their value claimed) while others remain
            left = ctx.claim_factor(np.array([v[0][0] for v in views]), np.array([v[0][1] for v in views]))
            if (left >= 0.5).any():
                views = [v for v, f in zip(views, left, strict=True) if f >= 0.5]
        if not views:
            return None
        xy = np.array([v[0] for v in views])
        start = np.array([v[1] for v in views])
        between = self.detour_factor * np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        order = open_tour(start, between)
        length = tour_cost(order, start, between)
        first = order[0]
        if ctx.current is not None:
            near = np.hypot(xy[:, 0] - ctx.current.xy[0], xy[:, 1] - ctx.current.xy[1])
            k = int(np.argmin(near))
            if near[k] < 1.0 and k != first:
                rest = [i for i in range(len(views)) if i != k]
                sub = open_tour(between[k, rest], between[np.ix_(rest, rest)])
                kept = [k, *(rest[i] for i in sub)]
                if tour_cost(kept, start, between) <= length + self.hysteresis_m:
                    route = self._route(kept, xy, between, ctx.sensor_range_m)
                    return Goal(ctx.current.xy, -length, "keep current goal", route)
        (x, y), d, g = views[first]
        route = self._route(order, xy, between, ctx.sensor_range_m)
        return Goal((x, y), -length, f"tour of {len(views)} ({length:.1f} m): gain {g:.1f} m2 at {d:.1f} m", route)

    def _route(
        self, order: list[int], xy: npt.NDArray[np.float64], between: npt.NDArray[np.float64], range_m: float
    ) -> tuple[tuple[float, float], ...]:
        """The viewpoints after the tour's first, while the tour from the first is at most ``route_ranges``
        sensor ranges long."""
        out: list[tuple[float, float]] = []
        if self.route_ranges <= 0.0:
            return ()  # off: the goal alone is claimed
        length = 0.0
        for a, b in itertools.pairwise(order):
            length += float(between[a, b])
            if length > self.route_ranges * range_m:
                break
            out.append((float(xy[b, 0]), float(xy[b, 1])))
        return tuple(out)

    def viewpoints(self, ctx: Context) -> list[tuple[tuple[float, float], float, float]]:
        """Per frontier piece: (viewpoint xy, cost from the robot in m with the turn, unknown area in range m^2)."""
        gain_map, frontiers, r = self.gain_and_frontiers(ctx)
        if not frontiers:
            return []
        grid = ctx.grid
        res = grid.resolution_m
        dist, _ = ctx.path_cost_within(math.inf)
        out = []
        for c in frontiers:
            cells, d = _reachable_cells(ctx, c, dist)
            ok = ctx.costmap.costs[cells[:, 1], cells[:, 0]] < min(200, ctx.plan_max_cost)
            cells, d = cells[ok], d[ok]
            if not len(cells):
                continue
            x = grid.origin_x_m + (cells[:, 0] + 0.5) * res
            y = grid.origin_y_m + (cells[:, 1] + 0.5) * res
            g = gain_map.at(cells)
            turn = self.turn_cost_m_per_rad * np.abs(
                wrap_angles(np.arctan2(y - ctx.pose.y, x - ctx.pose.x) - ctx.pose.theta)
            )
            score = np.where(ctx.blacklisted_many(x, y), -np.inf, g / (d + turn + 0.5))
            # pieces on a fixed world lattice, so that a frontier's pieces stay put while it shrinks
            lattice = np.floor(np.stack([x, y], axis=1) / self.piece_m).astype(np.int64)
            _, piece = np.unique(lattice, axis=0, return_inverse=True)
            for p in range(int(piece.max()) + 1):
                idx = np.flatnonzero(piece.ravel() == p)
                gk = g[idx]
                if self.ray_cast_gain:
                    # as in ``gain``: the disc count preselects, rays then measure what a sensor there could see
                    # (unknown space outside the building's walls, which the disc counts, is never seen)
                    idx = idx[np.argsort(-score[idx], kind="stable")[: self.candidates_per_cluster]]
                    gk = visible_unknown_m2(grid.data, cells[idx], r, res) + self.ray_cast_disc_weight * g[idx]
                best = np.where(np.isfinite(score[idx]), gk / (d[idx] + turn[idx] + 0.5), -np.inf)
                m = int(np.argmax(best))
                k = int(idx[m])
                if np.isfinite(best[m]) and g[k] >= self.min_gain_m2:
                    out.append(((float(x[k]), float(y[k])), float(d[k] + turn[k]), float(gk[m])))
        return out
