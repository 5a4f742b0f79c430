import math

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D
from sarbot.runners.scripted import ScriptedDrive, goto_twist, route_for
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import load_scenario


def test_goto_twist_turns_then_drives() -> None:
    t = goto_twist(Pose2D(0, 0, 0), (0.0, 1.0))
    assert t.linear_mps == 0.0 and t.angular_radps > 0
    t = goto_twist(Pose2D(0, 0, 0), (2.0, 0.0))
    assert t.linear_mps == pytest.approx(0.22) and t.angular_radps == pytest.approx(0.0)


def test_square_route_around_start() -> None:
    start = Pose2D(1.0, 2.0, math.pi / 2)
    route = route_for("custom", start)
    assert route[0] == pytest.approx((1.0, 2.5)) and route[-1] == pytest.approx((1.0, 2.0))


def test_drive_completes_warehouse_route_on_odometry() -> None:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(2))
    start = Pose2D(*scn.robot.start)
    drive = ScriptedDrive(route_for("warehouse", start)[:3], start)
    assert drive.run(robot, 200.0) == "route_complete"
    gt = robot.ground_truth()
    assert gt.collisions == 0
    assert gt.pose.distance_to(Pose2D(-6.0, 6.0, 0)) < 0.25  # odometry drift after ~25 m stays small
