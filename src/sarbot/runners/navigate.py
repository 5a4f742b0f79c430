"""Navigating a simulated robot to goals on a known map (``sarbot navigate``): the map comes from a map source
(the scenario's floor plan, as a map server would serve it), the pose from SLAM, obstacles from the live scan."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.nav.navigator import GoalHandle, Navigator, NavParams
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode

CONTROL_PERIOD_S = 0.1


@dataclass
class NavRun:
    handles: list[GoalHandle] = field(default_factory=list)
    truth_path: list[Pose2D] = field(default_factory=list)
    planned: list[np.ndarray] = field(default_factory=list)
    wall_s: float = 0.0


def navigate_goals(
    robot: MujocoRobot,
    grid: OccupancyGrid,
    goals: list[tuple[float, float]],
    params: NavParams | None = None,
    limit_per_goal_s: float = 180.0,
    on_tick: Callable[[float, GoalHandle], None] | None = None,
) -> tuple[NavRun, Navigator]:
    """Drive to each goal in turn; returns the handles, the true path (for metrics) and the planned paths."""
    wall0 = time.perf_counter()
    start = robot.ground_truth().pose if robot.time_s == 0.0 else Pose2D(*robot.scenario.robot.start)
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan), start=start)
    nav = Navigator(params)
    run = NavRun()
    last = -1.0
    for goal in goals:
        h = nav.navigate_to(goal, robot.time_s, slam.pose)
        run.handles.append(h)
        t_end = robot.time_s + limit_per_goal_s
        planned = False
        while not h.done and robot.time_s < t_end:
            obs = robot.observe()
            if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last:
                last = obs.scan.stamp_s
                slam.process(obs.scan, obs.scan_odometry)
            scan_xy = None
            if obs.scan is not None:
                scan_xy = slam.pose.compose(slam.base_T_scan).transform_points(obs.scan.points_xy())
            robot.command(nav.update(robot.time_s, slam.pose, grid, scan_xy))
            if not planned and nav.path is not None:
                run.planned.append(nav.path.points_xy.copy())
                planned = True
            robot.advance(CONTROL_PERIOD_S)
            run.truth_path.append(robot.ground_truth().pose)
            if on_tick is not None:
                on_tick(robot.time_s, h)
        if not h.done:
            nav.cancel()
    robot.command(nav.update(robot.time_s, slam.pose, grid, None))
    run.wall_s = time.perf_counter() - wall0
    return run, nav
