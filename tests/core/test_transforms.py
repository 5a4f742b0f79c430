import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sarbot.core.transforms import (
    Pose2D,
    rot_z,
    se3,
    se3_from_pose2d,
    se3_inverse,
    transform_points3,
    wrap_angle,
    yaw_from_quat,
)

coord = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)
poses = st.builds(Pose2D, coord, coord, angle)


def close(a: Pose2D, b: Pose2D, tol: float = 1e-9) -> bool:
    return abs(a.x - b.x) < tol and abs(a.y - b.y) < tol and abs(wrap_angle(a.theta - b.theta)) < tol


@given(angle)
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(poses, poses, poses)
def test_compose_is_associative(a: Pose2D, b: Pose2D, c: Pose2D) -> None:
    assert close(a.compose(b).compose(c), a.compose(b.compose(c)), 1e-7)


@given(poses)
def test_inverse_gives_identity(a: Pose2D) -> None:
    assert close(a.compose(a.inverse()), Pose2D.identity(), 1e-8)
    assert close(a.inverse().compose(a), Pose2D.identity(), 1e-8)


@given(poses, poses)
def test_between_recovers_relative_pose(a: Pose2D, b: Pose2D) -> None:
    assert close(a.compose(a.between(b)), b, 1e-7)


@given(poses, poses)
def test_compose_matches_matrix_product(a: Pose2D, b: Pose2D) -> None:
    np.testing.assert_allclose(a.compose(b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-8)
    assert close(Pose2D.from_matrix(a.as_matrix()), a, 1e-9)


@given(poses, st.lists(st.tuples(coord, coord), min_size=1, max_size=5))
def test_transform_points_matches_compose(a: Pose2D, pts: list[tuple[float, float]]) -> None:
    out = a.transform_points(pts)
    for (px, py), (ox, oy) in zip(pts, out, strict=True):
        q = a.compose(Pose2D(px, py, 0.0))
        assert math.isclose(q.x, ox, abs_tol=1e-8) and math.isclose(q.y, oy, abs_tol=1e-8)


@given(poses, st.floats(-3, 3), poses)
def test_se3_lift_agrees_with_se2(a: Pose2D, z: float, b: Pose2D) -> None:
    Ta, Tb = se3_from_pose2d(a, z), se3_from_pose2d(b)
    ab = a.compose(b)
    np.testing.assert_allclose((Ta @ Tb)[:2, 3], (ab.x, ab.y), atol=1e-7)
    np.testing.assert_allclose(se3_inverse(Ta) @ Ta, np.eye(4), atol=1e-9)


def test_design_chain_map_base_cam() -> None:
    # robot at (1, 2) facing +y; camera 0.1 m ahead of base, optical z forward; a point 2 m along the optical axis
    map_T_base = se3_from_pose2d(Pose2D(1.0, 2.0, math.pi / 2))
    base_R_opt = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    base_T_cam = se3(base_R_opt, (0.1, 0.0, 0.2))
    p = transform_points3(map_T_base @ base_T_cam, [(0.0, 0.0, 2.0)])[0]
    np.testing.assert_allclose(p, (1.0, 2.0 + 2.1, 0.2), atol=1e-12)


def test_rot_z_is_ccw() -> None:
    np.testing.assert_allclose(rot_z(math.pi / 2) @ (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), atol=1e-12)


@given(angle)
def test_yaw_from_quat(a: float) -> None:
    q = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
    assert abs(wrap_angle(yaw_from_quat(q) - a)) < 1e-9


def test_pose_is_frozen() -> None:
    p = Pose2D(0, 0, 0)
    with pytest.raises(AttributeError):
        p.x = 1.0  # type: ignore[misc]
