"""Open tours: the order in which to visit N points, starting from the robot, that minimises the total cost, as
in FUEL's global tour over frontier viewpoints (Zhou et al., "FUEL: Fast UAV Exploration using Incremental
Frontier Structure and Hierarchical Planning", RA-L 2021, section V-B: an asymmetric TSP whose start is the
current pose and whose return leg costs nothing).

Pure kernels, arrays in, order out:
- :func:`held_karp`: the exact answer by dynamic programming over subsets (Held & Karp 1962), O(2^N N^2);
- :func:`two_opt`: nearest neighbour, then segment reversals while one shortens the tour (Croes 1958);
- :func:`open_tour`: the exact answer for up to ``exact_max`` points, 2-opt beyond.

``start_cost[k]`` is the cost from the robot to point k, ``cost[a, b]`` from point a to point b; the tour ends at
its last point.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

Costs = npt.NDArray[np.float64]


def tour_cost(order: list[int], start_cost: Costs, cost: Costs) -> float:
    """Cost of visiting the points in ``order`` from the robot (0 for no point)."""
    if not order:
        return 0.0
    return float(start_cost[order[0]] + sum(cost[a, b] for a, b in itertools.pairwise(order)))


def held_karp(start_cost: Costs, cost: Costs) -> list[int]:
    """The least-cost open tour, exactly: best[S, k] = least cost of visiting the set S, ending at k."""
    n = len(start_cost)
    if n == 0:
        return []
    full = 1 << n
    best = np.full((full, n), np.inf)
    back = np.full((full, n), -1, dtype=np.int64)
    for k in range(n):
        best[1 << k, k] = start_cost[k]
    bits = np.array([1 << k for k in range(n)])
    for s in range(1, full):
        row = best[s]
        if not np.isfinite(row).any():
            continue
        # extend every tour over s ending at a by one point b outside s
        outside = (s & bits) == 0
        if not outside.any():
            continue
        via = row[:, None] + cost  # (a, b)
        a_best = np.argmin(via, axis=0)
        value = via[a_best, np.arange(n)]
        for b in np.flatnonzero(outside):
            t = s | (1 << int(b))
            if value[b] < best[t, b]:
                best[t, b] = value[b]
                back[t, b] = a_best[b]
    s, k = full - 1, int(np.argmin(best[full - 1]))
    order = []
    while k >= 0:
        order.append(k)
        s, k = s & ~(1 << k), int(back[s, k])
    return order[::-1]


def two_opt(start_cost: Costs, cost: Costs, max_passes: int = 50) -> list[int]:
    """A nearest-neighbour tour improved by 2-opt moves: reversing order[i..j] replaces the edges into i and out of
    j (none after the last point: the tour is open) by edges into j and out of i; applied while one shortens it."""
    n = len(start_cost)
    if n == 0:
        return []
    order = [int(np.argmin(start_cost))]
    left = set(range(n)) - {order[0]}
    while left:
        a = order[-1]
        b = min(left, key=lambda k: (cost[a, k], k))
        order.append(b)
        left.remove(b)

    symmetric = bool(np.array_equal(cost, cost.T))

    def into(i: int) -> float:
        return float(start_cost[order[i]] if i == 0 else cost[order[i - 1], order[i]])

    for _ in range(max_passes):
        improved = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                before = into(i) + (cost[order[j], order[j + 1]] if j + 1 < n else 0.0)
                head = start_cost[order[j]] if i == 0 else cost[order[i - 1], order[j]]
                after = head + (cost[order[i], order[j + 1]] if j + 1 < n else 0.0)
                # the reversed segment's own edges change direction: they count for asymmetric costs
                inner = (
                    0.0
                    if symmetric
                    else sum(cost[order[k + 1], order[k]] - cost[order[k], order[k + 1]] for k in range(i, j))
                )
                if after + inner < before - 1e-9:
                    order[i : j + 1] = order[i : j + 1][::-1]
                    improved = True
        if not improved:
            break
    return order


def open_tour(start_cost: Costs, cost: Costs, exact_max: int = 9) -> list[int]:
    """The order to visit the points in: exact up to ``exact_max`` points, 2-opt beyond."""
    start_cost = np.asarray(start_cost, dtype=np.float64)
    cost = np.asarray(cost, dtype=np.float64)
    if len(start_cost) <= exact_max:
        return held_karp(start_cost, cost)
    return two_opt(start_cost, cost)
