"""An example sarbot plugin: an exploration strategy of one's own, registered by name.

Run it (from the repository root):

    .venv/bin/sarbot run --plugin examples/plugins/closest_frontier.py --strategy closest --no-camera

or list it in a config file (``plugins: [closest_frontier.py]``, relative to the file) with its setting:

    plugins: [closest_frontier.py]
    explore:
      strategy_options: {min_cluster_cells: 20}

The strategy: the frontier cluster (at least ``min_cluster_cells`` cells, the reference's safety filter) whose
reachable cell lies nearest to the robot in a straight line; the goal is that cell, so it is always reachable
(a cluster's centroid may lie in an obstacle). docs/extending.md explains the pieces.
"""

from __future__ import annotations

import math

import numpy as np

from sarbot.explore.frontier import find_frontiers
from sarbot.explore.strategies import Context, Goal, StrategyBase, register_strategy


@register_strategy("closest")
class ClosestFrontier(StrategyBase):
    """The frontier cell nearest the robot (straight line) among the reachable cells of the clusters."""

    min_cluster_cells = 5  # a setting: explore.strategy_options.min_cluster_cells overrides it
    d_safe_cells = 10

    def choose(self, ctx: Context) -> Goal | None:
        dist = ctx.path_cost()  # path length (m) from the robot to every cell, inf where unreachable
        best: tuple[float, tuple[float, float]] | None = None
        for cluster in find_frontiers(ctx.grid, self.d_safe_cells, int(self.min_cluster_cells)):
            i, j = cluster.cells_ij[:, 0], cluster.cells_ij[:, 1]
            ok = np.isfinite(dist[j, i])
            if not ok.any():
                continue
            x, y = ctx.grid.cell_to_world(i[ok], j[ok])  # cell centres (the +0.5 convention)
            d = np.hypot(x - ctx.pose.x, y - ctx.pose.y)
            k = int(np.argmin(d))
            xy = (float(x[k]), float(y[k]))
            if ctx.blacklisted(xy) or math.hypot(xy[0] - ctx.pose.x, xy[1] - ctx.pose.y) < 0.3:
                continue
            if best is None or d[k] < best[0]:
                best = (float(d[k]), xy)
        return None if best is None else Goal(best[1], -best[0], "closest frontier")
