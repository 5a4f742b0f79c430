import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OCCUPIED
from sarbot.world.geometry import Shape2D, cast_rays, rasterize
from sarbot.world.scenario import load_scenario


def box(cx: float, cy: float, hx: float, hy: float, yaw: float = 0.0) -> Shape2D:
    return Shape2D("obstacle", "t", "box", cx, cy, 1.0, hx=hx, hy=hy, yaw=yaw)


def test_ray_hits_box_faces() -> None:
    s = [box(3.0, 0.0, 0.5, 0.5)]
    r = cast_rays((0.0, 0.0), [0.0, math.pi, math.pi / 2], s, 10.0)
    assert r[0] == pytest.approx(2.5) and math.isinf(r[1]) and math.isinf(r[2])


def test_ray_hits_rotated_box_corner() -> None:
    s = [box(2.0, 0.0, 0.5, 0.5, yaw=math.pi / 4)]
    assert cast_rays((0.0, 0.0), [0.0], s, 10.0)[0] == pytest.approx(2.0 - 0.5 * math.sqrt(2))


def test_ray_circle_and_range_limit() -> None:
    c = Shape2D("victim", "t", "circle", 0.0, 3.0, 1.2, radius=0.3)
    r = cast_rays((0.0, 0.0), [math.pi / 2], [c], 10.0)
    assert r[0] == pytest.approx(2.7)
    assert math.isinf(cast_rays((0.0, 0.0), [math.pi / 2], [c], 2.0)[0])


def _brute(origin: tuple[float, float], angle: float, s: Shape2D, max_r: float) -> float:
    # march along the ray in 1 mm steps: the slow reference
    t = np.arange(0.0, max_r, 0.001)
    x, y = origin[0] + t * math.cos(angle), origin[1] + t * math.sin(angle)
    inside = s.distances(x, y) <= 0.0
    return float(t[np.argmax(inside)]) if inside.any() else math.inf


@settings(max_examples=60, deadline=None)
@example(cx=0.0, cy=1.0, hx=1.0, hy=1.0, yaw=0.0, angle=0.0)  # a ray along a face: touching is a hit
@given(
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.floats(0.1, 1.0),
    st.floats(0.1, 1.0),
    st.floats(-3, 3),
    st.floats(-math.pi, math.pi),
)
def test_ray_box_matches_marching_oracle(cx: float, cy: float, hx: float, hy: float, yaw: float, angle: float) -> None:
    s = box(cx + 3.0, cy, hx, hy, yaw)
    exact = cast_rays((0.0, 0.0), [angle], [s], 8.0)[0]
    ref = _brute((0.0, 0.0), angle, s, 8.0)
    if math.isinf(ref):
        # a graze shorter than one step can be missed by the oracle only
        assert math.isinf(exact) or exact > 0
    else:
        assert exact == pytest.approx(ref, abs=0.0015)


def test_raster_of_warehouse() -> None:
    g = rasterize(load_scenario("warehouse"), 0.05)
    i, j = g.world_to_cell(np.array([-4.0, 4.0, 5.0, 0.0, 7.85, 8.0]), np.array([-4.0, -4.0, 3.0, 0.0, 0.0, 0.0]))
    assert list(g.data[j, i]) == [OCCUPIED, OCCUPIED, OCCUPIED, 0, 0, OCCUPIED]
    free = np.count_nonzero(g.data == 0) * 0.05**2
    # interior 15.8^2 minus two 4 m^2 boxes, the fire and two victims
    expected = 15.8**2 - 8.0 - 0.64 - 2 * math.pi * 0.09
    assert free == pytest.approx(expected, rel=0.01)
