"""The simulated LDS-01 against the analytic 2D ray caster (an oracle independent of MuJoCo)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.transforms import Pose2D
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import FaultsConfig, LidarConfig, SimConfig
from sarbot.sim.lidar import inject_faults, measure
from sarbot.world.geometry import cast_rays, scenario_shapes
from sarbot.world.scenario import Scenario, load_scenario

POSES = [
    Pose2D(0.0, 0.0, 0.0),
    Pose2D(6.5, 1.5, 0.7),
    Pose2D(-2.5, -3.0, -2.0),
    Pose2D(4.0, -6.5, 1.2),
    Pose2D(5.0, 4.6, -1.3),
    Pose2D(-6.8, 6.8, 3.0),
]


def analytic(scn: Scenario, robot: MujocoRobot, pose: Pose2D) -> np.ndarray:
    lx, ly, lz = robot.config.robot.lidar_mount_m
    origin = pose.compose(Pose2D(lx, ly, 0.0))
    angles = pose.theta + np.arange(360) * (2 * math.pi / 360)
    return cast_rays((origin.x, origin.y), angles, scenario_shapes(scn), 3.5, sensor_height_m=lz)


@pytest.mark.parametrize("pose", POSES)
def test_exact_ranges_match_analytic(warehouse: Scenario, pose: Pose2D) -> None:
    cfg = SimConfig(lidar=LidarConfig(noise_sd_m=0.0))
    robot = MujocoRobot(warehouse, cfg, rng=np.random.default_rng(0))
    robot.reset(pose)
    scan = robot.observe().scan
    assert scan is not None and scan.ranges_m.size == 360
    ref = analytic(warehouse, robot, pose)
    np.testing.assert_array_equal(np.isinf(scan.ranges_m), np.isinf(ref))
    hit = np.isfinite(ref)
    # exact up to the robot settling a fraction of a millimetre into its contacts
    np.testing.assert_allclose(scan.ranges_m[hit], ref[hit], atol=2e-3)


def test_start_pose_sees_nothing_within_range(robot: MujocoRobot) -> None:
    # nearest object from (0, 0) is 4.2 m away: every beam is +inf, and the robot never sees itself
    scan = robot.observe().scan
    assert scan is not None and np.all(np.isposinf(scan.ranges_m))


def test_noisy_ranges_within_three_sigma(warehouse: Scenario) -> None:
    robot = MujocoRobot(warehouse, rng=np.random.default_rng(3))
    residuals = []
    for pose in POSES[1:]:
        robot.reset(pose)
        scan = robot.observe().scan
        assert scan is not None
        ref = analytic(warehouse, robot, pose)
        hit = np.isfinite(ref) & np.isfinite(scan.ranges_m) & (ref < 3.45)
        residuals.append(scan.ranges_m[hit] - ref[hit])
    r = np.concatenate(residuals)
    assert r.size > 300
    assert abs(r.mean()) < 0.003 and r.std() == pytest.approx(0.01, rel=0.2)
    assert np.mean(np.abs(r) <= 0.03) > 0.99


def test_scan_rate_and_frame(robot: MujocoRobot) -> None:
    stamps = []
    for _ in range(10):
        robot.advance(0.1)
        scan = robot.observe().scan
        assert scan is not None
        stamps.append(scan.stamp_s)
    assert sorted(set(stamps)) == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    s = robot.observe().scan
    assert s is not None and s.range_min_m == 0.12 and s.range_max_m == 3.5
    assert s.angle_increment_rad == pytest.approx(2 * math.pi / 360)


def test_measure_follows_rep117() -> None:
    exact = np.array([0.05, 1.0, 3.49, 3.6, np.inf])
    out = measure(exact, 0.12, 3.5, 0.0, np.random.default_rng(0))
    assert out[0] == -np.inf and out[1] == 1.0 and out[2] == 3.49 and np.isposinf(out[3:]).all()


def test_lidar_sees_through_smoke_but_not_fire() -> None:
    hall = load_scenario("hall")
    cfg = SimConfig(lidar=LidarConfig(noise_sd_m=0.0))
    robot = MujocoRobot(hall, cfg, rng=np.random.default_rng(0))
    pose = Pose2D(6.5, -5.5, 0.0)  # inside the smoke around the fire at (8.5, -5.5)
    robot.reset(pose)
    scan = robot.observe().scan
    assert scan is not None
    assert scan.ranges_m[0] == pytest.approx(ref := analytic(hall, robot, pose)[0], abs=2e-3)
    assert ref == pytest.approx(8.5 - 0.3 - (6.5 - 0.064), abs=1e-6)


def test_faults_off_change_nothing_and_draw_nothing() -> None:
    ranges = np.array([0.5, 2.0, np.inf, -np.inf])
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    out = inject_faults(ranges, 0.12, 3.5, 0.0, 0.0, rng)
    assert np.array_equal(out, ranges) and rng.bit_generator.state == state


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_faults_invalid_or_short_never_longer(dropout: float, spurious: float, seed: int) -> None:
    true = np.random.default_rng(seed).uniform(0.2, 5.0, 400)
    ranges = np.where(true > 3.5, np.inf, true)
    out = inject_faults(ranges, 0.12, 3.5, dropout, spurious, np.random.default_rng(seed))
    valid = ~np.isnan(out)
    # a beam is unchanged, invalid, or a return nearer than its true range (and within the sensor's span)
    changed = valid & (out != ranges)
    assert np.all(out[changed] >= 0.12) and np.all(out[changed] <= np.minimum(ranges[changed], 3.5))
    if dropout == 0.0:
        assert valid.all()
    if spurious == 0.0:
        assert not changed.any()


def test_fault_rates_and_dropped_scans(warehouse: Scenario) -> None:
    many = np.full(20000, 2.0)
    out = inject_faults(many, 0.12, 3.5, 0.2, 0.1, np.random.default_rng(0))
    assert np.isnan(out).mean() == pytest.approx(0.2, abs=0.015)
    short = ~np.isnan(out) & (out < 2.0)
    assert short.mean() == pytest.approx(0.8 * 0.1, abs=0.01)
    assert abs(float(np.mean(out[short])) - (0.12 + 2.0) / 2) < 0.05  # uniform between the minimum and the truth
    cfg = SimConfig(faults=FaultsConfig(scan_drop_prob=0.5))
    robot = MujocoRobot(warehouse, cfg, rng=np.random.default_rng(1))
    stamps = set()
    for _ in range(100):
        robot.advance(0.2)
        scan = robot.observe().scan
        stamps.add(None if scan is None else scan.stamp_s)
    assert 35 <= len(stamps) <= 65  # of 100 sweeps about half arrive; a dropped one leaves the last one standing
