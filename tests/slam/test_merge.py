"""Merging a team's maps in one frame: properties and an oracle cell by cell."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sarbot.slam.merge import merge_grids

RES = 0.05


def _grid(rng: np.random.Generator, i0: int, j0: int, h: int, w: int) -> OccupancyGrid:
    data = rng.choice(np.array([UNKNOWN, FREE, OCCUPIED], dtype=np.int8), size=(h, w), p=[0.4, 0.45, 0.15])
    return OccupancyGrid(data, RES, i0 * RES, j0 * RES)


def _reference(grids: list[OccupancyGrid]) -> dict[tuple[int, int], int]:
    votes: dict[tuple[int, int], list[int]] = {}
    for g in grids:
        i0, j0 = round(g.origin_x_m / RES), round(g.origin_y_m / RES)
        for j in range(g.height):
            for i in range(g.width):
                v = int(g.data[j, i])
                o, f = votes.setdefault((i0 + i, j0 + j), [0, 0])
                votes[(i0 + i, j0 + j)] = [o + (v == OCCUPIED), f + (v == FREE)]
    out = {}
    for cell, (o, f) in votes.items():
        out[cell] = int(FREE) if f > o else int(OCCUPIED) if o > 0 else int(UNKNOWN)
    return out


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 4))
def test_merge_equals_cell_by_cell_votes(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    grids = [
        _grid(rng, int(rng.integers(-6, 6)), int(rng.integers(-6, 6)), int(rng.integers(1, 9)), int(rng.integers(1, 9)))
        for _ in range(n)
    ]
    merged = merge_grids(grids)
    ref = _reference(grids)
    mi0, mj0 = round(merged.origin_x_m / RES), round(merged.origin_y_m / RES)
    for j in range(merged.height):
        for i in range(merged.width):
            assert int(merged.data[j, i]) == ref.get((mi0 + i, mj0 + j), int(UNKNOWN))
    assert merge_grids(grids[::-1]).data.tolist() == merged.data.tolist()  # the order of the robots is moot


def test_one_map_is_itself_and_a_map_with_itself_is_unchanged() -> None:
    g = _grid(np.random.default_rng(1), 3, -2, 7, 9)
    assert merge_grids([g]) is g
    twice = merge_grids([g, g])
    assert twice.data.tolist() == g.data.tolist() and twice.origin_x_m == pytest.approx(g.origin_x_m)


def test_a_wall_one_robot_saw_survives_another_robots_free_space() -> None:
    a = OccupancyGrid(np.array([[OCCUPIED, FREE]], dtype=np.int8), RES, 0.0, 0.0)
    b = OccupancyGrid(np.array([[FREE, UNKNOWN]], dtype=np.int8), RES, 0.0, 0.0)
    assert merge_grids([a, b]).data.tolist() == [[OCCUPIED, FREE]]


def test_mismatched_maps_are_refused() -> None:
    a = OccupancyGrid(np.zeros((2, 2), dtype=np.int8), RES, 0.0, 0.0)
    with pytest.raises(ValueError, match="resolutions differ"):
        merge_grids([a, OccupancyGrid(np.zeros((2, 2), dtype=np.int8), 0.1, 0.0, 0.0)])
    with pytest.raises(ValueError, match="off the cell lattice"):
        merge_grids([a, OccupancyGrid(np.zeros((2, 2), dtype=np.int8), RES, 0.012, 0.0)])
    with pytest.raises(ValueError, match="no grids"):
        merge_grids([])
