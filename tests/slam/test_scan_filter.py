"""The speckle filter: isolated returns go, surfaces stay; the vectorized kernel against a plain loop."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.messages import LaserScan
from sarbot.slam.scan_filter import SpeckleParams, speckle_filter, speckle_keep


def reference_keep(r: np.ndarray, p: SpeckleParams) -> np.ndarray:
    n = len(r)
    out = np.zeros(n, dtype=bool)
    for i in range(n):
        if not math.isfinite(r[i]):
            continue
        allow = p.max_range_difference_m + p.range_difference_frac * r[i]
        near = 0
        for k in range(1, p.window + 1):
            for j in ((i + k) % n, (i - k) % n):
                if math.isfinite(r[j]) and abs(r[j] - r[i]) <= allow:
                    near += 1
        out[i] = near >= p.min_neighbours
    return out


def scan(ranges: np.ndarray) -> LaserScan:
    return LaserScan(1.0, 0.0, 2 * math.pi / len(ranges), 0.12, 3.5, ranges)


def test_speckles_go_surfaces_stay() -> None:
    r = np.full(360, np.inf)
    r[10:60] = np.linspace(2.0, 2.6, 50)  # a wall seen obliquely
    r[100:102] = 1.5  # a post two beams wide
    r[200] = 0.8  # a speck of dust in the open
    r[30] = 0.9  # a speck in front of the wall
    r[359], r[0], r[1] = 3.0, 3.02, 3.01  # a surface across the sweep's seam
    r[300], r[301] = np.nan, -np.inf  # invalid and too near: left as they are
    out = speckle_filter(scan(r), SpeckleParams()).ranges_m
    assert np.isnan(out[200]) and np.isnan(out[30])
    keep = np.r_[10:30, 31:60, 100, 101, 359, 0, 1]
    assert np.array_equal(out[keep], r[keep])
    assert np.isnan(out[300]) and out[301] == -np.inf and np.isposinf(out[150])


def test_a_clean_sweep_is_returned_as_it_is() -> None:
    s = scan(np.full(360, 2.0))
    assert speckle_filter(s, SpeckleParams()) is s


@given(
    st.lists(st.one_of(st.floats(0.12, 3.5), st.just(math.inf), st.just(math.nan)), min_size=5, max_size=60),
    st.integers(1, 3),
    st.integers(1, 4),
)
@settings(max_examples=200, deadline=None)
def test_kernel_matches_a_plain_loop(ranges: list[float], window: int, min_neighbours: int) -> None:
    r = np.array(ranges)
    p = SpeckleParams(window=window, min_neighbours=min_neighbours)
    assert np.array_equal(speckle_keep(r, p), reference_keep(r, p))
