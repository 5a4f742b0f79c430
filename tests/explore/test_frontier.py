import numpy as np
import pytest

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.explore.frontier import clusters, find_frontiers, frontier_cells, safe, to_world
from sarbot.explore.strategies import Context, StrategyBase, make_strategy, register_strategy, strategy_names
from sarbot.nav.costmap import build_costmap

F, U, OCC = 0, -1, 100


def test_frontier_cells_exact() -> None:
    g = np.array(
        [
            [F, F, U],
            [F, OCC, U],
            [F, F, F],
        ],
        dtype=np.int8,
    )
    expected = np.array(
        [
            [False, True, False],
            [False, False, False],
            [False, False, True],
        ]
    )
    np.testing.assert_array_equal(frontier_cells(g), expected)
    # diagonal unknown neighbours do not count (4-neighbourhood)
    d = np.array([[U, OCC], [OCC, F]], dtype=np.int8)
    assert not frontier_cells(d).any()


def test_safety_filter_distance() -> None:
    g = np.zeros((1, 30), dtype=np.int8)
    g[0, 0] = OCC
    fr = np.ones((1, 30), dtype=bool)
    s = safe(fr, g, 10)
    assert not s[0, :11].any() and s[0, 11:].all()  # strictly farther than 10 cells


def test_clusters_sizes_and_centroids() -> None:
    m = np.zeros((10, 12), dtype=bool)
    m[1, 1:8] = True  # 7 cells in a row
    m[5, 5] = m[6, 6] = m[7, 7] = m[8, 8] = m[9, 9] = True  # a diagonal of 5: 8-connected
    m[3, 10] = m[4, 10] = True  # 2 cells: dropped
    cs = clusters(m, min_size=5)
    assert [c.size for c in cs] == [7, 5]
    assert cs[0].centroid_ij == pytest.approx((4.0, 1.0))
    assert cs[1].centroid_ij == pytest.approx((7.0, 7.0))


def test_centroid_to_world_convention() -> None:
    grid = OccupancyGrid(np.zeros((4, 4), np.int8), 0.05, -1.0, 2.0)
    assert to_world(grid, 2.0, 3.0) == pytest.approx((-1.0 + 2.5 * 0.05, 2.0 + 3.5 * 0.05))


def room_with_unknown_beyond_a_pillar() -> OccupancyGrid:
    """A known square surrounded by unknown space, with a pillar in its middle: the frontier is a ring whose
    centroid lies inside the pillar (occupied)."""
    data = np.full((80, 80), U, dtype=np.int8)
    data[20:61, 20:61] = F
    data[34:47, 34:47] = OCC
    return OccupancyGrid(data, 0.05, 0.0, 0.0)


def test_gain_goal_is_reachable_even_when_the_centroid_is_not() -> None:
    grid = room_with_unknown_beyond_a_pillar()
    cs = find_frontiers(grid, d_safe_cells=4)
    assert cs
    ci, cj = cs[0].centroid_ij
    assert grid.data[round(cj), round(ci)] == OCC  # the reference's goal would be inside the pillar
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    ctx = Context(grid, cm, Pose2D(1.5, 1.5, 0.0), 0.0, np.random.default_rng(0), 3.5)
    goal = make_strategy("gain").choose(ctx)
    assert goal is not None
    i, j = (int(v) for v in grid.world_to_cell(*goal.xy))
    assert grid.data[j, i] == F
    assert np.isfinite(ctx.path_cost()[j, i])
    assert cm.costs[j, i] < 200


def test_strategies_stop_when_nothing_is_left() -> None:
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    for name in ("largest", "nearest", "random", "gain"):
        ctx = Context(grid, cm, Pose2D(1.0, 1.0, 0.0), 0.0, np.random.default_rng(0), 3.5)
        assert make_strategy(name).choose(ctx) is None


def test_registry() -> None:
    assert {"largest", "nearest", "random", "gain"} <= set(strategy_names())
    with pytest.raises(ValueError, match="already registered"):
        register_strategy("largest")(StrategyBase)
    with pytest.raises(ValueError, match="unknown strategy"):
        make_strategy("teleport")


def test_visible_unknown_stops_at_walls() -> None:
    from sarbot.explore.frontier import visible_unknown_m2

    data = np.full((100, 100), U, dtype=np.int8)
    data[:, :50] = F
    open_side = visible_unknown_m2(data, np.array([[45, 50]]), 40, 0.05)
    data[:, 48] = OCC  # a wall between the cell and the unknown half
    walled = visible_unknown_m2(data, np.array([[45, 50]]), 40, 0.05)
    half_disc = 0.5 * np.pi * (40 * 0.05) ** 2
    assert open_side[0] == pytest.approx(half_disc, rel=0.15)
    assert walled[0] == 0.0
