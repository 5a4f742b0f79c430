"""The Robot protocol: the only door between the autonomy stack and a backend (simulator, log replay, real robot).

The stack sees observations and sends velocity commands; it never sees the simulator's ground truth. Time is
owned by the backend: :meth:`Robot.advance` moves a simulator forward (a real robot waits in real time). A backend
whose camera frames lag its odometry (a streamed camera) may offer ``odometry_at(t_s) -> Odometry``: the mission
then places each frame from the pose at its stamp.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from sarbot.core.messages import DepthImage, Image, LaserScan, Odometry, Twist
from sarbot.core.transforms import FloatArray


@dataclass(frozen=True, slots=True)
class Observation:
    """The latest sensor readings at ``stamp_s``. ``scan`` is the newest sweep (compare its stamp to tell whether it
    is new); ``odometry`` is the current wheel odometry and ``scan_odometry`` the odometry at the scan's stamp (what
    a ROS node gets from a tf lookup at the scan time)."""

    stamp_s: float
    odometry: Odometry
    scan: LaserScan | None
    scan_odometry: Odometry | None = None


@runtime_checkable
class Robot(Protocol):
    """What any backend offers the stack."""

    @property
    def time_s(self) -> float:
        """Current backend time (s)."""
        ...

    @property
    def base_T_scan(self) -> FloatArray:
        """4x4 mounting transform of the LiDAR in base_footprint."""
        ...

    @property
    def base_T_camera(self) -> FloatArray:
        """4x4 mounting transform of the camera's optical frame (x right, y down, z forward) in base_footprint."""
        ...

    def observe(self) -> Observation:
        """Latest odometry and scan."""
        ...

    def capture(self) -> tuple[Image, DepthImage]:
        """An RGB frame and its aligned depth image, taken now (rendering is costly: call when needed)."""
        ...

    def command(self, cmd: Twist) -> None:
        """Set the velocity command; the backend enforces its velocity and acceleration limits."""
        ...

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of backend time pass with the current command."""
        ...
