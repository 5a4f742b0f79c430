import math

import numpy as np
import pytest

from sarbot.core.messages import LaserScan
from sarbot.core.transforms import Pose2D
from sarbot.world.geometry import Shape2D, cast_rays

ANGLES = np.arange(360) * (2 * math.pi / 360)


def room() -> list[Shape2D]:
    """A 8 m x 6 m room with a rotated box and a pillar (features in every direction)."""
    return [
        Shape2D("wall", "n", "box", 0.0, 3.0, 1.0, hx=4.1, hy=0.1),
        Shape2D("wall", "s", "box", 0.0, -3.0, 1.0, hx=4.1, hy=0.1),
        Shape2D("wall", "e", "box", 4.0, 0.0, 1.0, hx=0.1, hy=3.1),
        Shape2D("wall", "w", "box", -4.0, 0.0, 1.0, hx=0.1, hy=3.1),
        Shape2D("obstacle", "b", "box", 1.5, 1.0, 1.0, hx=0.4, hy=0.3, yaw=0.4),
        Shape2D("obstacle", "p", "circle", -1.5, -1.0, 1.0, radius=0.3),
    ]


def scan_at(
    pose: Pose2D,
    shapes: list[Shape2D],
    rng: np.random.Generator | None = None,
    max_range: float = 3.5,
    stamp: float = 0.0,
    noise: float = 0.01,
) -> LaserScan:
    r = cast_rays((pose.x, pose.y), ANGLES + pose.theta, shapes, max_range)
    if rng is not None:
        r = np.where(np.isfinite(r), r + rng.normal(0, noise, r.shape), r)
    return LaserScan(stamp, 0.0, 2 * math.pi / 360, 0.12, max_range, r)


def points_of(scan: LaserScan) -> np.ndarray:
    return scan.points_xy()


@pytest.fixture
def shapes() -> list[Shape2D]:
    return room()
