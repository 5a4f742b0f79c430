"""Open tours: the order in which to visit N points, starting from the robot, that minimises the total cost, as
in FUEL's global tour over frontier viewpoints (Zhou et al., "FUEL: Fast UAV Exploration using Incremental
Frontier Structure and Hierarchical Planning", RA-L 2021, section V-B: an asymmetric TSP whose start is the
current pose and whose return leg costs nothing).

Pure kernels, arrays in, order out:
- :func:`held_karp`: the exact answer by dynamic programming over subsets (Held & Karp 1962), O(2^N N^2);
- :func:`two_opt`: nearest neighbour, then segment reversals while one shortens the tour (Croes 1958);
- :func:`open_tour`: the exact answer for up to ``exact_max`` points, 2-opt beyond;
- :func:`split_tours`: a team's points split into one open tour per robot, the longest kept short (min-max
  insertion).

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


def split_tours(points: Costs, robots: Costs) -> npt.NDArray[np.int64]:
    """The robot (row of ``robots``, N x 2) that visits each point (row of ``points``, M x 2): a partition of the
    points into open tours, one per robot, that keeps the longest tour short (min-max insertion, as in the
    multi-vehicle routing heuristics of RACER's team partition, Zhou et al. 2023). Straight-line costs throughout,
    so that every robot of a team computes the same split from the same points and positions.

    Repeatedly, over every point left and every robot, the cheapest place to insert the point into that robot's
    tour (between two stops, or at its end); of these the insertion with the least resulting longest tour wins,
    and among those that leave the longest tour as it is, the cheapest. A robot with many points near it thus
    takes those it can add without becoming the team's longest tour, and the rest go to robots farther off."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    robots = np.asarray(robots, dtype=np.float64).reshape(-1, 2)
    m, n = len(points), len(robots)
    owner = np.full(m, -1, dtype=np.int64)
    if m == 0 or n == 0:
        return owner
    stops: list[list[int]] = [[] for _ in range(n)]  # point indices in tour order
    lengths = np.zeros(n)
    left = np.ones(m, dtype=bool)
    for _ in range(m):
        idx = np.flatnonzero(left)
        best: tuple[float, float, int, int, int] | None = None  # (longest after, delta, robot, point, slot)
        longest = float(lengths.max())
        for r in range(n):
            seq = np.vstack([robots[r : r + 1], points[stops[r]]])  # the robot, then its stops
            d = np.hypot(seq[:, None, 0] - points[None, idx, 0], seq[:, None, 1] - points[None, idx, 1])
            cost = np.empty((len(seq), len(idx)))
            cost[-1] = d[-1]  # after the last stop
            if len(seq) > 1:
                edge = np.hypot(*(seq[1:] - seq[:-1]).T)
                cost[:-1] = d[:-1] + d[1:] - edge[:, None]  # between stop s and s + 1
            slot = np.argmin(cost, axis=0)
            delta = cost[slot, np.arange(len(idx))]
            after = np.maximum(longest, lengths[r] + delta)
            k = int(np.lexsort((delta, after))[0])
            cand = (float(after[k]), float(delta[k]), r, int(idx[k]), int(slot[k]))
            if best is None or cand[:2] < best[:2]:
                best = cand
        assert best is not None
        _, delta_m, r, p, s = best
        stops[r].insert(s, p)  # slot s: after the robot (0) or after stop s - 1, i.e. before stop s
        lengths[r] += delta_m
        owner[p] = r
        left[p] = False
    return owner
