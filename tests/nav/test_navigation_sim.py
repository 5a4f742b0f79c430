"""Navigation in the simulator on a known map (the scenario's ground-truth raster as the prior map; the robot's
pose from SLAM, as on a real robot with a map server)."""

import math

import numpy as np
import pytest

from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.nav.navigator import GoalStatus, Navigator, NavParams
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import Scenario, load_scenario, parse_scenario


def drive(
    scn: Scenario,
    goals: list[tuple[float, float]],
    start: Pose2D | None = None,
    limit_s: float = 200.0,
    params: NavParams | None = None,
) -> tuple[list[object], MujocoRobot, Navigator]:
    robot = MujocoRobot(scn, rng=np.random.default_rng(1))
    start = start or Pose2D(*scn.robot.start)
    robot.reset(start)
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan), start=start)
    mount = slam.base_T_scan
    grid = rasterize(scn)
    nav = Navigator(params)
    handles = []
    last = -1.0
    for goal in goals:
        h = nav.navigate_to(goal, robot.time_s, slam.pose)
        t_end = robot.time_s + limit_s
        while not h.done and robot.time_s < t_end:
            obs = robot.observe()
            if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last:
                last = obs.scan.stamp_s
                slam.process(obs.scan, obs.scan_odometry)
            assert obs.scan is not None
            pose = slam.pose
            pts = pose.compose(mount).transform_points(obs.scan.points_xy())
            robot.command(nav.update(robot.time_s, pose, grid, pts))
            robot.advance(0.1)
        handles.append(h)
    return handles, robot, nav


def test_goal_sequence_in_the_office() -> None:
    handles, robot, nav = drive(load_scenario("office"), [(0.0, 3.0), (3.0, -3.0)])
    assert [h.status for h in handles] == [GoalStatus.SUCCEEDED] * 2  # type: ignore[attr-defined]
    assert robot.ground_truth().collisions == 0
    assert robot.ground_truth().pose.distance_to(Pose2D(3.0, -3.0, 0)) < 0.25
    assert nav.stats.goals_succeeded == 2 and nav.stats.mean_goal_distance_m > 3.0


def test_starts_facing_a_wall_at_15_cm() -> None:
    scn = load_scenario("warehouse")
    # front edge of the footprint 0.15 m from the wall face at x = 7.9
    start = Pose2D(7.9 - 0.15 - 0.075, 0.0, 0.0)
    handles, robot, _ = drive(scn, [(5.0, 0.0)], start=start, limit_s=90.0)
    assert handles[0].status is GoalStatus.SUCCEEDED  # type: ignore[attr-defined]
    assert robot.ground_truth().collisions == 0


def test_unreachable_goal_fails_fast_with_a_reason() -> None:
    scn = parse_scenario(
        {
            "name": "closed",
            "size": [8, 6],
            "walls": [{"start": [1.0, -3.0], "end": [1.0, 0.0]}, {"start": [1.0, 0.0], "end": [4.0, 0.0]}],
            "robot": {"start": [-2.0, 1.0, 0.0]},
        }
    )
    handles, robot, nav = drive(scn, [(2.5, -1.5)], limit_s=120.0)
    h = handles[0]
    assert h.status is GoalStatus.FAILED  # type: ignore[attr-defined]
    assert "not reachable" in h.reason  # type: ignore[attr-defined]
    assert robot.time_s < 60.0  # recoveries are bounded: no endless spinning
    assert nav.stats.goals_failed == 1


@pytest.mark.parametrize("name", ["hall"])
def test_narrow_passages(name: str) -> None:
    handles, robot, _ = drive(load_scenario(name), [(-2.5, 4.5), (0.5, -4.5)])
    assert all(h.status is GoalStatus.SUCCEEDED for h in handles)  # type: ignore[attr-defined]
    assert robot.ground_truth().collisions == 0
    assert math.isfinite(robot.time_s)


def test_boxed_into_a_corner() -> None:
    scn = load_scenario("warehouse")
    start = Pose2D(7.55, 7.55, math.pi / 4)  # nose in the north-east corner
    handles, robot, _ = drive(scn, [(5.0, 5.0)], start=start, limit_s=90.0)
    assert handles[0].status is GoalStatus.SUCCEEDED  # type: ignore[attr-defined]
    assert robot.ground_truth().collisions == 0


def test_goal_with_a_heading() -> None:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(1))
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan))
    nav = Navigator()
    grid = rasterize(scn)
    h = nav.navigate_to((1.5, 0.5), 0.0, slam.pose, yaw_rad=-math.pi / 2)
    last = -1.0
    while not h.done and robot.time_s < 60:
        obs = robot.observe()
        if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last:
            last = obs.scan.stamp_s
            slam.process(obs.scan, obs.scan_odometry)
        robot.command(nav.update(robot.time_s, slam.pose, grid, None))
        robot.advance(0.1)
    assert h.status is GoalStatus.SUCCEEDED
    gt = robot.ground_truth().pose
    assert abs(math.remainder(gt.theta + math.pi / 2, 2 * math.pi)) < 0.15


def test_controller_registry() -> None:
    from sarbot.nav.controllers import controller_names, make_controller, register_controller

    assert "dwa" in controller_names()
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("teleport")
    with pytest.raises(ValueError, match="already registered"):
        register_controller("dwa")(make_controller("dwa"))
    with pytest.raises(ValueError, match="unknown controller"):
        Navigator(NavParams(controller="teleport"))
