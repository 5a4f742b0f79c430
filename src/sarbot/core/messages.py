"""Typed, immutable messages passed between the layers (ROS message semantics where one exists).

Units are SI and appear in field names where a bare float could mislead. Arrays inside messages must not be
mutated by consumers; producers hand out fresh arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D

FloatArray = npt.NDArray[np.float64]

HazardKind = Literal["fire", "smoke", "victim"]


@dataclass(frozen=True, slots=True)
class Twist:
    """Planar velocity command in the robot frame (geometry_msgs/Twist, linear.x and angular.z)."""

    linear_mps: float = 0.0
    angular_radps: float = 0.0


@dataclass(frozen=True, slots=True)
class LaserScan:
    """One 2D LiDAR sweep, ROS LaserScan semantics: ranges_m[i] at angle_min_rad + i * angle_increment_rad
    (rad, CCW, in the sensor frame). REP 117: +inf where nothing was hit within range_max_m, -inf closer than
    range_min_m."""

    stamp_s: float
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: FloatArray
    frame_id: str = "base_scan"

    @property
    def angles_rad(self) -> FloatArray:
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.ranges_m.size, dtype=np.float64)

    def valid(self) -> npt.NDArray[np.bool_]:
        """Beams with a finite return inside [range_min_m, range_max_m]."""
        r = self.ranges_m
        return np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m)

    def points_xy(self) -> FloatArray:
        """Finite returns as Nx2 points in the sensor frame."""
        ok = self.valid()
        a = self.angles_rad[ok]
        r = self.ranges_m[ok]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


@dataclass(frozen=True, slots=True)
class Odometry:
    """Wheel odometry: pose of base_footprint in the odom frame and body-frame velocity (nav_msgs/Odometry)."""

    stamp_s: float
    pose: Pose2D
    linear_mps: float
    angular_radps: float
    frame_id: str = "odom"
    child_frame_id: str = "base_footprint"


@dataclass(frozen=True, slots=True)
class Image:
    """An RGB image, HxWx3 uint8, row 0 at the top, column 0 at the left (sensor_msgs/Image rgb8)."""

    stamp_s: float
    rgb: npt.NDArray[np.uint8]
    hfov_rad: float
    frame_id: str = "camera_optical"

    @property
    def width_px(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height_px(self) -> int:
        return int(self.rgb.shape[0])


@dataclass(frozen=True, slots=True)
class DepthImage:
    """Depth aligned pixel for pixel with :class:`Image`: z-depth along the optical axis in metres (HxW float32),
    inf where nothing was hit within the far clip (REP 117 semantics)."""

    stamp_s: float
    depth_m: npt.NDArray[np.float32]
    hfov_rad: float
    frame_id: str = "camera_optical"


@dataclass(frozen=True, slots=True)
class Detection:
    """One object found in one image: box in pixels (x0, y0, x1, y1), centroid column/row, score in [0, 1],
    and area in pixels (the reference's victim "confidence")."""

    kind: HazardKind
    box_px: tuple[int, int, int, int]
    centroid_px: tuple[float, float]
    score: float
    area_px: int
    stamp_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Hazard:
    """A hazard placed in the map frame, fused from ``views`` single-view estimates."""

    kind: HazardKind
    x_m: float
    y_m: float
    views: int
    covariance: FloatArray = field(default_factory=lambda: np.full((2, 2), np.nan))


@dataclass(frozen=True, slots=True)
class PoseAnchor:
    """A map-frame pose held relative to a SLAM keyframe: ``offset`` is the pose in keyframe ``keyframe``'s frame.
    A view placed from such a pose follows its keyframe when the pose graph is optimised (a landmark's views
    attached to the graph rather than to the map frame, as in graph SLAM with landmarks)."""

    keyframe: int
    offset: Pose2D
