"""The scripted drive: the robot follows fixed waypoints using its own wheel odometry (never ground truth).

A stand-in for the autonomous mission while SLAM, navigation and exploration are built; also the scripted loop
on which the simulator and SLAM are validated. ``goto_twist`` is a pure kernel: turn towards the waypoint,
drive when roughly facing it, slowing down near it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from sarbot.core.messages import Twist
from sarbot.core.robot import Robot
from sarbot.core.transforms import Pose2D, wrap_angle

# Routes in the scenario's world frame (the robot starts at the scenario's start pose; odometry starts at zero).
BUILTIN_ROUTES: dict[str, list[tuple[float, float]]] = {
    "warehouse": [(6.3, 0.0), (6.3, 6.0), (-6.0, 6.0), (-6.0, -6.3), (6.3, -6.3), (6.3, 0.0), (0.0, 0.0)],
    "office": [
        (-3.0, 0.0),
        (0.0, 0.0),
        (0.0, 2.0),
        (0.0, 0.0),
        (3.0, 0.0),
        (3.0, -2.0),
        (3.0, 0.0),
        (-6.0, 0.0),
    ],
    "hall": [(-6.0, 0.0), (-6.0, -1.2), (-2.0, -1.2), (-2.0, 1.2), (-6.0, 1.2), (-8.5, 0.0)],
}


def goto_twist(
    pose: Pose2D,
    target_xy: tuple[float, float],
    max_linear_mps: float = 0.22,
    max_angular_radps: float = 1.0,
    heading_gain: float = 2.0,
) -> Twist:
    """Velocity command towards ``target_xy`` from ``pose`` (turn in place when facing away by > 30 degrees)."""
    dx, dy = target_xy[0] - pose.x, target_xy[1] - pose.y
    dist = math.hypot(dx, dy)
    err = wrap_angle(math.atan2(dy, dx) - pose.theta)
    w = max(-max_angular_radps, min(max_angular_radps, heading_gain * err))
    v = 0.0 if abs(err) > math.radians(30) else min(max_linear_mps, 0.8 * dist) * math.cos(err)
    return Twist(v, w)


def route_for(scenario_name: str, start: Pose2D) -> list[tuple[float, float]]:
    """A built-in scenario's route, else a small square around the start pose (1 m side)."""
    if scenario_name in BUILTIN_ROUTES:
        return BUILTIN_ROUTES[scenario_name]
    square = [
        Pose2D(0.5, 0.0, 0),
        Pose2D(0.5, 0.5, 0),
        Pose2D(-0.5, 0.5, 0),
        Pose2D(-0.5, -0.5, 0),
        Pose2D(0.5, -0.5, 0),
        Pose2D(0.0, 0.0, 0),
    ]
    return [(q.x, q.y) for q in (start.compose(p) for p in square)]


@dataclass
class ScriptedDrive:
    """Drives through ``waypoints_world`` (world frame) using odometry placed at ``start`` (the known start pose)."""

    waypoints_world: Sequence[tuple[float, float]]
    start: Pose2D
    tolerance_m: float = 0.08
    control_period_s: float = 0.1
    index: int = 0
    log: list[tuple[float, Pose2D]] = field(default_factory=list)

    @property
    def done(self) -> bool:
        return self.index >= len(self.waypoints_world)

    def step(self, pose: Pose2D) -> Twist:
        """The command for the robot at ``pose`` (world frame); advances past reached waypoints."""
        while not self.done and pose.distance_to(Pose2D(*self.waypoints_world[self.index], 0.0)) < self.tolerance_m:
            self.index += 1
        return Twist() if self.done else goto_twist(pose, self.waypoints_world[self.index])

    def run(self, robot: Robot, max_time_s: float, on_tick: Callable[[float], None] | None = None) -> str:
        """Drive on wheel odometry until the route is done ("route_complete") or ``max_time_s`` passes
        ("time_limit")."""
        while robot.time_s < max_time_s - 1e-9:
            obs = robot.observe()
            pose = self.start.compose(obs.odometry.pose)
            self.log.append((obs.stamp_s, pose))
            cmd = self.step(pose)
            robot.command(cmd)
            if self.done:
                return "route_complete"
            robot.advance(self.control_period_s)
            if on_tick is not None:
                on_tick(robot.time_s)
        robot.command(Twist())
        return "time_limit"
