"""The camera gate (``sarbot.mission.camera_gate``): frames only where the camera looks at something new, at a
hazard that still needs views, or when the caller forces one."""

import math

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.mission.camera_gate import CameraGate
from sarbot.perception.fusion import Track

HFOV = math.radians(69.0)


def walled_room() -> OccupancyGrid:
    data = np.zeros((120, 120), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return OccupancyGrid(data, 0.05, 0.0, 0.0)


def fire_track(views: int, whole: bool, at: tuple[float, float] = (4.0, 3.0)) -> Track:
    t = Track("fire")
    for _ in range(views):
        t.add_view(*at, whole=whole, cut=not whole, frame=Pose2D(2.0, 3.0, 0.0))  # 2 m off
    return t


def test_new_walls_then_nothing_new() -> None:
    gate, grid, cam = CameraGate(HFOV), walled_room(), Pose2D(3.0, 3.0, 0.0)
    assert gate.should_look(0.0, cam, grid, [])  # the east wall, unseen
    assert not gate.should_look(0.5, cam, grid, [])  # the same view
    assert gate.should_look(4.0, cam, grid, [])  # the safety net after max_gap_s
    assert (gate.looks, gate.skips) == (2, 1)


def test_a_hazard_in_view_collects_views_until_it_has_enough_good_ones() -> None:
    grid, cam = walled_room(), Pose2D(2.0, 3.0, 0.0)
    gate = CameraGate(HFOV, max_views=15)
    gate.should_look(0.0, cam, grid, [])  # the walls in view are now seen
    assert gate.should_look(0.5, cam, grid, [fire_track(3, whole=True)])  # few views: look
    assert not gate.should_look(1.0, cam, grid, [fire_track(15, whole=True)])  # enough, one of them whole and near
    # 15 views all cut by the image edge: a biased position, so more views are worth a frame (up to 45)
    assert gate.should_look(1.5, cam, grid, [fire_track(15, whole=False)])
    assert not gate.should_look(2.0, cam, grid, [fire_track(45, whole=False)])
    behind = fire_track(3, whole=True, at=(0.5, 3.0))  # not in the field of view
    assert not gate.should_look(2.5, cam, grid, [behind])


def test_a_forced_frame_is_taken() -> None:
    gate, grid, cam = CameraGate(HFOV), walled_room(), Pose2D(3.0, 3.0, 0.0)
    gate.should_look(0.0, cam, grid, [])
    assert not gate.should_look(0.5, cam, grid, [])
    assert gate.should_look(1.0, cam, grid, [], force=True)
