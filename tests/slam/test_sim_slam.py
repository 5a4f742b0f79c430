"""SLAM in the simulator on a scripted loop (the short CI version).

The full warehouse loop and its figures: benchmarks/slam.py and docs/slam.md.
"""

import numpy as np
import pytest
from scipy import ndimage

from sarbot.core.messages import PoseAnchor
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.runners.scripted import ScriptedDrive
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import load_scenario

Run = tuple[SlamNode, MujocoRobot, list[float], dict[float, Pose2D], list[tuple[PoseAnchor, float]]]

# a loop in the warehouse's south-west quarter, around the box at (-4, -4), with walls in range
ROUTE = [(-1.8, -1.8), (-6.2, -1.8), (-6.2, -6.3), (-1.8, -6.3), (-1.8, -1.8), (-6.2, -1.8)]


@pytest.fixture(scope="module")
def run() -> Run:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(3))
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan))
    drive = ScriptedDrive(ROUTE, Pose2D(*scn.robot.start))
    online: list[float] = []
    truth: dict[float, Pose2D] = {}
    last = [-1.0]
    anchors: list[tuple[PoseAnchor, float]] = []

    def tick(_: float) -> None:
        obs = robot.observe()
        if obs.scan is not None and obs.scan.stamp_s > last[0]:
            last[0] = obs.scan.stamp_s
            assert obs.scan_odometry is not None
            pose = slam.process(obs.scan, obs.scan_odometry)
            gt = robot.ground_truth().pose
            truth[obs.scan.stamp_s] = gt
            online.append(pose.distance_to(gt))
            a = slam.anchor(pose)
            assert a is not None
            anchors.append((a, obs.scan.stamp_s))

    assert drive.run(robot, 400.0, tick) == "route_complete"
    return slam, robot, online, truth, anchors


def test_pose_error_and_loop_closure(run: Run) -> None:
    slam, robot, online, truth, _ = run
    final = np.array(
        [p.distance_to(truth[kf.stamp_s]) for p, kf in zip(slam.keyframe_poses(), slam.keyframes, strict=True)]
    )
    assert slam.loop_closures >= 1
    assert final.mean() <= 0.02 and final.max() <= 0.05
    assert np.mean(online) <= 0.03
    assert robot.ground_truth().collisions == 0


def test_walls_within_one_cell(run: Run) -> None:
    slam, robot, _, _, _ = run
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


def test_anchored_poses_follow_the_optimised_graph(run: Run) -> None:
    """A pose held as a keyframe anchor (how hazard views are kept) lands, once the loop has closed, nearer the
    truth than the online estimate it was taken from."""
    slam, _, online, truth, anchors = run
    resolve = slam.resolver()
    resolved = np.array([resolve(a).distance_to(truth[t]) for a, t in anchors])
    assert len(resolved) == len(online)
    assert resolved.mean() < np.mean(online) and resolved.max() < np.max(online)
    assert resolved.mean() <= 0.02
