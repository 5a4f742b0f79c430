"""Several Waffles in one world: one model, each robot its own sensors, seeing and touching the others."""

import numpy as np
import pytest

from sarbot.core.messages import Twist
from sarbot.core.transforms import Pose2D
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import SimConfig
from sarbot.sim.mjcf import build_mjcf
from sarbot.sim.team import SimTeam
from sarbot.world.scenario import Scenario, load_scenario


@pytest.fixture(scope="module")
def warehouse() -> Scenario:
    return load_scenario("warehouse")


def _team(scn: Scenario, starts: list[tuple[float, float, float]]) -> SimTeam:
    return SimTeam(scn, [Pose2D(*s) for s in starts], rngs=[np.random.default_rng(k) for k in range(len(starts))])


def test_one_robot_world_is_the_single_robot_model(warehouse: Scenario) -> None:
    cfg = SimConfig()
    assert build_mjcf(warehouse, cfg, 1).xml == build_mjcf(warehouse, cfg).xml
    three = build_mjcf(warehouse, cfg, 3).xml
    assert "base_footprint_2" in three and "motor_left_1" in three and "base_footprint_3" not in three


def test_each_lidar_sees_the_teammate_beside_it_and_not_itself(warehouse: Scenario) -> None:
    team = _team(warehouse, [(0.0, 0.0, 0.0), (0.0, 0.7, 0.0)])
    for k, side in ((0, 1), (1, 3)):  # robot 0 sees robot 1 on its left (+y), robot 1 sees robot 0 on its right
        scan = team.robots[k].observe().scan
        assert scan is not None
        n = len(scan.ranges_m)
        toward = scan.ranges_m[side * n // 4]
        away = scan.ranges_m[((side + 2) % 4) * n // 4]
        assert 0.4 < toward < 0.65, toward  # 0.7 m centre to centre, less the teammate's half width
        assert not 0.3 < away < 0.65  # nothing that close on the other side: not its own body either
    alone = MujocoRobot(warehouse, rng=np.random.default_rng(0))
    ranges = alone.observe().scan.ranges_m  # type: ignore[union-attr]
    assert np.isinf(ranges[len(ranges) // 4])  # the single robot at the start sees nothing close on its left


def test_robots_drive_apart_with_their_own_commands_and_odometry(warehouse: Scenario) -> None:
    team = _team(warehouse, [(0.0, 0.0, 0.0), (0.0, 0.7, 0.0)])
    with pytest.raises(RuntimeError, match="advance together"):
        team.robots[0].advance(0.1)
    for _ in range(30):
        team.robots[0].command(Twist(0.2, 0.0))
        team.robots[1].command(Twist(0.0, 0.5))
        team.advance(0.1)
    a, b = (r.ground_truth().pose for r in team.robots)
    assert a.x > 0.4 and abs(a.y) < 0.05  # drove straight ahead
    assert abs(b.x) < 0.05 and abs(b.y - 0.7) < 0.05 and b.theta > 1.0  # turned in place
    oa, ob = (r.observe().odometry.pose for r in team.robots)
    assert oa.x > 0.4 and ob.theta > 1.0 and abs(ob.x) < 0.05  # each robot's odometry follows its own wheels
    assert team.time_s == pytest.approx(3.0)


def test_touching_a_teammate_is_a_robot_collision_for_both(warehouse: Scenario) -> None:
    team = _team(warehouse, [(0.0, 0.0, 0.0), (0.9, 0.0, np.pi)])
    for _ in range(60):  # head on
        for r in team.robots:
            r.command(Twist(0.15, 0.0))
        team.advance(0.1)
    for r in team.robots:
        gt = r.ground_truth()
        assert gt.robot_collisions >= 1 and gt.collisions >= gt.robot_collisions
    apart = _team(warehouse, [(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)])
    for _ in range(20):
        for r in apart.robots:
            r.command(Twist(0.15, 0.0))
        apart.advance(0.1)
    assert all(r.ground_truth().collisions == 0 for r in apart.robots)


def test_each_camera_sees_the_teammate_ahead_and_never_itself(warehouse: Scenario) -> None:
    team = _team(warehouse, [(1.5, 0.0, 0.0), (0.0, 0.0, 0.0)])
    front, behind = team.robots
    seen_by_behind = set(np.unique(behind.segmentation()).tolist())
    seen_by_front = set(np.unique(front.segmentation()).tolist())
    team.close()
    assert seen_by_behind & front._robot_geom_set  # the teammate ahead is in view
    assert not seen_by_behind & behind._robot_geom_set and not seen_by_front & front._robot_geom_set
