import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.explore.frontier import clusters, find_frontiers, frontier_cells, safe, to_world
from sarbot.explore.strategies import (
    Context,
    Goal,
    StrategyBase,
    WindowCosts,
    make_strategy,
    register_strategy,
    strategy_names,
)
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


@pytest.mark.parametrize("name", ["gain", "tour"])
def test_goal_is_reachable_even_when_the_centroid_is_not(name: str) -> None:
    grid = room_with_unknown_beyond_a_pillar()
    cs = find_frontiers(grid, d_safe_cells=4)
    assert cs
    ci, cj = cs[0].centroid_ij
    assert grid.data[round(cj), round(ci)] == OCC  # the reference's goal would be inside the pillar
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    ctx = Context(grid, cm, Pose2D(1.5, 1.5, 0.0), 0.0, np.random.default_rng(0), 3.5)
    goal = make_strategy(name).choose(ctx)
    assert goal is not None
    i, j = (int(v) for v in grid.world_to_cell(*goal.xy))
    assert grid.data[j, i] == F
    assert np.isfinite(ctx.path_cost()[j, i])
    assert cm.costs[j, i] < 200


def test_strategies_stop_when_nothing_is_left() -> None:
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    for name in ("largest", "nearest", "random", "gain", "tour"):
        ctx = Context(grid, cm, Pose2D(1.0, 1.0, 0.0), 0.0, np.random.default_rng(0), 3.5)
        assert make_strategy(name).choose(ctx) is None


def test_registry() -> None:
    assert {"largest", "nearest", "random", "gain", "tour"} <= set(strategy_names())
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


def test_behind_walls_is_the_unknown_space_past_a_seen_wall() -> None:
    """The unknown cells nearer to a wall than to free space: the far side of a seen wall, not the unknown part
    of the room ahead past the wall's end; and the gain map with the option counts none of them."""
    from sarbot.explore.gain_map import behind_walls

    data = np.full((100, 100), U, dtype=np.int8)
    data[:, :40] = F
    data[:60, 40:42] = OCC  # a wall seen along the known half's edge for 60 rows, open above
    out = behind_walls(data)
    assert out[:50, 45:].all()  # well behind the wall
    assert not out[data != U].any()  # known cells are never behind
    assert not out[75:, 42:].any()  # past the wall's end, beside free space: still worth a look
    assert not behind_walls(np.where(data == OCC, U, data).astype(np.int8)).any()  # no wall, nothing behind
    # a room seen all round but for the LiDAR's shadow behind an object, which runs on to the unseen wall: a
    # pocket with known cells on both sides, still to be looked into; outside the room is behind the walls
    room = np.full((100, 130), U, dtype=np.int8)
    room[1:99, 1:99] = F
    room[0, :100] = room[99, :100] = room[:, 0] = room[:, 99] = OCC
    room[45:55, 50:56] = OCC
    room[44:56, 56:100] = U
    out = behind_walls(room)
    assert not out[44:56, 56:99].any()
    assert out[10:90, 110:].all()

    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    ctx = Context(grid, cm, Pose2D(1.0, 1.0, 0.0), 0.0, np.random.default_rng(0), 3.5)
    plain, skipping = make_strategy("gain"), make_strategy("gain", {"behind_walls_weight": 0.0})
    g_plain, _, _ = plain.gain_and_frontiers(ctx)  # type: ignore[attr-defined]
    g_skip, _, _ = skipping.gain_and_frontiers(ctx)  # type: ignore[attr-defined]
    wall, open_part = np.array([[38, 20]]), np.array([[38, 90]])
    assert g_skip.at(wall)[0] < 0.3 * g_plain.at(wall)[0]  # beside the wall: its far side no longer counts
    assert g_skip.at(open_part)[0] > 0.5 * g_plain.at(open_part)[0]  # by the open part: most of it still does


def _random_scene(seed: int) -> tuple[OccupancyGrid, Pose2D]:
    """A 12 m x 12 m map: a few known free rooms with walls and boxes in them, unknown elsewhere."""
    rng = np.random.default_rng(seed)
    n = 240
    data = np.full((n, n), U, dtype=np.int8)
    for _ in range(int(rng.integers(2, 6))):
        j0, i0 = rng.integers(10, n - 60, 2)
        hj, hi = rng.integers(30, 110, 2)
        data[j0 : j0 + hj, i0 : i0 + hi] = F
    for _ in range(int(rng.integers(3, 9))):
        j0, i0 = rng.integers(0, n - 10, 2)
        if rng.random() < 0.5:
            data[j0 : j0 + 3, i0 : i0 + int(rng.integers(10, 80))] = OCC
        else:
            data[j0 : j0 + int(rng.integers(5, 15)), i0 : i0 + int(rng.integers(5, 15))] = OCC
    free = np.argwhere(data == F)
    j, i = free[int(rng.integers(len(free)))]
    return OccupancyGrid(data, 0.05, 0.0, 0.0), Pose2D((i + 0.5) * 0.05, (j + 0.5) * 0.05, float(rng.uniform(-3, 3)))


class _CountingContext(Context):
    bounds: list[float]
    strides: list[int]

    def path_cost_within(self, radius_m: float, stride: int | None = None) -> tuple[WindowCosts, float]:
        dist, bound = super().path_cost_within(radius_m, stride)
        self.bounds.append(bound)
        self.strides.append(dist.stride)
        return dist, bound


@pytest.mark.parametrize("with_current", [False, True])
def test_gain_windowed_search_equals_whole_map_search(with_current: bool) -> None:
    """Oracle: searching path costs in small windows first gives exactly the goal of the whole-map search
    (the bound's proof in ``InformationGain.choose``), while most choices end inside a window."""
    windowed, whole = make_strategy("gain"), make_strategy("gain")
    windowed.window_radii_m = (1.0, 2.5)  # type: ignore[attr-defined]
    whole.window_radii_m = (math.inf,)  # type: ignore[attr-defined]  # the whole map at once
    early = compared = 0
    for seed in range(40):
        grid, pose = _random_scene(seed)
        cm = build_costmap(grid, 0.23, 0.8, 4.0)
        rng = np.random.default_rng(seed)
        current = None
        if with_current:
            free = np.argwhere(grid.data == F)
            cj, ci = free[int(rng.integers(len(free)))]
            current = Goal(((ci + 0.5) * 0.05, (cj + 0.5) * 0.05))
        ref = whole.choose(Context(grid, cm, pose, 0.0, rng, 3.5, current=current))
        ctx = _CountingContext(grid, cm, pose, 0.0, rng, 3.5, current=current)
        ctx.bounds, ctx.strides = [], []
        got = windowed.choose(ctx)
        compared += 1
        early += int(bool(ctx.bounds) and np.isfinite(ctx.bounds[-1]))
        if ref is None:
            assert got is None
            continue
        assert got is not None
        assert got.xy == ref.xy and got.reason == ref.reason
        assert got.score == pytest.approx(ref.score, rel=1e-9)
    assert early >= compared // 4  # the windows did most of the work in a good share of the scenes


def test_strategy_options_come_from_the_config() -> None:
    from sarbot.explore.explorer import Explorer
    from sarbot.mission.config import MissionConfig, explorer_params

    cfg = MissionConfig.model_validate(
        {
            "explore": {
                "gain_hysteresis": 2.0,
                "gain_range_fraction": 1.0,
                "gain_min_m2": 1.5,
                "gain_ray_cast": True,
                "gain_behind_walls_weight": 0.5,
            }
        }
    )
    ex = Explorer(explorer_params(cfg, "gain"), np.random.default_rng(0))
    assert ex.strategy.hysteresis == 2.0 and ex.strategy.range_fraction == 1.0  # type: ignore[attr-defined]
    assert ex.strategy.ray_cast_gain is True  # type: ignore[attr-defined]
    assert ex.strategy.min_gain_m2 == 1.5  # type: ignore[attr-defined]
    assert ex.strategy.behind_walls_weight == 0.5  # type: ignore[attr-defined]
    tour = Explorer(explorer_params(cfg, "tour"), np.random.default_rng(0)).strategy
    assert tour.behind_walls_weight == 0.25  # type: ignore[attr-defined]  # the tour has its own key
    cfg = MissionConfig.model_validate({"explore": {"tour_behind_walls_weight": 0.75}})
    tour = Explorer(explorer_params(cfg, "tour"), np.random.default_rng(0)).strategy
    assert tour.behind_walls_weight == 0.75  # type: ignore[attr-defined]
    assert make_strategy("tour").behind_walls_weight == 0.25  # type: ignore[attr-defined]  # class = config default
    assert ex.strategy.turn_cost_m_per_rad == 0.8  # type: ignore[attr-defined]
    nearest = make_strategy("nearest", {"hysteresis": 2.0})  # options of other strategies are ignored
    assert not hasattr(nearest, "hysteresis")


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 90),
    st.integers(1, 90),
    st.integers(1, 20),
    st.sampled_from([1.0, 0.25, 0.0]),
    st.integers(0, 2**31 - 1),
)
def test_disc_gain_is_the_disc_convolution(h: int, w: int, r: int, behind: float, seed: int) -> None:
    """Oracle: the disc count at any cell equals scipy.signal.fftconvolve(weights, disc, "same") there (to the
    FFT's rounding; the prefix sums are exact), at the grid's edges too."""
    from scipy import signal

    from sarbot.explore.gain_map import DiscGain

    rng = np.random.default_rng(seed)
    weights = (rng.random((h, w)) < 0.4).astype(np.float32)
    weights[(weights > 0) & (rng.random((h, w)) < 0.3)] = behind  # some cells weighted, as behind walls
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = (xx**2 + yy**2 <= r * r).astype(np.float32)
    want = signal.fftconvolve(weights.astype(np.float64), disc.astype(np.float64), mode="same") * 0.0025
    jj, ii = np.mgrid[0:h, 0:w]
    cells = np.stack([ii.ravel(), jj.ravel()], axis=1).astype(np.int64)
    got = DiscGain.of(weights, r, 0.0025).at(cells).reshape(h, w)
    np.testing.assert_allclose(got, want, atol=1e-9)
    counts = DiscGain.of(weights, r, 1.0).at(cells)
    assert np.array_equal(np.round(counts * 4), counts * 4)  # exact quarters


def test_a_blacklisted_goal_leaves_the_rest_of_its_frontier() -> None:
    """A long frontier whose best cell is blacklisted still gives a goal: its best cell away from the blacklist."""
    data = np.full((60, 100), F, np.int8)  # 5 m x 3 m known and free, an unknown strip along the east end
    data[:, 80:] = U
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    first = make_strategy("gain").choose(Context(grid, cm, Pose2D(1.0, 1.5, 0.0), 0.0, np.random.default_rng(0), 3.5))
    assert first is not None
    bl = {first.xy: 60.0}
    ctx = Context(grid, cm, Pose2D(1.0, 1.5, 0.0), 0.0, np.random.default_rng(0), 3.5, blacklist=bl)
    second = make_strategy("gain").choose(ctx)
    assert second is not None and math.hypot(second.xy[0] - first.xy[0], second.xy[1] - first.xy[1]) >= 0.6
    assert second.xy[0] > 3.0  # still at the strip


def test_path_cost_leaves_pockets_the_coarse_lattice_would_open() -> None:
    """A free cell walled in by one ring of obstacle cells shares its 0.1 m lattice cell with the ring, and that
    lattice cell touches open ones: the pocket still gets no path length (the planner could not enter it; a goal
    there would be approached, reached, and chosen again forever)."""
    from sarbot.nav.costmap import LETHAL, Costmap

    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 0.05, 0.0, 0.0)
    costs = np.zeros((40, 40), np.uint8)
    costs[10:13, 10:13] = LETHAL
    costs[11, 11] = 0  # the pocket
    cm = Costmap(costs, 0.05, 0.0, 0.0, np.ones((40, 40), np.float32))
    ctx = Context(grid, cm, Pose2D(1.5, 1.5, 0.0), 0.0, np.random.default_rng(0), 3.5)
    dist = ctx.path_cost()
    assert np.isinf(dist[11, 11])
    assert np.isfinite(dist[13, 13]) and np.isfinite(dist[5, 5])
    assert dist[13, 13] == pytest.approx(math.hypot(30 - 13, 30 - 13) * 0.05, abs=0.15)  # lengths to 0.1 m


def _clusters_by_scipy(mask: np.ndarray, min_size: int) -> list[tuple[int, tuple[float, float], list[list[int]]]]:
    """The slow reference: scipy's labels in raster order, each cluster's cells in raster order, stable sort."""
    from scipy import ndimage

    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    out = []
    for lab in range(1, n + 1):
        jj, ii = np.nonzero(labels == lab)
        if len(jj) >= min_size:
            out.append((len(jj), (float(ii.mean()), float(jj.mean())), np.stack([ii, jj], axis=1).tolist()))
    out.sort(key=lambda c: (-c[0], c[1]))
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 50), st.integers(1, 50), st.floats(0.0, 0.6), st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_clusters_are_scipys_in_the_same_order(h: int, w: int, density: float, min_size: int, seed: int) -> None:
    mask = np.random.default_rng(seed).random((h, w)) < density
    got = [(c.size, c.centroid_ij, c.cells_ij.tolist()) for c in clusters(mask, min_size)]
    assert got == _clusters_by_scipy(mask, min_size)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 4.0, 10.0]))
def test_frontier_tracker_equals_the_whole_computation(seed: int, d_safe: float) -> None:
    """Oracle: over a sequence of maps changed in patches (and now and then grown, or changed everywhere), the
    tracker's clusters are find_frontiers' of each map, cell for cell, while most updates stay partial."""
    from sarbot.explore.frontier import FrontierTracker, find_frontiers

    rng = np.random.default_rng(seed)
    data = np.full((120, 150), U, dtype=np.int8)
    data[40:80, 50:100] = F
    tracker = FrontierTracker(d_safe, min_size=3, tile_cells=8)
    origin = (0.0, 0.0)
    for step in range(12):
        if step == 6:  # the map grows: another shape and origin
            data = np.pad(data, ((5, 0), (0, 7)), constant_values=U)
            origin = (0.0, -0.25)
        for _ in range(int(rng.integers(1, 4))):  # a few patches of new free space and walls
            j, i = int(rng.integers(0, data.shape[0] - 12)), int(rng.integers(0, data.shape[1] - 12))
            data[j : j + int(rng.integers(2, 12)), i : i + int(rng.integers(2, 12))] = F
            if rng.random() < 0.5:
                data[j, i : i + int(rng.integers(1, 12))] = OCC
        grid = OccupancyGrid(data.copy(), 0.05, *origin)
        want, got = find_frontiers(grid, d_safe, 3), tracker.find(grid)
        assert len(got) == len(want)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a.cells_ij, b.cells_ij)
            assert a.centroid_ij == b.centroid_ij
    assert tracker.whole_updates <= 4  # the first map, the grown one, and the odd change over half the area


def test_the_far_search_waits_for_its_period_while_a_goal_runs() -> None:
    """With ``far_period_s`` the windows beyond the first are searched once per period while a goal runs; between,
    the running goal is kept unless the first window's best beats its score by the hysteresis."""
    kept = switched = 0
    for seed in range(40):
        grid, pose = _random_scene(seed)
        cm = build_costmap(grid, 0.23, 0.8, 4.0)
        strategy = make_strategy("gain", {"far_period_s": 5.0})
        strategy.window_radii_m = (1.0,)  # type: ignore[attr-defined]
        ctx = _CountingContext(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5)
        ctx.bounds, ctx.strides = [], []
        first = strategy.choose(ctx)
        if first is None or len(ctx.bounds) < 2:
            continue  # no goal, or the first window proved it: nothing is deferred
        for now_s, searched_far in ((1.0, False), (4.0, False), (5.0, True)):
            ctx = _CountingContext(grid, cm, pose, now_s, np.random.default_rng(0), 3.5, current=first)
            ctx.bounds, ctx.strides = [], []
            got = strategy.choose(ctx)
            assert got is not None
            assert (len(ctx.bounds) > 1) is searched_far
            if not searched_far:
                if got.xy == first.xy:
                    kept += 1
                    assert got.score >= first.score
                else:
                    switched += 1
                    assert got.score > 1.5 * first.score  # only a clearly better goal near the robot
    assert kept >= 10


def test_window_costs_at_cells_are_the_lengths_there() -> None:
    grid, pose = _random_scene(3)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    for radius_m, stride in ((2.0, 2), (math.inf, 2), (3.0, 4), (math.inf, 3)):
        ctx = Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5)
        dist, _ = ctx.path_cost_within(radius_m, stride)
        assert dist.stride == stride
        lengths = dist.lengths
        h, w = grid.data.shape
        jj, ii = np.mgrid[0:h, 0:w]
        cells = np.stack([ii.ravel(), jj.ravel()], axis=1)
        want = np.full(h * w, np.inf)
        lj, li = jj.ravel() - dist.j0, ii.ravel() - dist.i0
        inside = (lj >= 0) & (lj < lengths.shape[0]) & (li >= 0) & (li < lengths.shape[1])
        want[inside] = lengths[lj[inside], li[inside]]
        np.testing.assert_array_equal(dist.at(cells), want)
        assert np.isfinite(want).sum() > 100


def test_a_coarser_far_lattice_mostly_keeps_the_choice() -> None:
    """The windows beyond the first on a lattice twice as coarse: the goal is the finer lattice's in most scenes
    (goals are ranked, not driven to: 0.2 m of path barely moves a far one)."""
    same = n = 0
    for seed in range(40):
        grid, pose = _random_scene(seed)
        cm = build_costmap(grid, 0.23, 0.8, 4.0)
        fine, coarse = make_strategy("gain"), make_strategy("gain", {"far_stride": 4})
        for strategy in (fine, coarse):
            strategy.window_radii_m = (1.0,)  # type: ignore[attr-defined]
        a = fine.choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5))
        ctx = _CountingContext(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5)
        ctx.bounds, ctx.strides = [], []
        b = coarse.choose(ctx)
        if len(ctx.strides) < 2:
            continue
        assert ctx.strides[0] == 2 and set(ctx.strides[1:]) == {4}
        n += 1
        # (a pocket joined by a one-cell passage may be open on one lattice and closed on the other)
        same += int(a is not None and b is not None and math.hypot(a.xy[0] - b.xy[0], a.xy[1] - b.xy[1]) < 0.5)
    assert n >= 10 and same >= 0.8 * n
