"""A running mission at one instant, as data: what the figures, the video and the viewers draw. The orchestrator
makes one on demand (``Mission.snapshot``), so that drawing code never holds the orchestrator itself."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import Hazard
from sarbot.core.transforms import Pose2D


@dataclass(frozen=True, slots=True)
class RobotView:
    """One robot of a team at that instant: its estimated pose, trajectory and goal in the team's map frame."""

    pose: Pose2D
    path: Sequence[tuple[float, Pose2D]]
    goal_xy: tuple[float, float] | None


@dataclass(frozen=True, slots=True)
class MissionSnapshot:
    """The mission's state in the map frame at sim time ``time_s``."""

    time_s: float
    grid: OccupancyGrid | None  # the SLAM map (None before the first map)
    pose: Pose2D  # the estimated base pose now
    path: Sequence[tuple[float, Pose2D]]  # the estimated trajectory so far: (stamp s, pose)
    goal_xy: tuple[float, float] | None  # the exploration goal being driven to, if any (m)
    hazards: tuple[Hazard, ...]  # the hazards reported so far
    rgb: npt.NDArray[np.uint8] | None  # the latest camera frame (H, W, 3), if any
    team: tuple[RobotView, ...] = ()  # a team's robots (the fields above are then robot 0's, the grid the team's)
