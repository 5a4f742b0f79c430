"""Aligning maps of unknown relative pose: the grid warp (oracle), the global match, the votes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.slam.align import FrameVotes, global_match, occupied_points, warp_grid

RES = 0.05


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_warp_grid_equals_a_cell_by_cell_lookup(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(3, 20)), int(rng.integers(3, 20))
    data = rng.choice(np.array([UNKNOWN, FREE, OCCUPIED], dtype=np.int8), size=(h, w))
    g = OccupancyGrid(data, RES, int(rng.integers(-20, 20)) * RES, int(rng.integers(-20, 20)) * RES)
    t = Pose2D(float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-math.pi, math.pi)))
    out = warp_grid(g, t)
    inv = t.inverse()
    mismatches = 0
    for j in range(out.height):
        for i in range(out.width):
            centre = np.array([[out.origin_x_m + (i + 0.5) * RES, out.origin_y_m + (j + 0.5) * RES]])
            bx, by = inv.transform_points(centre)[0]
            si, sj = math.floor((bx - g.origin_x_m) / RES), math.floor((by - g.origin_y_m) / RES)
            want = int(g.data[sj, si]) if 0 <= si < w and 0 <= sj < h else int(UNKNOWN)
            mismatches += int(out.data[j, i]) != want
    # nearest-neighbour resampling may round a centre that falls on a cell boundary either way
    assert mismatches <= 0.01 * out.data.size + 2


def test_warp_by_identity_and_by_whole_cells() -> None:
    data = np.array([[FREE, OCCUPIED, UNKNOWN], [OCCUPIED, FREE, FREE]], dtype=np.int8)
    g = OccupancyGrid(data, RES, 0.5, -0.25)
    same = warp_grid(g, Pose2D.identity())
    assert same.data.tolist() == data.tolist() and same.origin_x_m == pytest.approx(0.5)
    shifted = warp_grid(g, Pose2D(3 * RES, -2 * RES, 0.0))
    assert shifted.data.tolist() == data.tolist()
    assert shifted.origin_x_m == pytest.approx(0.5 + 3 * RES) and shifted.origin_y_m == pytest.approx(-0.25 - 2 * RES)


def _room() -> np.ndarray:
    """The walls of an L-shaped room with a pillar: no symmetry."""
    pts = []
    for a, b in (((0, 0), (6, 0)), ((6, 0), (6, 3)), ((6, 3), (2.5, 3)), ((2.5, 3), (2.5, 5)), ((2.5, 5), (0, 5)),
                 ((0, 5), (0, 0)), ((4, 1), (4.4, 1)), ((4.4, 1), (4.4, 1.4))):  # fmt: skip
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / 0.05))
        pts.append(np.linspace(a, b, n))
    return np.concatenate(pts)


def test_global_match_finds_an_unknown_pose() -> None:
    world = _room()
    truth = Pose2D(3.5, 1.5, 2.0)  # where the other robot stands (its scan: the room seen from there)
    local = truth.inverse().transform_points(world)[::3]
    result = global_match(world, local)
    assert result.pose.distance_to(truth) < 0.05
    assert abs(math.remainder(result.pose.theta - truth.theta, 2 * math.pi)) < math.radians(1.0)
    assert result.score > 0.8
    assert global_match(world, np.zeros((0, 2))).score == 0.0


def test_votes_accept_a_consistent_majority_only() -> None:
    right, wrong = Pose2D(1.0, 2.0, 0.5), Pose2D(-1.0, -2.0, 0.5 + math.pi)  # a symmetric building's rival
    v = FrameVotes()
    for k in range(2):
        assert v.add(wrong, (0.5 + 2.0 * k, 0.0), 0.9) is None
    for k in range(3):
        assert v.add(Pose2D(1.0 + 0.01 * k, 2.0, 0.5), (2.0 * k, 1.0), 0.9) is None  # 3 against 2: not twice
    accepted = v.add(right, (7.0, 1.0), 0.9)  # 4 against 2
    assert accepted is not None and accepted.distance_to(right) < 0.02
    w = FrameVotes()
    for k in range(4):  # four votes from one spot: no spread, never accepted
        w.add(right, (0.0, 0.1 * k), 0.9)
    assert w.accepted is None


def test_occupied_points_are_cell_centres() -> None:
    g = OccupancyGrid(np.array([[OCCUPIED, FREE], [UNKNOWN, OCCUPIED]], dtype=np.int8), RES, 1.0, 2.0)
    np.testing.assert_allclose(occupied_points(g), [[1.025, 2.025], [1.075, 2.075]])


def test_map_conflict_refutes_a_wrong_alignment() -> None:
    from sarbot.slam.align import map_conflict

    size = 120
    data = np.full((size, size), FREE, dtype=np.int8)
    data[[0, -1], :] = OCCUPIED
    data[:, [0, -1]] = OCCUPIED
    data[20:40, 20:40] = OCCUPIED  # a box in one corner: the square room is not symmetric with it
    g = OccupancyGrid(data, RES, 0.0, 0.0)
    centre = size * RES / 2
    turned = Pose2D(centre, centre, math.pi / 2).compose(Pose2D(-centre, -centre, 0.0))  # 90 deg about the centre
    right, n_right = map_conflict(g, warp_grid(g, Pose2D.identity()))
    wrong, n_wrong = map_conflict(g, warp_grid(g, turned))
    assert right == 0.0 and n_right > 400
    assert wrong > 0.1 and n_wrong > 400  # the walls fit, the box lands in free space
    apart = OccupancyGrid(data, RES, 100.0, 0.0)
    assert map_conflict(g, apart) == (0.0, 0)  # no overlap: nothing to check
