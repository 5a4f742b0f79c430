"""The costmap updated where its obstacles changed equals the one built whole, cell for cell (oracle test)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OCCUPIED, UNKNOWN, OccupancyGrid, changed_boxes
from sarbot.nav.costmap import CLEARANCE_RANGE_M, CostmapUpdater, build_costmap

ARGS = (0.23, 0.8, 4.0)


def _same(a, b) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(a.costs, b.costs)
    np.testing.assert_array_equal(a.clearance_m, b.clearance_m)
    assert (a.origin_x_m, a.origin_y_m, a.resolution_m) == (b.origin_x_m, b.origin_y_m, b.resolution_m)


def _world(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    data = np.full((h, w), UNKNOWN, dtype=np.int8)
    data[5:-5, 5:-5] = 0
    for _ in range(rng.integers(3, 12)):  # walls
        j, i = rng.integers(0, h), rng.integers(0, w)
        if rng.random() < 0.5:
            data[j, i : i + rng.integers(5, 60)] = OCCUPIED
        else:
            data[j : j + rng.integers(5, 60), i] = OCCUPIED
    return data


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(40, 240), st.integers(40, 240))
def test_an_update_equals_the_whole_build(seed: int, h: int, w: int) -> None:
    rng = np.random.default_rng(seed)
    data = _world(rng, h, w)
    up = CostmapUpdater(*ARGS)
    grid = OccupancyGrid(data, 0.05, -1.0, 2.0)
    _same(up.build(grid), build_costmap(grid, *ARGS))
    for _ in range(4):  # a robot's view: a patch of the map changes, scan points come and go
        data = data.copy()
        j, i = rng.integers(0, h), rng.integers(0, w)
        patch = data[j : j + rng.integers(1, 30), i : i + rng.integers(1, 30)]
        patch[...] = rng.choice(np.array([OCCUPIED, 0, UNKNOWN], dtype=np.int8), size=patch.shape, p=[0.1, 0.6, 0.3])
        grid = OccupancyGrid(data, 0.05, -1.0, 2.0)
        scan = rng.uniform([-1.0, 2.0], [-1.0 + 0.05 * w, 2.0 + 0.05 * h], size=(rng.integers(0, 40), 2))
        lethal = bool(rng.random() < 0.2)
        _same(up.build(grid, scan, lethal), build_costmap(grid, *ARGS, scan, lethal))


def test_a_change_far_from_most_of_the_map_recomputes_only_around_it() -> None:
    data = np.zeros((600, 600), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    up = CostmapUpdater(*ARGS)
    first = up.build(OccupancyGrid(data, 0.05, 0.0, 0.0))
    changed = data.copy()
    changed[300, 300:310] = OCCUPIED  # a new wall piece in the middle
    second = up.build(OccupancyGrid(changed, 0.05, 0.0, 0.0))
    _same(second, build_costmap(OccupancyGrid(changed, 0.05, 0.0, 0.0), *ARGS))
    assert up.full_builds == 1 and 0 < up.updated_cells < 0.1 * data.size
    assert first.costs[300, 305] == 0 and second.costs[300, 305] == 254  # the first costmap is left as it was
    # the same obstacles again: the same costmap, no work
    assert up.build(OccupancyGrid(changed.copy(), 0.05, 0.0, 0.0)) is second


def test_a_grown_map_is_built_whole() -> None:
    up = CostmapUpdater(*ARGS)
    up.build(OccupancyGrid(np.zeros((50, 50), dtype=np.int8), 0.05, 0.0, 0.0))
    grown = OccupancyGrid(np.zeros((50, 80), dtype=np.int8), 0.05, -1.5, 0.0)
    _same(up.build(grown), build_costmap(grown, *ARGS))
    assert up.full_builds == 2


def test_clearance_is_kept_up_to_its_range() -> None:
    data = np.zeros((10, 200), dtype=np.int8)
    data[:, 0] = OCCUPIED
    cm = build_costmap(OccupancyGrid(data, 0.05, 0.0, 0.0), *ARGS)
    row = cm.clearance_m[5]
    assert row[20] == np.float32(1.0) and np.isinf(row[-1])
    assert np.all(row[np.isfinite(row)] <= CLEARANCE_RANGE_M)


def test_changed_boxes_cover_every_change_with_its_margin() -> None:
    changed = np.zeros((100, 100), dtype=bool)
    changed[10, 10] = changed[90, 95] = True
    boxes = changed_boxes(changed, 8, 5)
    assert len(boxes) == 2
    for j, i in ((10, 10), (90, 95)):
        assert any(j0 <= j - 5 and j + 5 < j1 and i0 <= i - 5 and min(i + 5, 99) < i1 for j0, j1, i0, i1 in boxes)
