import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OccupancyGrid
from sarbot.nav.costmap import INSCRIBED, LETHAL, build_costmap, inflate
from sarbot.nav.planner import PlanningError, plan, planner_names, register_planner, traversal_cost


def test_inflation_matches_nav2_formula() -> None:
    occ = np.zeros((41, 41), dtype=bool)
    occ[20, 20] = True
    c = inflate(occ, 0.05, 0.2, 1.0, 3.0)
    assert c[20, 20] == LETHAL
    assert c[20, 23] == INSCRIBED  # 0.15 m away
    d = 0.5  # 10 cells away
    assert c[20, 30] == math.floor(252 * math.exp(-3.0 * (d - 0.2)))
    assert c[20, 40] == math.floor(252 * math.exp(-3.0 * 0.8))
    assert c[0, 0] == 0  # beyond the inflation radius (1.41 m)


@settings(max_examples=25, deadline=None)
@given(st.integers(5, 35), st.integers(5, 35))
def test_cost_never_increases_away_from_obstacle(j: int, i: int) -> None:
    occ = np.zeros((41, 41), dtype=bool)
    occ[j, i] = True
    c = inflate(occ, 0.05, 0.2, 0.8, 4.0).astype(int)
    row = c[j, i:]
    assert np.all(np.diff(row) <= 0)


def corridor_grid() -> OccupancyGrid:
    """10 m x 4 m free box with a wall across x = 5 m that has a 1 m gap at y in [2.5, 3.5]."""
    data = np.zeros((80, 200), dtype=np.int8)
    data[0, :] = data[-1, :] = 100
    data[:, 0] = data[:, -1] = 100
    data[:, 100] = 100
    data[50:70, 100] = 0
    return OccupancyGrid(data, 0.05, 0.0, 0.0)


@pytest.mark.parametrize("name", ["dijkstra", "astar"])
def test_plans_through_the_gap_in_its_middle(name: str) -> None:
    cm = build_costmap(corridor_grid(), 0.2, 0.8, 4.0)
    path = plan(cm, (1.0, 1.0), (9.0, 1.0), name)
    at_wall = path.points_xy[np.argmin(np.abs(path.points_xy[:, 0] - 5.025))]
    assert 2.9 <= at_wall[1] <= 3.1  # the middle of the 1 m gap, not its edge
    assert path.points_xy[0].tolist() == [1.0, 1.0]
    assert np.hypot(*(path.points_xy[-1] - (9.0, 1.0))) < 0.05
    straight = 2 * math.hypot(4.0, 2.0)
    assert straight < path.length_m < 1.25 * straight


def test_dijkstra_and_astar_agree() -> None:
    cm = build_costmap(corridor_grid(), 0.2, 0.8, 4.0)
    a = plan(cm, (1.0, 3.5), (8.0, 0.6), "dijkstra")
    b = plan(cm, (1.0, 3.5), (8.0, 0.6), "astar")
    assert a.length_m == pytest.approx(b.length_m, rel=0.03)


def test_goal_in_obstacle_snaps_and_unreachable_fails_fast() -> None:
    g = corridor_grid()
    cm = build_costmap(g, 0.2, 0.8, 4.0)
    path = plan(cm, (1.0, 1.0), (5.0, 1.0), goal_tolerance_m=0.5)  # on the wall: snaps beside it
    assert abs(path.goal_xy[0] - 5.0) <= 0.5 and path.goal_xy[0] < 5.0
    closed = g.data.copy()
    closed[50:70, 100] = 100  # shut the gap
    cm2 = build_costmap(OccupancyGrid(closed, 0.05, 0.0, 0.0), 0.2, 0.8, 4.0)
    with pytest.raises(PlanningError, match="not reachable"):
        plan(cm2, (1.0, 1.0), (9.0, 1.0))
    with pytest.raises(PlanningError, match="no free cell"):
        plan(cm, (1.0, 1.0), (5.0, 2.0), goal_tolerance_m=0.1)
    # a goal in a free pocket closed off from the robot snaps to the nearest reachable cell within the tolerance
    pocket = g.data.copy()
    pocket[14:27, 60] = 100  # a wall at x = 3.0 m from y = 0.7 to 1.35 m, with a box beside it...
    pocket[14, 60:71] = 100
    pocket[26, 60:71] = 100
    pocket[14:27, 70] = 100  # ...closing off a pocket x 3.0-3.5 m, y 0.7-1.35 m
    cm3 = build_costmap(OccupancyGrid(pocket, 0.05, 0.0, 0.0), 0.05, 0.3, 4.0)
    goal = (3.25, 1.0)  # inside the pocket: its own cells are free but cut off
    assert np.isfinite(traversal_cost(cm3, 0.0)[20, 65])
    path = plan(cm3, (1.0, 1.0), goal, goal_tolerance_m=0.6)
    assert 0.2 < math.hypot(path.goal_xy[0] - goal[0], path.goal_xy[1] - goal[1]) <= 0.6
    with pytest.raises(PlanningError, match="not reachable"):
        plan(cm3, (1.0, 1.0), goal, goal_tolerance_m=0.15)
    with pytest.raises(PlanningError, match="unknown planner"):
        plan(cm, (1.0, 1.0), (9.0, 1.0), "teleport")


def test_scan_points_become_obstacles_and_unknown_policy() -> None:
    g = corridor_grid()
    cm = build_costmap(g, 0.2, 0.8, 4.0, scan_points_xy=np.array([[2.0, 2.0]]))
    assert cm.cost_at(2.0, 2.0) == LETHAL
    unknown = OccupancyGrid(np.full((20, 20), -1, np.int8), 0.05, 0.0, 0.0)
    assert build_costmap(unknown, 0.2, 0.8, 4.0).costs.max() == 0
    assert build_costmap(unknown, 0.2, 0.8, 4.0, unknown_is_lethal=True).costs.min() == LETHAL


def test_registry_rejects_duplicates() -> None:
    assert {"dijkstra", "astar"} <= set(planner_names())
    with pytest.raises(ValueError, match="already registered"):
        register_planner("dijkstra")(lambda c, s, g: [])


def _path_cost(cost: np.ndarray, cells: list[tuple[int, int]]) -> float:
    """MCP_Geometric's cost of a cell path: each step's length times the mean of its two cells' costs."""
    c = np.asarray(cells)
    steps = np.hypot(*np.diff(c, axis=0).T)
    return float(np.sum(steps * 0.5 * (cost[c[:-1, 0], c[:-1, 1]] + cost[c[1:, 0], c[1:, 1]])))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_windowed_dijkstra_finds_the_whole_maps_least_cost(seed: int) -> None:
    """Oracle: the windowed search's path costs exactly what a search over the whole map finds (walls with gaps
    or costly bands with cheap gaps far off, which a search confined to the first window would miss)."""
    from skimage.graph import MCP_Geometric

    from sarbot.nav.planner import dijkstra

    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(20, 160, 2))
    cost = 1.0 + 0.5 * rng.random((h, w))
    for _ in range(int(rng.integers(1, 6))):
        # a wall (or a costly band, passable at a price) with a cheap gap somewhere along it
        band = np.inf if rng.random() < 0.5 else float(rng.uniform(100.0, 1000.0))
        if rng.random() < 0.5:
            j = int(rng.integers(h))
            cost[j, :] = band
            gap = int(rng.integers(w))
            cost[j, gap : gap + 3] = 1.0
        else:
            i = int(rng.integers(w))
            cost[:, i] = band
            gap = int(rng.integers(h))
            cost[gap : gap + 3, i] = 1.0
    free = np.argwhere(np.isfinite(cost))
    start, goal = (tuple(int(v) for v in free[int(rng.integers(len(free)))]) for _ in range(2))
    acc, _ = MCP_Geometric(cost, fully_connected=True).find_costs([start], [goal])
    cells = dijkstra(cost, start, goal)
    if not np.isfinite(acc[goal]):
        assert cells == []
        return
    assert cells[0] == start and cells[-1] == goal
    assert _path_cost(cost, cells) == pytest.approx(float(acc[goal]), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("gap_at", [5, 60, 140])
def test_windowed_dijkstra_takes_a_far_gap_over_a_costly_crossing(gap_at: int) -> None:
    """Start and goal 6 cells apart across a costly band whose cheap gap may lie far outside the first window: the
    detour through the gap (when it is cheaper) is found, as the whole-map search finds it."""
    from skimage.graph import MCP_Geometric

    from sarbot.nav.planner import dijkstra

    cost = np.ones((160, 160))
    cost[80, :] = 500.0
    cost[80, gap_at : gap_at + 3] = 1.0
    start, goal = (77, 20), (83, 20)
    acc, _ = MCP_Geometric(cost, fully_connected=True).find_costs([start], [goal])
    cells = dijkstra(cost, start, goal)
    assert _path_cost(cost, cells) == pytest.approx(float(acc[goal]), rel=1e-9)
    crossing = [c for c in cells if c[0] == 80]
    assert crossing and (crossing[0][1] >= gap_at) == (float(acc[goal]) < 500.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.4), st.floats(0.0, 1.2), st.floats(0.5, 8.0))
def test_inflation_and_traversal_cost_are_the_per_cell_formulas(seed: int, r_in: float, ring: float, k: float) -> None:
    """Oracle: the vectorised kernels against Nav2's formula evaluated cell by cell."""
    from sarbot.core.grid import distance_to
    from sarbot.nav.costmap import Costmap, inflate_distance

    rng = np.random.default_rng(seed)
    occ = rng.random((23, 31)) < 0.02
    occ[rng.integers(23), rng.integers(31)] = True
    d = distance_to(occ) * 0.05
    got = inflate_distance(d, r_in, r_in + ring, k)
    for (j, i), dist in np.ndenumerate(d):
        if dist <= 0.0:
            want = 254
        elif dist <= r_in:
            want = 253
        elif dist <= r_in + ring:
            want = math.floor(252 * math.exp(-k * (dist - r_in)))
        else:
            want = 0
        assert got[j, i] == want
    cm = Costmap(got, 0.05, 0.0, 0.0, d.astype(np.float32))
    weight, max_cost = float(rng.uniform(0, 5)), int(rng.integers(0, 300))
    mult = traversal_cost(cm, weight, max_cost)
    for (j, i), c in np.ndenumerate(got):
        assert mult[j, i] == (math.inf if c >= max_cost else 1.0 + weight * float(c) / 252)


def test_snap_goal_among_keeps_to_the_given_cells() -> None:
    from sarbot.nav.planner import snap_goal

    cost = np.ones((9, 9))
    among = np.zeros((9, 9), dtype=bool)
    among[4, 8] = among[0, 0] = True
    assert snap_goal(cost, (4, 4), 4) == (4, 4)
    assert snap_goal(cost, (4, 4), 4, among=among) == (4, 8)  # the nearest allowed cell
    assert snap_goal(cost, (4, 4), 3, among=among) is None
