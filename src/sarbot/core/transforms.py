"""SE(2) poses and SE(3) homogeneous transforms.

Conventions (see docs/conventions.md): right-handed frames, x forward, y left, z up; yaw counter-clockwise
positive, wrapped to [-pi, pi). ``a.compose(b)`` is ``a * b`` in the group: ``b`` expressed in ``a``'s frame.
DESIGN.md's point chain ``map_T_base * base_T_cam * cam_p`` uses :func:`se3_from_pose2d` for ``map_T_base``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(angles_rad: npt.ArrayLike) -> FloatArray:
    """Vectorised :func:`wrap_angle`."""
    a = np.asarray(angles_rad, dtype=np.float64)
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A pose in the plane: position (m) and heading (rad, CCW from +x)."""

    x: float
    y: float
    theta: float

    @staticmethod
    def identity() -> Pose2D:
        return Pose2D(0.0, 0.0, 0.0)

    @staticmethod
    def from_matrix(T: npt.ArrayLike) -> Pose2D:
        """From a 3x3 homogeneous SE(2) matrix."""
        M = np.asarray(T, dtype=np.float64)
        return Pose2D(float(M[0, 2]), float(M[1, 2]), math.atan2(M[1, 0], M[0, 0]))

    def as_matrix(self) -> FloatArray:
        """3x3 homogeneous matrix [[R, t], [0, 1]]."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    def compose(self, other: Pose2D) -> Pose2D:
        """self * other: ``other`` given in this pose's frame, returned in the parent frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.theta + other.theta),
        )

    def inverse(self) -> Pose2D:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.theta))

    def between(self, other: Pose2D) -> Pose2D:
        """The relative pose self^-1 * other (other expressed in this pose's frame)."""
        return self.inverse().compose(other)

    def transform_points(self, points_xy: npt.ArrayLike) -> FloatArray:
        """Map Nx2 points from this pose's frame to the parent frame."""
        p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        c, s = math.cos(self.theta), math.sin(self.theta)
        R = np.array([[c, -s], [s, c]])
        return np.asarray(p @ R.T + np.array([self.x, self.y]), dtype=np.float64)

    def distance_to(self, other: Pose2D) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def as_array(self) -> FloatArray:
        return np.array([self.x, self.y, self.theta])


def rot_z(yaw_rad: float) -> FloatArray:
    """3x3 rotation about z (DESIGN.md's Rz(theta))."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def se3(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> FloatArray:
    """4x4 homogeneous transform from a 3x3 rotation and a 3-vector."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(rotation, dtype=np.float64)
    T[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return T


def se3_from_pose2d(pose: Pose2D, z_m: float = 0.0) -> FloatArray:
    """Lift a planar pose to SE(3): Rz(theta) and translation (x, y, z)."""
    return se3(rot_z(pose.theta), (pose.x, pose.y, z_m))


def se3_inverse(T: npt.ArrayLike) -> FloatArray:
    """Inverse of a rigid 4x4 transform: [R^T, -R^T t]."""
    M = np.asarray(T, dtype=np.float64)
    R = M[:3, :3]
    return se3(R.T, -R.T @ M[:3, 3])


def transform_points3(T: npt.ArrayLike, points: npt.ArrayLike) -> FloatArray:
    """Apply a 4x4 transform to Nx3 points."""
    M = np.asarray(T, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.asarray(p @ M[:3, :3].T + M[:3, 3], dtype=np.float64)


def pose2d_from_se3(T: npt.ArrayLike) -> Pose2D:
    """The planar part of a 4x4 transform: (x, y) and the yaw of its rotation."""
    M = np.asarray(T, dtype=np.float64)
    return Pose2D(float(M[0, 3]), float(M[1, 3]), math.atan2(M[1, 0], M[0, 0]))


def yaw_from_quat(wxyz: npt.ArrayLike) -> float:
    """Heading of a unit quaternion (w, x, y, z), i.e. the yaw of its ZYX Euler decomposition."""
    w, x, y, z = np.asarray(wxyz, dtype=np.float64).reshape(4).tolist()
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
