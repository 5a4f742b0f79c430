"""Heading from walls at right angles (slam/manhattan.py): the kernel on synthetic scans, and the SLAM on a ring
around a room with a gyro whose bias it does not know."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.messages import Odometry
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.slam.config import SlamConfig
from sarbot.slam.manhattan import axis_heading_offset
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import Shape2D

from .conftest import scan_at


def rotated_room(axis_rad: float, hx: float = 5.0, hy: float = 4.0) -> list[Shape2D]:
    """Four walls of a room whose axes are turned by ``axis_rad`` about the origin."""
    c, s = math.cos(axis_rad), math.sin(axis_rad)
    walls = [
        (0.0, hy, hx + 0.1, 0.05),
        (0.0, -hy, hx + 0.1, 0.05),
        (hx, 0.0, 0.05, hy + 0.1),
        (-hx, 0.0, 0.05, hy + 0.1),
    ]
    return [
        Shape2D("wall", f"w{k}", "box", c * x - s * y, s * x + c * y, 1.0, hx=a, hy=b, yaw=axis_rad)
        for k, (x, y, a, b) in enumerate(walls)
    ]


def base_points(pose: Pose2D, shapes: list[Shape2D], rng: np.random.Generator) -> np.ndarray:
    scan = scan_at(pose, shapes, rng)
    ok = np.isfinite(scan.ranges_m)
    a, r = scan.angles_rad[ok], scan.ranges_m[ok]
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-math.pi / 4, math.pi / 4),
    st.floats(-2.5, 2.5),
    st.floats(-2.0, 2.0),
    st.floats(-math.pi, math.pi),
    st.floats(-2.5, 2.5),
    st.integers(0, 1000),
)
def test_the_offset_undoes_a_heading_error_near_walls(
    axis: float, x: float, y: float, heading: float, error_deg: float, seed: int
) -> None:
    """A 7 m x 6 m room turned by ``axis``, the robot anywhere at least 1 m from its walls, 1 cm range noise: where
    the scan passes the node's thresholds, the offset undoes the heading error to 0.3 degrees (measured over 522
    such scans: at most 0.27, near a corner, where the two walls' bins pull a little apart; on simulator scans the
    largest was 0.31, the SD 0.08)."""
    shapes = rotated_room(axis, 3.5, 3.0)
    c, s = math.cos(axis), math.sin(axis)
    pose = Pose2D(c * x - s * y, s * x + c * y, heading)
    pts = base_points(pose, shapes, np.random.default_rng(seed))
    fit = axis_heading_offset(pts, heading + math.radians(error_deg), axis)
    assert fit is not None
    if fit.wall_points >= 60 and fit.contrast >= 1.5:
        assert abs(math.degrees(fit.offset_rad) + error_deg) < 0.3


def test_no_walls_at_right_angles_no_sharp_peak() -> None:
    rng = np.random.default_rng(0)
    pillars = [
        Shape2D("obstacle", f"p{k}", "circle", 2 * math.cos(a), 2 * math.sin(a), 1.0, radius=0.5)
        for k, a in enumerate(np.linspace(0, 2 * math.pi, 6, endpoint=False))
    ]
    fit = axis_heading_offset(base_points(Pose2D(0.1, 0.0, 0.3), pillars, rng), 0.3, 0.0)
    assert fit is not None and fit.wall_points < 60
    # walls at 30 degrees to the axes: the best offset lies at the window's edge (the node adds nothing)
    fit = axis_heading_offset(
        base_points(Pose2D(0.0, 0.0, 0.0), rotated_room(math.radians(30), 3.5, 3.0), rng), 0.0, 0.0
    )
    assert fit is not None and abs(fit.offset_rad) >= math.radians(2.9)
    assert axis_heading_offset(np.zeros((0, 2)), 0.0, 0.0) is None


def ring_with_a_biased_gyro(
    config: SlamConfig,
    room: tuple[float, float] = (6.0, 5.0),
    corners: tuple[tuple[float, float], ...] = ((4.0, -3.0), (4.0, 3.0), (-4.0, 3.0), (-4.0, -3.0), (4.0, -3.0)),
    start: Pose2D | None = None,
    bias_dps: float = 0.01,
) -> float:
    """Through ``corners`` in a room of half-sizes ``room``, 0.25 m/s and turning in place at the corners, with an
    odometry heading that drifts at ``bias_dps`` (a 2-sigma residual bias of the simulator's gyro); 1 cm range
    noise. The largest heading error (rad) over the last quarter of the route."""
    shapes = rotated_room(0.0, *room)
    path: list[Pose2D] = []
    pose = start or Pose2D(0.0, -3.0, 0.0)
    for cx, cy in corners:
        goal = math.atan2(cy - pose.y, cx - pose.x)
        while abs(wrap_angle(goal - pose.theta)) > 1e-9:
            pose = Pose2D(pose.x, pose.y, pose.theta + max(-0.1, min(0.1, wrap_angle(goal - pose.theta))))
            path.append(pose)
        while math.hypot(cx - pose.x, cy - pose.y) > 1e-9:
            d = min(0.05, math.hypot(cx - pose.x, cy - pose.y))
            pose = Pose2D(pose.x + d * math.cos(goal), pose.y + d * math.sin(goal), goal)
            path.append(pose)
    rng = np.random.default_rng(1)
    slam = SlamNode(config, start=path[0])
    worst = 0.0
    for t, p in enumerate(path):
        drift = math.radians(bias_dps) * 0.2 * t
        odom = Pose2D(0.0, 0.0, drift).compose(p)  # the same motion, seen through a heading drifting at the bias
        slam.process(scan_at(p, shapes, rng, stamp=0.2 * t), Odometry(0.2 * t, odom, 0.0, 0.0))
        if t > 0.75 * len(path):
            worst = max(worst, abs(wrap_angle(slam.pose.theta - p.theta)))
    return worst


def test_the_walls_hold_the_heading_of_a_biased_gyro() -> None:
    """Measured: 0.08 degrees with the walls' heading (what the first wall scan's own noise leaves in the axes), and
    0.84 degrees without (the matcher follows the gyro's drift along walls it has just mapped)."""
    with_walls = ring_with_a_biased_gyro(SlamConfig())
    without = ring_with_a_biased_gyro(SlamConfig(manhattan_heading=False))
    assert with_walls < math.radians(0.15)
    assert without > math.radians(0.5)


def test_axes_set_after_a_drift_are_corrected_once_the_bias_is_known() -> None:
    """From the middle of a 14 m x 12 m room, where no wall is in range, to a ring 2.5 m inside its walls: the first
    wall scan comes after the heading has drifted, and the axes set from it carry that drift until the bias
    estimate tells it. Measured: 0.06 degrees with the correction, 0.27 degrees without."""
    room = (7.0, 6.0)
    corners = ((4.5, -3.5), (4.5, 3.5), (-4.5, 3.5), (-4.5, -3.5), (4.5, -3.5), (4.5, 3.5))
    start = Pose2D(0.0, 0.0, 0.0)
    corrected = ring_with_a_biased_gyro(SlamConfig(), room, corners, start)
    uncorrected = ring_with_a_biased_gyro(SlamConfig(manhattan_axis_sd_deg=1e-9), room, corners, start)
    assert corrected < math.radians(0.12)
    assert corrected < 0.5 * uncorrected
