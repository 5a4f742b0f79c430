import math

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import build_costmap
from sarbot.nav.dwa import DwaParams, dwa_step, rollout


def open_costmap() -> object:
    data = np.zeros((100, 100), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return build_costmap(OccupancyGrid(data, 0.05, -2.5, -2.5), 0.23, 0.8, 4.0)


def test_rollout_is_exact_unicycle() -> None:
    tr = rollout(Pose2D(0, 0, 0), np.array([0.2, 0.2]), np.array([0.0, 0.5]), 1.0, 0.1)
    assert tr.shape == (2, 10, 3)
    assert tr[0, -1, 0] == 0.2 * 1.0 and tr[0, -1, 1] == 0.0
    r = 0.2 / 0.5
    assert np.allclose(tr[1, -1, :2], (r * math.sin(0.5), r * (1 - math.cos(0.5))))


def test_follows_a_straight_path_within_the_window() -> None:
    p = DwaParams()
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    res = dwa_step(Pose2D(0, 0, 0), 0.2, 0.0, path, open_costmap(), None, p)
    assert res.valid and res.linear_mps > 0.2 and abs(res.angular_radps) < 0.1
    assert abs(res.linear_mps - 0.2) <= p.linear_accel_mps2 * p.control_period_s + 1e-9
    res = dwa_step(Pose2D(0, 0, 0), 0.0, 0.0, path[::-1] * -1 + [0, 0], open_costmap(), None, p)  # path behind
    assert abs(res.angular_radps) > 0.2 or res.linear_mps < 0.05  # turns rather than racing ahead


def test_avoids_an_obstacle_seen_only_by_the_scan() -> None:
    p = DwaParams()
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    wall = np.stack([np.full(21, 0.5), np.linspace(-0.5, 0.5, 21)], axis=1)  # a board across the path
    res = dwa_step(Pose2D(0, 0, 0), 0.2, 0.0, path, open_costmap(), wall, p)
    tr = res.trajectory_xy
    d = np.min(np.hypot(tr[:, None, 0] + p.footprint_offset_m - wall[None, :, 0], tr[:, None, 1] - wall[None, :, 1]))
    assert not res.valid or d > p.footprint_radius_m - 0.02


def test_all_blocked_is_reported() -> None:
    p = DwaParams()
    ring = np.stack(
        [0.22 * np.cos(np.linspace(0, 2 * math.pi, 90)) - 0.065, 0.22 * np.sin(np.linspace(0, 2 * math.pi, 90))], axis=1
    )
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    res = dwa_step(Pose2D(0, 0, 0), 0.0, 0.0, path, open_costmap(), ring * 0.9, p)
    assert not res.valid and res.linear_mps == 0.0 and res.angular_radps == 0.0
