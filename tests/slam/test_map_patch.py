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


def _exported(m: LogOddsMap) -> np.ndarray:
    """The map's ROS values computed from every cell (what an export without its last one gives)."""
    fresh = LogOddsMap(m.resolution_m, m.params)
    fresh.logodds, fresh.observed = m.logodds, m.observed
    fresh.origin_i, fresh.origin_j = m.origin_i, m.origin_j
    return fresh.to_grid().data


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 25))
def test_an_export_after_each_change_is_the_whole_maps(seed: int, n: int) -> None:
    """to_grid recomputes only the cells changed since the last export (scans, growth, pasted tiles); each export
    is what the thresholds over every cell give, and a grid handed out earlier keeps its values."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    poses = np.cumsum(rng.normal([0.7, 0.0, 0.0], [0.4, 0.6, 0.3], size=(n, 3)), axis=0)
    scans = [np.where(rng.random(90) < 0.1, np.inf, rng.uniform(0.2, 4.0, 90)) for _ in range(n)]
    m = LogOddsMap(RES, grow_margin_m=float(rng.choice([0.5, 4.0])))
    handed: list[tuple[np.ndarray, np.ndarray]] = []
    for k in range(n):
        m.integrate(Pose2D(*poses[k]), angles, scans[k], MAX_RANGE, FREE_RANGE)
        if rng.random() < 0.7:  # exports skip some scans: changes accumulate
            g = m.to_grid()
            np.testing.assert_array_equal(g.data, _exported(m))
            handed.append((g.data, g.data.copy()))
    optimised = poses + rng.normal(0.0, [0.05, 0.05, 0.02], size=poses.shape)
    plan = plan_local_rebuild(poses, optimised, REACH, RES, 0.25 * RES, whole_fraction=1.0)
    if plan is not None and plan.tiles is not None:
        plan.tiles.paste(_build(plan.poses, scans, angles, plan.indices.tolist()), m)
    np.testing.assert_array_equal(m.to_grid().data, _exported(m))
    np.testing.assert_array_equal(m.to_grid().data, _exported(m))  # twice: nothing changed in between
    for data, copy in handed:
        np.testing.assert_array_equal(data, copy)
