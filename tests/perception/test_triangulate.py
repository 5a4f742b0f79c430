"""Bearing-only triangulation: exact on noise-free rays (property test), None when the rays are parallel."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.perception.triangulate import intersect_rays, ray_distance


@settings(max_examples=60, deadline=None)
@given(
    px=st.floats(-10, 10),
    py=st.floats(-10, 10),
    angles=st.lists(st.floats(0, 2 * math.pi), min_size=2, max_size=6, unique=True),
    ranges=st.lists(st.floats(0.5, 6.0), min_size=6, max_size=6),
)
def test_recovers_the_point_seen_from_spread_viewpoints(
    px: float, py: float, angles: list[float], ranges: list[float]
) -> None:
    a = np.array(angles)
    spread = np.abs(np.sin(a[:, None] - a[None, :])).max()
    origins = np.stack([px + np.array(ranges[: len(a)]) * np.cos(a), py + np.array(ranges[: len(a)]) * np.sin(a)], 1)
    dirs = np.array([px, py]) - origins
    hit = intersect_rays(origins, dirs, min_spread=0.01)
    if spread < 0.3:
        return  # nearly parallel views: may be refused, that is the point of the gate
    assert hit is not None
    assert np.allclose(hit[0], [px, py], atol=1e-6)


def test_parallel_rays_are_not_observable() -> None:
    o = np.array([[0.0, 0.0], [0.0, 1.0]])
    d = np.array([[1.0, 0.0], [1.0, 0.0]])
    assert intersect_rays(o, d) is None
    assert intersect_rays(o[:1], d[:1]) is None


def test_ray_distance() -> None:
    assert ray_distance(np.array([2.0, 1.0]), np.zeros(2), np.array([1.0, 0.0])) == 1.0
    assert ray_distance(np.array([-3.0, 4.0]), np.zeros(2), np.array([1.0, 0.0])) == 5.0  # behind: to the origin
