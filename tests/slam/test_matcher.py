import math

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D
from sarbot.slam.matcher import likelihood_field, match
from sarbot.world.geometry import Shape2D

from .conftest import points_of, scan_at


@pytest.mark.parametrize("offset", [Pose2D(0.23, -0.11, 0.07), Pose2D(-0.15, 0.2, -0.12), Pose2D(0.05, 0.05, 0.0)])
def test_recovers_known_offset(shapes: list[Shape2D], offset: Pose2D) -> None:
    rng = np.random.default_rng(1)
    a = Pose2D(0.2, -0.3, 0.4)
    b = a.compose(offset)
    ref = a.transform_points(points_of(scan_at(a, shapes, rng)))
    field = likelihood_field(ref, (a.x, a.y), 4.5, 0.05, 0.05)
    result = match(field, points_of(scan_at(b, shapes, rng)), a, 0.3, math.radians(10))
    assert result.pose.distance_to(b) < 0.01
    assert abs(result.pose.theta - b.theta) < math.radians(0.3)
    assert result.score > 0.6
    assert np.all(np.linalg.eigvalsh(result.covariance) > 0)


def test_wide_window_coarse_to_fine(shapes: list[Shape2D]) -> None:
    rng = np.random.default_rng(2)
    a = Pose2D(-1.0, 1.0, -0.5)
    b = a.compose(Pose2D(0.8, -0.6, 0.3))
    field = likelihood_field(a.transform_points(points_of(scan_at(a, shapes, rng))), (a.x, a.y), 5.0, 0.05, 0.05)
    result = match(field, points_of(scan_at(b, shapes, rng)), a, 1.2, 0.4, coarse_factor=4, candidates=8)
    assert result.pose.distance_to(b) < 0.02
    assert abs(result.pose.theta - b.theta) < math.radians(0.5)


def test_corridor_is_uncertain_along_its_axis() -> None:
    corridor = [
        Shape2D("wall", "n", "box", 0, 1.0, 1, hx=30, hy=0.05),
        Shape2D("wall", "s", "box", 0, -1.0, 1, hx=30, hy=0.05),
    ]
    rng = np.random.default_rng(3)
    a, b = Pose2D(0, 0, 0), Pose2D(0.2, 0.02, 0.01)
    field = likelihood_field(a.transform_points(points_of(scan_at(a, corridor, rng))), (0, 0), 4.0, 0.05, 0.05)
    prior_info = np.linalg.inv(np.diag([0.02**2, 0.02**2, 0.005**2]))
    result = match(
        field, points_of(scan_at(b, corridor, rng)), Pose2D(0.21, 0.0, 0.0), 0.25, 0.1, prior_information=prior_info
    )
    sd = np.sqrt(np.diag(result.covariance))
    assert sd[1] < 0.4 * 0.02  # across the corridor the scan is far more certain than the prior
    assert sd[0] == pytest.approx(0.02, rel=0.1)  # along it the scan says nothing: the prior's uncertainty remains
    assert abs(result.pose.y - b.y) < 0.01  # across it the scan decides
    assert abs(result.pose.x - 0.21) < 0.01  # along it the prior does


def test_empty_inputs_are_harmless() -> None:
    field = likelihood_field(np.zeros((0, 2)), (0, 0), 2.0, 0.05, 0.05)
    assert field.values.max() == 0.0
    r = match(field, np.zeros((0, 2)), Pose2D(1, 2, 3), 0.2, 0.1)
    assert r.pose == Pose2D(1, 2, 3) and r.score == 0.0
