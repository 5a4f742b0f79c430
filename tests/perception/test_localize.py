"""Range kernels of hazard localization on synthetic depth images (exact ray casting in plan view)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.messages import Detection
from sarbot.perception.localize import plan_range
from sarbot.world.geometry import Shape2D, cast_rays

W, H, HFOV = 640, 480, math.radians(62.0)
F = (W / 2) / math.tan(HFOV / 2)


def box_depth(distance_m: float, yaw_rad: float, side_m: float = 0.8) -> tuple[np.ndarray, Detection, float]:
    """z-depth image of a square prism straight ahead of the camera (plan view: camera at the origin looking
    along +x), its detection box, and the true plan distance to its nearest point."""
    shape = Shape2D("obstacle", "fire", "box", distance_m, 0.0, 1.0, hx=side_m / 2, hy=side_m / 2, yaw=yaw_rad)
    u = np.arange(W) - (W - 1) / 2.0
    ang = -np.arctan2(u, F)  # image columns run to the camera's right, plan angles to its left
    r = cast_rays((0.0, 0.0), ang, [shape], 20.0)
    z = r * np.cos(ang)
    depth = np.full((H, W), np.inf, dtype=np.float32)
    rows = slice(H // 2 - 60, H // 2 + 60)
    depth[rows, :] = z[None, :]
    cols = np.flatnonzero(np.isfinite(z))
    det = Detection(
        "fire", (int(cols[0]), rows.start, int(cols[-1]) + 1, rows.stop), ((cols[0] + cols[-1]) / 2, H / 2), 0.9, 1
    )
    dense = np.linspace(ang[cols[0]], ang[cols[-1]], 4001)
    front = float(np.min(cast_rays((0.0, 0.0), dense, [shape], 20.0)))
    return depth, det, front


@settings(max_examples=25, deadline=None)
@given(st.floats(1.5, 4.0), st.floats(0.0, math.pi / 2))
def test_plan_range_finds_the_front_at_any_yaw(distance_m: float, yaw_rad: float) -> None:
    depth, det, front = box_depth(distance_m, yaw_rad)
    mask = np.isfinite(depth)
    assert plan_range(depth, mask, det, HFOV) == pytest.approx(front, abs=0.01)


def test_corner_on_front_is_not_a_percentile_behind_it() -> None:
    """Corner-on, the depth profile is a V: the 10th percentile of all pixels lies ~6 cm behind the corner."""
    depth, det, front = box_depth(3.0, math.pi / 4)
    mask = np.isfinite(depth)
    z = depth[mask]
    assert np.percentile(z, 10) - front > 0.04  # what the old estimator did
    assert abs(plan_range(depth, mask, det, HFOV) - front) < 0.01


def test_stray_pixels_and_empty_masks() -> None:
    depth, det, front = box_depth(2.5, 0.3)
    mask = np.isfinite(depth)
    noisy = depth.copy()
    noisy[det.box_px[1] + 5, det.box_px[0] + 40] = 0.3  # one stray near pixel (dust, a glint)
    assert plan_range(noisy, mask, det, HFOV) == pytest.approx(front, abs=0.01)
    assert plan_range(depth, np.zeros_like(mask), det, HFOV) is None
