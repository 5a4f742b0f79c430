"""Local map rebuilds (slam/map_patch.py): pasting the re-integrated tiles gives the whole rebuild, cell for cell."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.transforms import Pose2D
from sarbot.slam.grid_map import LogOddsMap
from sarbot.slam.map_patch import DirtyTiles, moved, plan_local_rebuild, reach_boxes

from .test_node import _same_map

RES, MAX_RANGE, FREE_RANGE = 0.05, 3.5, 3.5
REACH = max(MAX_RANGE, FREE_RANGE) + RES


def _build(poses: np.ndarray, scans: list[np.ndarray], angles: np.ndarray, indices=None) -> LogOddsMap:  # type: ignore[no-untyped-def]
    m = LogOddsMap(RES)
    for k in range(len(poses)) if indices is None else indices:
        m.integrate(Pose2D(*poses[k]), angles, scans[k], MAX_RANGE, FREE_RANGE)
    return m


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 40), st.floats(0.0, 1.0))
def test_pasting_the_dirty_tiles_is_the_whole_rebuild(seed: int, n: int, share: float) -> None:
    rng = np.random.default_rng(seed)
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    # a robot's path over 30 m: the scans of far-apart keyframes share no cells
    poses = np.cumsum(rng.normal([0.7, 0.0, 0.0], [0.2, 0.3, 0.3], size=(n, 3)), axis=0)
    scans = [np.where(rng.random(90) < 0.1, np.inf, rng.uniform(0.2, 4.0, 90)) for _ in range(n)]
    in_map = _build(poses, scans, angles)
    optimised = poses.copy()
    move = rng.random(n) < share
    optimised[move] += rng.normal(0.0, [0.05, 0.05, 0.02], size=(int(move.sum()), 3))
    optimised[~move] += rng.normal(0.0, 1e-5, size=(int((~move).sum()), 3))  # the optimiser's tiny adjustments
    plan = plan_local_rebuild(poses, optimised, REACH, RES, 0.25 * RES, whole_fraction=1.0)
    assert plan is not None
    if plan.tiles is None:
        assert not moved(poses, optimised, REACH, 0.25 * RES).any()
        return
    patch = _build(plan.poses, scans, angles, plan.indices.tolist())
    plan.tiles.paste(patch, in_map)
    _same_map(in_map, _build(plan.poses, scans, angles))
    assert plan.moved == int(moved(poses, optimised, REACH, 0.25 * RES).sum()) >= 1


def test_a_move_at_one_end_of_a_long_path_rebuilds_that_end_only() -> None:
    poses = np.array([[0.5 * k, 0.0, 0.0] for k in range(100)])  # 50 m
    optimised = poses.copy()
    optimised[95:, 1] += 0.1
    plan = plan_local_rebuild(poses, optimised, REACH, RES, 0.25 * RES)
    assert plan is not None and plan.tiles is not None and plan.moved == 5
    assert 5 < len(plan.indices) < 25 and plan.indices.min() > 70
    np.testing.assert_array_equal(plan.poses[95:], optimised[95:])
    np.testing.assert_array_equal(plan.poses[:95], poses[:95])
    # most of the path moved: a whole rebuild costs no more
    optimised[10:, 1] += 0.1
    assert plan_local_rebuild(poses, optimised, REACH, RES, 0.25 * RES) is None


def test_moved_bounds_the_shift_of_the_far_beam_ends() -> None:
    before = np.zeros((3, 3))
    after = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.005], [0.0, 0.0, 2 * np.pi]])
    np.testing.assert_array_equal(moved(before, after, 3.5, 0.0125), [False, True, False])


def test_a_box_meets_the_tiles_it_overlaps_only() -> None:
    tiles = DirtyTiles(reach_boxes(np.array([[0.0, 0.0, 0.0]]), 1.0, RES), 32)
    far = reach_boxes(np.array([[10.0, 10.0, 0.0], [1.5, 0.0, 0.0], [-20.0, 0.0, 0.0]]), 1.0, RES)
    np.testing.assert_array_equal(tiles.meets(far), [False, True, False])
