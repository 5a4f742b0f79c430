"""The open-tour kernels against brute force, and the tour strategy on hand-made maps."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.explore.strategies import Context, Goal, make_strategy
from sarbot.explore.tour import held_karp, open_tour, split_tours, tour_cost, two_opt
from sarbot.nav.costmap import build_costmap

F, U, OCC = 0, -1, 100


def random_costs(seed: int, n: int, symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 10, (n, 2))
    cost = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    if not symmetric:
        cost = cost + rng.uniform(0, 3, (n, n))
    start = np.hypot(p[:, 0] - 5, p[:, 1] - 5) + rng.uniform(0, 2, n)
    return start, cost


def brute_force(start: np.ndarray, cost: np.ndarray) -> float:
    return min(tour_cost(list(o), start, cost) for o in itertools.permutations(range(len(start))))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 6), st.booleans())
def test_held_karp_is_the_least_cost_open_tour(seed: int, n: int, symmetric: bool) -> None:
    start, cost = random_costs(seed, n, symmetric)
    order = held_karp(start, cost)
    assert sorted(order) == list(range(n))
    assert np.isclose(tour_cost(order, start, cost), brute_force(start, cost))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 14), st.booleans())
def test_two_opt_leaves_no_improving_reversal(seed: int, n: int, symmetric: bool) -> None:
    start, cost = random_costs(seed, n, symmetric)
    order = two_opt(start, cost)
    assert sorted(order) == list(range(n))
    best = tour_cost(order, start, cost)
    for i in range(n - 1):
        for j in range(i + 1, n):
            moved = order[:i] + order[i : j + 1][::-1] + order[j + 1 :]
            assert tour_cost(moved, start, cost) >= best - 1e-9
    if n <= 7:
        assert best >= brute_force(start, cost) - 1e-9


def test_open_tour_is_exact_for_few_points_and_handles_none() -> None:
    start, cost = random_costs(3, 8, symmetric=True)
    assert np.isclose(tour_cost(open_tour(start, cost), start, cost), brute_force(start, cost))
    assert open_tour(np.zeros(0), np.zeros((0, 0))) == []
    # points on a line, the robot at one end: visited in order, not by distance alone
    x = np.array([3.0, 1.0, 2.0, 4.0] + [float(k) for k in range(5, 16)])
    order = open_tour(x, np.abs(x[:, None] - x[None, :]))
    assert [x[k] for k in order] == sorted(x)


def corridor_with_a_pocket_behind() -> OccupancyGrid:
    """A 1 m wide corridor, 10 m long, with a small unknown pocket 2 m behind the robot (about 2 m2) and a
    long unknown stretch 8 m ahead of it (gain about 5.7 m2 in range)."""
    data = np.full((41, 300), OCC, dtype=np.int8)
    data[10:31, 20:221] = F
    data[:, :20] = U
    data[:, 221:] = U
    return OccupancyGrid(data, 0.05, 0.0, 0.0)


def test_tour_finishes_the_pocket_behind_before_the_big_area_ahead() -> None:
    grid = corridor_with_a_pocket_behind()
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    pose = Pose2D(3.0, 1.0, 0.0)  # facing the big area, 2 m from the pocket
    greedy = make_strategy("gain").choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5))
    tour = make_strategy("tour").choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5))
    assert greedy is not None and tour is not None
    assert greedy.xy[0] > 10.0  # gain per metre: ahead, and back for the pocket later (8 + 10 m)
    assert tour.xy[0] < 1.5  # the tour: the pocket first (2 m + the turn, then 10 m)


def test_tour_keeps_a_running_goal_that_is_nearly_as_good() -> None:
    grid = corridor_with_a_pocket_behind()
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    pose = Pose2D(6.0, 1.0, np.pi)  # facing the pocket, 5 m away; the far end 5 m behind
    fresh = make_strategy("tour").choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5))
    assert fresh is not None and fresh.xy[0] < 1.5
    far = Goal((11.0, 1.0))  # running: the far end, its tour 5 m + a half turn longer
    near_strategy = make_strategy("tour", {"hysteresis_m": 1000.0})
    kept = near_strategy.choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5, current=far))
    assert kept is not None and kept.reason == "keep current goal" and kept.xy == far.xy
    switched = make_strategy("tour").choose(Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5, current=far))
    assert switched is not None and switched.xy == fresh.xy


def test_the_goal_carries_the_tours_next_stretch_as_its_route() -> None:
    """The route: the viewpoints after the first, in the tour's order, while the tour from the first is at most
    ``route_ranges`` sensor ranges long (a team's robots of higher index leave them)."""
    grid = corridor_with_a_pocket_behind()
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    pose = Pose2D(3.0, 1.0, 0.0)
    ctx = lambda: Context(grid, cm, pose, 0.0, np.random.default_rng(0), 3.5)  # noqa: E731
    assert make_strategy("tour").choose(ctx()).route == ()  # type: ignore[union-attr]  # off by default
    short = make_strategy("tour", {"route_ranges": 2.0}).choose(ctx())  # the far end 10 m on: beyond 7 m
    long = make_strategy("tour", {"route_ranges": 4.0}).choose(ctx())  # 14 m: the far end is on the route
    assert short is not None and long is not None
    assert short.xy == long.xy and short.xy[0] < 1.5
    assert short.route == ()
    assert len(long.route) >= 1 and all(x > 8.0 for x, _ in long.route)
    views = make_strategy("tour").viewpoints(ctx())  # type: ignore[attr-defined]
    assert set(long.route) <= {v[0] for v in views} and long.xy not in long.route


def test_two_robots_side_by_side_split_two_clusters_between_them() -> None:
    """Two robots at one place, points left and right of them: each robot takes one side (a split by nearness
    alone would give every point to one of them)."""
    rng = np.random.default_rng(3)
    left = rng.normal([-5.0, 0.0], 0.3, (6, 2))
    right = rng.normal([5.0, 0.0], 0.3, (6, 2))
    owner = split_tours(np.vstack([left, right]), np.array([[0.0, 0.0], [0.0, 0.3]]))
    assert len(set(owner[:6].tolist())) == 1 and len(set(owner[6:].tolist())) == 1
    assert owner[0] != owner[6]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 12), st.integers(1, 4))
def test_split_tours_gives_every_point_one_robot_and_no_robot_a_needless_detour(seed: int, m: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    points, robots = rng.uniform(0, 20, (m, 2)), rng.uniform(0, 20, (n, 2))
    owner = split_tours(points, robots)
    assert owner.shape == (m,) and ((owner >= 0) & (owner < n)).all()
    if n == 1:
        assert (owner == 0).all()
    # one robot standing on a cluster of points, another far away: the cluster's robot takes it all
    near = np.array([[1.0, 1.0]]) + rng.normal(0, 0.05, (5, 2))
    owner = split_tours(near, np.array([[1.0, 1.0], [50.0, 50.0]]))
    assert (owner == 0).all()


def test_split_tours_handles_no_points_and_no_robots() -> None:
    assert split_tours(np.zeros((0, 2)), np.zeros((2, 2))).shape == (0,)
    assert (split_tours(np.ones((3, 2)), np.zeros((0, 2))) == -1).all()
