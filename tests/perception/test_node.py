"""The perception node's per-frame rules, with a stand-in detector on synthetic frames."""

import math

import numpy as np

from sarbot.core.messages import DepthImage, Detection, Image, LaserScan
from sarbot.core.transforms import Pose2D, se3
from sarbot.perception.node import PerceptionNode, PerceptionParams

BASE_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # as the Waffle's camera


class BoxDetector:
    """Reports one fire box wherever it is told to (a learned detector's false alarm or a true find)."""

    def __init__(self, box: tuple[int, int, int, int], score: float = 0.4) -> None:
        self.box, self.score = box, score

    def detect(self, rgb: np.ndarray, stamp_s: float = 0.0) -> list[Detection]:
        x0, y0, x1, y1 = self.box
        return [Detection("fire", self.box, ((x0 + x1) / 2, (y0 + y1) / 2), self.score, (x1 - x0) * (y1 - y0), stamp_s)]


def frame() -> tuple[Image, DepthImage]:
    """A grey wall 2 m ahead (shaded left to right) with a flame-coloured patch in columns 400-480."""
    rgb = np.zeros((480, 640, 3), dtype=np.uint8)
    rgb[..., :] = np.linspace(90, 150, 640, dtype=np.uint8)[None, :, None]
    rgb[200:320, 400:480] = (255, 120, 20)
    hfov = math.radians(62.0)
    return Image(1.0, rgb, hfov), DepthImage(1.0, np.full((480, 640), 2.0, dtype=np.float32), hfov)


def fires(
    box: tuple[int, int, int, int],
    params: PerceptionParams,
    depth: DepthImage | None = None,
    scan: LaserScan | None = None,
    use_depth: bool = True,
) -> list[tuple[float, float]]:
    node = PerceptionNode(params, se3(BASE_R_OPTICAL, (0.0, 0.0, 0.2)), Pose2D(0.0, 0.0, 0.0), BoxDetector(box))
    image, wall = frame()
    d = (depth or wall) if use_depth else None
    return [(e.x_m, e.y_m) for det, e, *_ in node.analyse(image, d, Pose2D(0, 0, 0), scan).placed if det.kind == "fire"]


def test_a_learned_fire_box_without_flame_colour_is_dropped() -> None:
    # random building 11: a wall end seen edge-on, boxed as fire (scores 0.36 and 0.40) with no flame-coloured
    # pixel in it, twice: a false report
    grey = (100, 150, 130, 330)
    assert fires(grey, PerceptionParams(min_views=1)) == []
    assert len(fires(grey, PerceptionParams(min_views=1, fire_min_colour_px=0))) == 1  # the test off: placed
    flame = (390, 190, 490, 330)
    (x, y), *_ = fires(flame, PerceptionParams(min_views=1))
    assert 1.9 < x < 2.6 and y < 0  # 2 m ahead, right of the axis (columns 400-480 of 640)


def test_an_object_without_depth_in_a_depth_image_is_not_ranged_by_the_lidar() -> None:
    # random building 5: a fire's flame tongues showed over a nearer clutter box, their pixels without depth
    # (translucent, the sky behind); the LiDAR's beam, below them, ranged the box 3 m short of the fire
    _, wall = frame()
    holes = wall.depth_m.copy()
    holes[200:320, 400:480] = np.inf  # the flame-coloured patch has no depth
    n = 360
    scan = LaserScan(1.0, -math.pi, 2 * math.pi / n, 0.1, 10.0, np.full(n, 1.2))  # something 1.2 m all round
    flame = (390, 190, 490, 330)
    assert fires(flame, PerceptionParams(min_views=1), DepthImage(1.0, holes, wall.hfov_rad), scan) == []
    # without a depth image the LiDAR ranges it, as the range source for frames that have none
    (x, _), *_ = fires(flame, PerceptionParams(min_views=1), scan=scan, use_depth=False)
    assert 1.2 < x < 2.2
