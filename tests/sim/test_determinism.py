import numpy as np

from sarbot.core.messages import Twist
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import Scenario


def stream(scn: Scenario, seed: int) -> tuple[np.ndarray, np.ndarray]:
    robot = MujocoRobot(scn, rng=np.random.default_rng(seed))
    robot.reset(robot.ground_truth().pose.__class__(5.5, 1.5, 0.3))
    scans, odoms = [], []
    for k in range(12):
        robot.command(Twist(0.15, 0.4 if k % 4 < 2 else -0.4))
        robot.advance(0.2)
        obs = robot.observe()
        assert obs.scan is not None
        scans.append(obs.scan.ranges_m.copy())
        odoms.append(obs.odometry.pose.as_array())
    return np.array(scans), np.array(odoms)


def test_same_seed_same_streams(warehouse: Scenario) -> None:
    s1, o1 = stream(warehouse, 11)
    s2, o2 = stream(warehouse, 11)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(o1, o2)
    assert np.isfinite(s1).sum() > 100  # the streams do contain returns


def test_different_seed_different_noise(warehouse: Scenario) -> None:
    s1, o1 = stream(warehouse, 11)
    s3, o3 = stream(warehouse, 12)
    finite = np.isfinite(s1) & np.isfinite(s3)
    assert np.any(s1[finite] != s3[finite])
    assert np.any(o1 != o3)
    assert np.abs(s1[finite] - s3[finite]).max() < 0.1  # same world, only the noise differs
