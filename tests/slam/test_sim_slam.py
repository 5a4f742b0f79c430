"""SLAM in the simulator on a scripted loop (issue 3's 'what must hold', the short CI version).

The full warehouse loop and its figures: benchmarks/slam.py and docs/slam.md.
"""

import numpy as np
import pytest
from scipy import ndimage

from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.mission.scripted import ScriptedDrive
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import load_scenario

# a loop in the warehouse's south-west quarter, around the box at (-4, -4), with walls in range
ROUTE = [(-1.8, -1.8), (-6.2, -1.8), (-6.2, -6.3), (-1.8, -6.3), (-1.8, -1.8), (-6.2, -1.8)]


@pytest.fixture(scope="module")
def run() -> tuple[SlamNode, MujocoRobot, list[float], dict[float, Pose2D]]:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(3))
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan))
    drive = ScriptedDrive(ROUTE, Pose2D(*scn.robot.start))
    online: list[float] = []
    truth: dict[float, Pose2D] = {}
    last = [-1.0]

    def tick(_: float) -> None:
        obs = robot.observe()
        if obs.scan is not None and obs.scan.stamp_s > last[0]:
            last[0] = obs.scan.stamp_s
            assert obs.scan_odometry is not None
            pose = slam.process(obs.scan, obs.scan_odometry)
            gt = robot.ground_truth().pose
            truth[obs.scan.stamp_s] = gt
            online.append(pose.distance_to(gt))

    assert drive.run(robot, 400.0, tick) == "route_complete"
    return slam, robot, online, truth


def test_pose_error_and_loop_closure(run: tuple[SlamNode, MujocoRobot, list[float], dict[float, Pose2D]]) -> None:
    slam, robot, online, truth = run
    final = np.array(
        [p.distance_to(truth[kf.stamp_s]) for p, kf in zip(slam.keyframe_poses(), slam.keyframes, strict=True)]
    )
    assert slam.loop_closures >= 1
    assert final.mean() <= 0.02 and final.max() <= 0.05
    assert np.mean(online) <= 0.03
    assert robot.ground_truth().collisions == 0


def test_walls_within_one_cell(run: tuple[SlamNode, MujocoRobot, list[float], dict[float, Pose2D]]) -> None:
    slam, robot, _, _ = run
    grid = slam.map()
    truth = rasterize(robot.scenario, 0.05)
    assert set(np.unique(grid.data).tolist()) <= {-1, 0, 100}
    occ_true = truth.data == 100
    dist_cells = ndimage.distance_transform_edt(~occ_true)
    jj, ii = np.nonzero(grid.data == 100)
    x, y = grid.cell_to_world(ii, jj)
    ti, tj = truth.world_to_cell(x, y)
    inside = truth.in_bounds(ti, tj)
    d = dist_cells[tj[inside], ti[inside]]
    assert len(d) > 500
    assert np.mean(d <= 1.5) >= 0.97  # within one cell (diagonal neighbours included)
