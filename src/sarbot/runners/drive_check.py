"""Hazard placement over a scripted drive: SLAM, the camera and the whole perception node, no explorer.

The robot follows fixed waypoints on its SLAM pose (``ScriptedDrive``); every camera frame goes to two perception
nodes, one placed with the SLAM pose (what the mission reports) and one with the simulator's true pose. The
second is the check's ground truth only: it isolates the perception's own error from the SLAM's. Nothing of the
true pose reaches the drive or the first node.

Two warehouse drives past both victims: ``walls`` keeps a wall or a box within the LiDAR's 3.5 m nearly all the
way (as an operator would drive, and as the explorer does), ``open`` crosses the empty middle, where for most of
its first 55 s no return is in range and the pose rests on odometry, so that the gyro's residual bias turns the
map drawn there (docs/perception.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sarbot.core.messages import Hazard
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.perception.node import PerceptionNode, PerceptionParams
from sarbot.runners.scripted import ScriptedDrive
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode
from sarbot.world.scenario import Scenario

WAREHOUSE_DRIVES: dict[str, list[tuple[float, float]]] = {
    # west along the middle, north towards the first victim, down the west side, east below the boxes, up to the
    # second victim (about 119 s)
    "walls": [(-5.5, 0.0), (-5.5, 2.5), (-6.0, -1.0), (-6.0, -6.0), (0.0, -6.0), (1.2, -5.5)],
    # diagonally across the open middle from one victim to the other (about 83 s)
    "open": [(-2.5, 2.5), (-3.6, 3.6), (-2.0, 1.0), (0.0, -3.8), (0.6, -5.3), (1.9, -5.3)],
}


@dataclass(frozen=True, slots=True)
class DriveResult:
    completed: bool  # the route's last waypoint was reached before the time limit
    duration_s: float
    hazards: list[Hazard]  # placed with the SLAM pose
    hazards_true_pose: list[Hazard]  # the same frames placed with the true pose (ground truth, for the check)

    def errors_m(self, kind: str, truth_xy: list[tuple[float, float]], true_pose: bool = False) -> list[float]:
        """For each true position, the distance (m) to the nearest reported hazard of ``kind`` (inf: none)."""
        found = [h for h in (self.hazards_true_pose if true_pose else self.hazards) if h.kind == kind]
        return [min((math.hypot(h.x_m - x, h.y_m - y) for h in found), default=math.inf) for x, y in truth_xy]


def drive_with_perception(
    scenario: Scenario,
    route: list[tuple[float, float]],
    rng: np.random.Generator,
    params: PerceptionParams | None = None,
    camera_period_s: float = 0.5,
    control_period_s: float = 0.1,
    max_time_s: float = 300.0,
) -> DriveResult:
    """Drive ``route`` (world frame) in ``scenario`` with the robot's sensor noise drawn from ``rng``."""
    params = params or PerceptionParams(fire_detector="hsv")
    robot = MujocoRobot(scenario, rng=rng)
    try:
        base_T_scan = pose2d_from_se3(robot.base_T_scan)
        start = Pose2D(*scenario.robot.start)
        slam = SlamNode(None, base_T_scan, start)
        node = PerceptionNode(params, robot.base_T_camera, base_T_scan)
        truth_node = PerceptionNode(params, robot.base_T_camera, base_T_scan)
        drive = ScriptedDrive(route, start)
        last_scan, next_frame = -1.0, 0.0
        while not drive.done and robot.time_s < max_time_s:
            obs = robot.observe()
            if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last_scan:
                last_scan = obs.scan.stamp_s
                slam.process(obs.scan, obs.scan_odometry)
            if obs.scan_odometry is None:  # no scan yet: the start pose plus odometry
                pose = start.compose(obs.odometry.pose)
            else:  # the last scan's SLAM pose carried forward by the odometry since
                pose = slam.pose.compose(obs.scan_odometry.pose.between(obs.odometry.pose))
            if robot.time_s >= next_frame:
                next_frame += camera_period_s
                image, depth = robot.capture()
                node.process(image, depth, pose, obs.scan)
                truth_node.process(image, depth, robot.ground_truth().pose, obs.scan)
            robot.command(drive.step(pose))
            robot.advance(control_period_s)
        return DriveResult(drive.done, robot.time_s, node.hazards(), truth_node.hazards())
    finally:
        robot.close()
