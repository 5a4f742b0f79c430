"""The perception node's per-frame rules, with a stand-in detector on synthetic frames."""

import math

import numpy as np

from sarbot.core.messages import DepthImage, Detection, Image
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


def fires(box: tuple[int, int, int, int], params: PerceptionParams) -> list[tuple[float, float]]:
    node = PerceptionNode(params, se3(BASE_R_OPTICAL, (0.0, 0.0, 0.2)), Pose2D(0.0, 0.0, 0.0), BoxDetector(box))
    image, depth = frame()
    return [(e.x_m, e.y_m) for d, e, *_ in node.analyse(image, depth, Pose2D(0, 0, 0), None).placed if d.kind == "fire"]


def test_a_learned_fire_box_without_flame_colour_is_dropped() -> None:
    # random building 11: a wall end seen edge-on, boxed as fire (scores 0.36 and 0.40) with no flame-coloured
    # pixel in it, twice: a false report
    grey = (100, 150, 130, 330)
    assert fires(grey, PerceptionParams(min_views=1)) == []
    assert len(fires(grey, PerceptionParams(min_views=1, fire_min_colour_px=0))) == 1  # the test off: placed
    flame = (390, 190, 490, 330)
    (x, y), *_ = fires(flame, PerceptionParams(min_views=1))
    assert 1.9 < x < 2.6 and y < 0  # 2 m ahead, right of the axis (columns 400-480 of 640)
