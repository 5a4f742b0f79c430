from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import ndimage

from sarbot.core.grid import (
    MapFormatError,
    OccupancyGrid,
    distance_to,
    grid_for_extent,
    read_map,
    read_pgm,
    write_map,
)

res = st.sampled_from([0.05, 0.1, 0.025])
origin = st.floats(-20, 20, allow_nan=False)


@given(res, origin, origin, st.integers(0, 199), st.integers(0, 149))
def test_cell_centre_roundtrip(r: float, ox: float, oy: float, i: int, j: int) -> None:
    g = OccupancyGrid(np.zeros((150, 200), np.int8), r, ox, oy)
    x, y = g.cell_to_world(i, j)
    assert float(x) == pytest.approx(ox + (i + 0.5) * r)
    ii, jj = g.world_to_cell(x, y)
    assert (int(ii), int(jj)) == (i, j)
    assert bool(g.in_bounds(ii, jj))


@given(res, origin, origin, st.floats(-30, 30), st.floats(-30, 30))
def test_world_point_lies_in_its_cell(r: float, ox: float, oy: float, x: float, y: float) -> None:
    g = OccupancyGrid(np.zeros((2, 2), np.int8), r, ox, oy)
    i, j = g.world_to_cell(x, y)
    cx, cy = g.cell_to_world(i, j)
    assert abs(float(cx) - x) <= r / 2 + 1e-9
    assert abs(float(cy) - y) <= r / 2 + 1e-9


@given(
    hnp.arrays(
        np.int8,
        st.tuples(st.integers(1, 30), st.integers(1, 30)),
        elements=st.sampled_from([np.int8(-1), np.int8(0), np.int8(100)]),
    )
)
def test_pgm_yaml_roundtrip(tmp_path_factory: pytest.TempPathFactory, data: np.ndarray) -> None:
    d = tmp_path_factory.mktemp("map")
    g = OccupancyGrid(data, 0.05, -1.25, 3.5)
    _, yml = write_map(g, d / "map.pgm")
    back = read_map(yml)
    np.testing.assert_array_equal(back.data, data)
    assert (back.resolution_m, back.origin_x_m, back.origin_y_m) == (0.05, -1.25, 3.5)


def test_pgm_orientation_top_row_is_highest_y(tmp_path: Path) -> None:
    data = np.zeros((3, 2), np.int8)
    data[2, 0] = 100  # j = 2 is the highest row in the world
    write_map(OccupancyGrid(data, 1.0, 0.0, 0.0), tmp_path / "m.pgm")
    img = read_pgm(tmp_path / "m.pgm")
    assert img[0, 0] == 0 and img[2, 0] == 254


def test_bad_map_files(tmp_path: Path) -> None:
    (tmp_path / "x.pgm").write_bytes(b"P2 1 1 255 0")
    with pytest.raises(MapFormatError, match=r"x\.pgm"):
        read_pgm(tmp_path / "x.pgm")
    (tmp_path / "m.yaml").write_text("image: x.pgm\n")
    with pytest.raises(MapFormatError, match="resolution"):
        read_map(tmp_path / "m.yaml")


def test_grid_for_extent_covers_rectangle() -> None:
    g = grid_for_extent(-8.13, -8.0, 8.0, 8.07, 0.05)
    assert g.origin_x_m <= -8.13 and g.origin_x_m + g.width * 0.05 >= 8.0 - 1e-9
    assert g.origin_y_m + g.height * 0.05 >= 8.07 - 1e-9
    assert np.all(g.data == -1)


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(
        np.bool_, st.tuples(st.integers(1, 60), st.integers(1, 60)), elements=st.sampled_from([False] * 30 + [True])
    )
)
def test_distance_to_matches_scipy_edt(mask: np.ndarray) -> None:
    """Oracle: the OpenCV transform is scipy's exact Euclidean distance transform (to float32 precision)."""
    d = distance_to(mask)
    if not mask.any():
        assert np.all(np.isinf(d))
        return
    np.testing.assert_allclose(d, ndimage.distance_transform_edt(~mask), rtol=1e-6, atol=1e-5)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60), st.integers(1, 60), st.floats(0.0, 0.2), st.floats(0.0, 13.0), st.integers(0, 2**31 - 1))
def test_within_is_the_distance_transforms_threshold(h: int, w: int, density: float, r: float, seed: int) -> None:
    from sarbot.core.grid import within

    mask = np.random.default_rng(seed).random((h, w)) < density
    expected = distance_to(mask) <= r if mask.any() else np.zeros((h, w), dtype=bool)
    np.testing.assert_array_equal(within(mask, r), expected)
    np.testing.assert_array_equal(within(mask, float(round(r))), distance_to(mask) <= round(r))
