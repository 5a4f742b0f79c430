import math

import numpy as np
import pytest

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN
from sarbot.core.transforms import Pose2D
from sarbot.slam.grid_map import LogOddsMap
from sarbot.world.geometry import Shape2D

from .conftest import ANGLES, scan_at


def test_values_are_ros_only_and_walls_are_occupied(shapes: list[Shape2D]) -> None:
    m = LogOddsMap(0.05)
    for x in (-2.0, 0.0, 2.0):
        pose = Pose2D(x, 0.5, 0.3)
        m.integrate(pose, ANGLES, scan_at(pose, shapes).ranges_m, 3.5, 3.5)
    g = m.to_grid()
    assert set(np.unique(g.data).tolist()) <= {-1, 0, 100}
    i, j = g.world_to_cell(np.array([0.0, 3.9 + 0.025]), np.array([2.9 + 0.025, 0.0]))  # cells holding wall faces
    assert list(g.data[j, i]) == [OCCUPIED, OCCUPIED]
    i, j = g.world_to_cell(np.array([0.0, -1.0]), np.array([0.5, 1.5]))  # open floor
    assert list(g.data[j, i]) == [FREE, FREE]
    i, j = g.world_to_cell(np.array([0.0]), np.array([3.5]))  # behind the wall: never seen
    assert g.data[j, i][0] == UNKNOWN if g.in_bounds(i, j)[0] else True


def test_no_return_beams_clear_up_to_free_range() -> None:
    m = LogOddsMap(0.05)
    ranges = np.full(360, np.inf)
    m.integrate(Pose2D(0, 0, 0), ANGLES, ranges, 3.5, 2.0)
    g = m.to_grid()
    i, j = g.world_to_cell(np.array([1.9, 2.1, 0.0]), np.array([0.0, 0.0, -1.9]))
    inb = g.in_bounds(i, j)
    vals = [int(g.data[jj, ii]) if ok else -1 for ii, jj, ok in zip(i, j, inb, strict=True)]
    assert vals == [0, -1, 0]
    assert not np.any(g.data == OCCUPIED)


def test_map_grows_in_every_direction(shapes: list[Shape2D]) -> None:
    m = LogOddsMap(0.05, grow_margin_m=0.5)
    m.integrate(Pose2D(0, 0, 0), ANGLES, np.full(360, 1.02), 3.5, 3.5)
    w0 = m.logodds.shape
    m.integrate(Pose2D(30.0, -20.0, 0), ANGLES, np.full(360, 1.02), 3.5, 3.5)
    g = m.to_grid()
    assert m.logodds.shape[0] > w0[0] and m.logodds.shape[1] > w0[1]
    for x, y in ((1.0, 0.0), (31.0, -20.0)):  # both rings of hits survive the growth
        i, j = g.world_to_cell(np.array([x + 0.025]), np.array([y + 0.001]))
        assert g.data[j, i][0] == OCCUPIED


def test_grazing_beams_do_not_erase_a_wall() -> None:
    wall = [Shape2D("wall", "w", "box", 0.0, 1.0, 1.0, hx=5.0, hy=0.05)]
    m = LogOddsMap(0.05)
    for x in np.linspace(-2, 2, 21):
        pose = Pose2D(float(x), 0.0, 0.0)
        m.integrate(pose, ANGLES, scan_at(pose, wall).ranges_m, 3.5, 3.5)
    g = m.to_grid()
    xs = np.linspace(-1.5, 1.5, 31)
    i, j = g.world_to_cell(xs, np.full(xs.shape, 0.95 + 0.001 - 0.05 * 0.0))
    occ = g.data[j, i] == OCCUPIED
    assert occ.mean() > 0.95
    assert math.isclose(float(g.cell_to_world(0, j[0])[1]), 0.975, abs_tol=1e-9)


def _beam_cells_by_loop(
    origin: tuple[float, float],
    angles: np.ndarray,
    ranges: np.ndarray,
    hit: np.ndarray,
    res: float,
    grid_origin: tuple[float, float],
) -> list[list[int]]:
    """The slow reference: each beam's half-cell samples and end cell, one beam at a time."""
    cos, sin = np.cos(angles), np.sin(angles)  # elementwise as the kernel takes them
    fi: list[int] = []
    fj: list[int] = []
    oi: list[int] = []
    oj: list[int] = []
    for k, r in enumerate(ranges):
        for m in range(max(math.floor(r / (res * 0.5)), 0)):
            t = m * (res * 0.5)
            fi.append(math.floor((origin[0] + t * cos[k] - grid_origin[0]) / res))
            fj.append(math.floor((origin[1] + t * sin[k] - grid_origin[1]) / res))
        if hit[k]:
            oi.append(math.floor((origin[0] + r * cos[k] - grid_origin[0]) / res))
            oj.append(math.floor((origin[1] + r * sin[k] - grid_origin[1]) / res))
    return [fi, fj, oi, oj]


def test_beam_cells_are_the_per_beam_samples() -> None:
    from sarbot.slam.grid_map import beam_cells

    rng = np.random.default_rng(3)
    angles = np.sort(rng.uniform(-math.pi, math.pi, 40))
    ranges = rng.uniform(0.0, 3.0, 40)
    ranges[:3] = 0.0
    hit = rng.random(40) < 0.7
    origin, grid_origin = (1.234, -0.567), (-4.0, -3.95)
    got = beam_cells(origin, angles, ranges, hit, 0.05, grid_origin)
    want = _beam_cells_by_loop(origin, angles, ranges, hit, 0.05, grid_origin)
    for g, w in zip(got, want, strict=True):
        assert g.tolist() == w


def test_beam_lengths_follow_each_semantics_on_a_hand_made_sweep() -> None:
    from sarbot.slam.grid_map import beam_lengths

    r = np.array([1.0, np.inf, np.nan, 5.0, -np.inf, 3.5])
    free, hit = beam_lengths(r, max_range_m=3.5, free_range_m=2.0, no_return="clear")
    # a hit; no return clears to free_range; NaN and too-close skipped; a far return is a miss to free_range
    assert free.tolist() == [1.0, 2.0, 0.0, 2.0, 0.0, 3.5] and hit.tolist() == [1, 0, 0, 0, 0, 1]
    free, hit = beam_lengths(r, max_range_m=3.5, free_range_m=2.0, no_return="ignore")
    # Karto: no return and NaN skipped; a reading past the threshold traced to it without an end point; a reading
    # at the threshold is no end point either (isEndPointValid = range < threshold)
    assert free.tolist() == [1.0, 0.0, 0.0, 3.5, 0.0, 3.5] and hit.tolist() == [1, 0, 0, 0, 0, 0]


def test_the_first_map_in_an_open_room_is_a_disc_or_a_set_of_rays() -> None:
    """Nothing in range but one wall ahead: sarbot's semantics clear a disc around the robot, SLAM Toolbox's
    trace only the beams that hit the wall."""
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    ranges = np.where(np.abs(angles) < 0.3, 2.0 / np.cos(angles), np.inf)  # a wall 2 m ahead, nothing elsewhere
    known = {}
    for mode in ("clear", "ignore"):
        m = LogOddsMap(0.05)
        m.integrate(Pose2D(0.0, 0.0, 0.0), angles, ranges, 3.5, 3.5, mode)
        known[mode] = m.to_grid()
    clear, ignore = known["clear"], known["ignore"]
    i, j = clear.world_to_cell(-2.0, 0.0)
    assert clear.data[j, i] == FREE  # 2 m behind the robot: cleared by beams with no return
    i, j = ignore.world_to_cell(-2.0, 0.0)
    assert ignore.data[j, i] == UNKNOWN  # never traced
    assert (clear.data == 0).sum() > 8 * (ignore.data == 0).sum()  # a disc of 3.5 m against a fan of rays
    assert (clear.data == 100).sum() == (ignore.data == 100).sum() > 0  # the wall is the same
    with pytest.raises(ValueError, match="no_return"):
        LogOddsMap(0.05).integrate(Pose2D(0.0, 0.0, 0.0), angles, ranges, 3.5, 3.5, "sometimes")
