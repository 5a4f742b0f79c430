"""Driving the simulated Waffle: commanded twists, wheel odometry, collisions."""

import math

import numpy as np
import pytest

from sarbot.core.messages import Twist
from sarbot.core.robot import Robot
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import OdometryConfig, SimConfig
from sarbot.world.scenario import Scenario


def test_implements_robot_protocol(robot: MujocoRobot) -> None:
    assert isinstance(robot, Robot)


def test_straight_drive_one_metre(robot: MujocoRobot) -> None:
    robot.command(Twist(0.2, 0.0))
    robot.advance(5.0)
    gt = robot.ground_truth().pose
    assert robot.time_s == pytest.approx(5.0)
    assert math.hypot(gt.x, gt.y) == pytest.approx(1.0, rel=0.05)
    assert abs(gt.y) < 0.02 and abs(gt.theta) < 0.02
    odom = robot.observe().odometry.pose
    assert math.hypot(odom.x - gt.x, odom.y - gt.y) <= 0.02 * math.hypot(gt.x, gt.y)
    assert not robot.ground_truth().in_collision and robot.ground_truth().collisions == 0


def test_turn_in_place(robot: MujocoRobot) -> None:
    robot.command(Twist(0.0, 1.0))
    robot.advance(2.0)
    gt = robot.ground_truth().pose
    expected = 2.0 - 1.0**2 / (2 * 3.2)  # minus the acceleration ramp
    assert gt.theta == pytest.approx(expected, rel=0.05)
    assert math.hypot(gt.x, gt.y) < 0.02
    odom = robot.observe().odometry
    assert abs(wrap_angle(odom.pose.theta - gt.theta)) <= 0.02 * expected
    assert odom.angular_radps == pytest.approx(1.0, rel=0.05)


def test_velocity_and_acceleration_limits(robot: MujocoRobot) -> None:
    robot.command(Twist(5.0, 0.0))
    robot.advance(0.05)
    assert robot.observe().odometry.linear_mps <= 2.5 * 0.05 + 0.02  # still ramping up
    robot.advance(2.0)
    assert robot.observe().odometry.linear_mps == pytest.approx(0.26, rel=0.05)
    with pytest.raises(ValueError, match="non-finite"):
        robot.command(Twist(float("nan"), 0.0))


def test_odometry_diverges_when_pushing_a_wall(warehouse: Scenario) -> None:
    robot = MujocoRobot(warehouse, rng=np.random.default_rng(0))
    robot.reset(Pose2D(7.5, 0.0, 0.0))  # front edge 0.325 m from the wall face at x = 7.9
    robot.command(Twist(0.2, 0.0))
    robot.advance(6.0)
    gt = robot.ground_truth()
    odom = robot.observe().odometry.pose
    assert gt.pose.x < 7.9 - 0.075 + 0.01  # stopped by the wall
    assert gt.in_collision and gt.collisions >= 1
    assert odom.x - (gt.pose.x - 7.5) > 0.3  # the wheels kept turning: odometry ran on


def test_odometry_noise_is_configurable(warehouse: Scenario) -> None:
    cfg = SimConfig(odometry=OdometryConfig(wheel_noise_frac=0.0, wheel_radius_error_frac=0.05))
    robot = MujocoRobot(warehouse, cfg, rng=np.random.default_rng(0))
    robot.command(Twist(0.2, 0.0))
    robot.advance(5.0)
    gt, odom = robot.ground_truth().pose, robot.observe().odometry.pose
    assert odom.x / gt.x == pytest.approx(1.05, abs=0.01)


def _turn_and_arc(robot: MujocoRobot) -> None:
    robot.command(Twist(0.0, 1.5))
    robot.advance(4.0)
    robot.command(Twist(0.2, 0.8))
    robot.advance(4.0)


def test_imu_heading_follows_the_true_turn(warehouse: Scenario) -> None:
    """With the gyro's noise and bias off, IMU-heading odometry turns exactly as the robot did; the wheels'
    heading slips in the same drive."""
    errors = {}
    for source in ("wheels", "imu"):
        odo = OdometryConfig(heading_source=source, gyro_noise_dps_sqrthz=0.0, gyro_bias_sd_dps=0.0)
        robot = MujocoRobot(warehouse, SimConfig(odometry=odo), rng=np.random.default_rng(3))
        start = robot.ground_truth().pose
        _turn_and_arc(robot)
        turned = robot.ground_truth().pose.theta - start.theta
        errors[source] = abs(wrap_angle(robot.observe().odometry.pose.theta - turned))
        robot.close()
    assert errors["imu"] < 1e-9
    assert errors["wheels"] > 1e-4


def test_gyro_bias_drifts_the_heading_at_rest(warehouse: Scenario) -> None:
    odo = OdometryConfig(heading_source="imu", gyro_noise_dps_sqrthz=0.0, gyro_bias_sd_dps=0.05)
    robot = MujocoRobot(warehouse, SimConfig(odometry=odo), rng=np.random.default_rng(5))
    robot.advance(10.0)
    at10 = robot.observe().odometry.pose.theta
    robot.advance(10.0)
    at20 = robot.observe().odometry.pose.theta
    robot.close()
    assert abs(at10) > 1e-5  # a constant bias, drawn from the seeded generator
    assert at20 == pytest.approx(2 * at10, rel=1e-6)


def _drive(scenario: Scenario, physics_hz: float) -> np.ndarray:
    """True poses (x, y, heading) every 0.1 s over a drive of straights, turns in place and arcs."""
    r = MujocoRobot(scenario, config=SimConfig(physics_hz=physics_hz), rng=np.random.default_rng(0))
    out = []
    for v, w, seconds in [(0.26, 0.0, 6), (0.0, 1.8, 2), (0.26, 0.5, 5), (0.1, -1.0, 3), (0.0, -1.8, 1.5)]:
        r.command(Twist(v, w))
        for _ in range(round(seconds / 0.1)):
            r.advance(0.1)
            p = r.ground_truth().pose
            out.append((p.x, p.y, p.theta))
    r.close()
    return np.array(out)


def test_default_physics_rate_is_converged(warehouse: Scenario) -> None:
    """The default physics rate drives as a rate four times finer does (to millimetres), and a rate too coarse
    for the wheel contact does not: the comparison can fail."""
    fine = _drive(warehouse, 2000.0)
    for hz, ok in ((SimConfig().physics_hz, True), (250.0, False)):
        got = _drive(warehouse, hz)
        pos = float(np.max(np.hypot(got[:, 0] - fine[:, 0], got[:, 1] - fine[:, 1])))
        head = max(abs(wrap_angle(a - b)) for a, b in zip(got[:, 2], fine[:, 2], strict=True))
        assert (pos < 0.01 and head < math.radians(1.0)) == ok, (hz, pos, math.degrees(head))
