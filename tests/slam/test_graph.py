import math

import numpy as np

from sarbot.core.transforms import Pose2D
from sarbot.slam.graph import PoseGraph
from sarbot.slam.metrics import ate

ODOM_COV = np.diag([0.05**2, 0.05**2, 0.02**2])
LOOP_COV = np.diag([0.02**2, 0.02**2, 0.01**2])


def square_loop(n_side: int = 10) -> list[Pose2D]:
    poses = [Pose2D(0, 0, 0)]
    for side in range(4):
        for k in range(n_side):
            turn = math.pi / 2 if k == n_side - 1 else 0.0
            poses.append(poses[-1].compose(Pose2D(0.5, 0.0, turn)))
        del side
    return poses


def build(noisy: bool, closures: list[tuple[int, int, Pose2D]]) -> tuple[PoseGraph, list[Pose2D]]:
    truth = square_loop()
    rng = np.random.default_rng(4)
    g = PoseGraph()
    est = truth[0]
    g.add_node(est)
    for k in range(1, len(truth)):
        d = truth[k - 1].between(truth[k])
        if noisy:
            d = Pose2D(d.x + rng.normal(0, 0.02), d.y + rng.normal(0, 0.02), d.theta + rng.normal(0, 0.02))
        est = est.compose(d)
        g.add_node(est)
        g.add_edge("odometry", k - 1, k, d, ODOM_COV)
    for i, j, m in closures:
        g.add_edge("loop", i, j, m, LOOP_COV)
    g.optimize(extra_iterations=5)
    return g, truth


def test_loop_closure_reduces_drift() -> None:
    truth = square_loop()
    last = len(truth) - 1
    open_graph, _ = build(True, [])
    closed, _ = build(True, [(0, last, truth[0].between(truth[last]))])
    e_open, e_closed = ate(open_graph.poses, truth, align=False), ate(closed.poses, truth, align=False)
    assert e_closed.mean < 0.5 * e_open.mean
    assert closed.poses[last].distance_to(truth[last]) < 0.1
    assert closed.loop_closures() == 1


def test_wrong_closure_is_down_weighted() -> None:
    truth = square_loop()
    last = len(truth) - 1
    good = (0, last, truth[0].between(truth[last]))
    wrong = (5, 25, Pose2D(0.0, 0.0, 0.0))  # claims poses 2.5 m apart are the same place
    with_wrong, _ = build(True, [good, wrong])
    only_good, _ = build(True, [good])
    # the robust kernel keeps the map close to the one without the wrong closure
    assert ate(with_wrong.poses, truth, align=False).mean < ate(only_good.poses, truth, align=False).mean + 0.15
    assert with_wrong.poses[5].distance_to(with_wrong.poses[25]) > 1.5


def test_g2o_export(tmp_path: object) -> None:
    from pathlib import Path

    g, _ = build(False, [])
    path = g.write_g2o(Path(str(tmp_path)) / "g.g2o")
    lines = path.read_text().splitlines()
    assert sum(ln.startswith("VERTEX_SE2") for ln in lines) == len(g)
    assert sum(ln.startswith("EDGE_SE2") for ln in lines) == len(g) - 1
    import gtsam

    graph, values = gtsam.readG2o(str(path), False)
    assert values.size() == len(g) and graph.size() == len(g) - 1


def test_poses_are_the_estimates_and_a_refresh_without_update_changes_nothing() -> None:
    g, _ = build(noisy=True, closures=[(0, 40, Pose2D(0, 0, 0))])
    g.refresh()
    est = g._isam.calculateEstimate()
    want = [(est.atPose2(k).x(), est.atPose2(k).y(), est.atPose2(k).theta()) for k in range(len(g))]
    assert [(p.x, p.y, p.theta) for p in g.poses] == want
    before = g.poses
    g.refresh()
    assert g.poses == before
    g.add_node(g.pose(len(g) - 1).compose(Pose2D(0.5, 0.0, 0.0)))
    g.add_edge("odometry", len(g) - 2, len(g) - 1, Pose2D(0.5, 0.0, 0.0), ODOM_COV)
    g.optimize(refresh_last=2)
    g.refresh()  # an update came: every pose is read again
    est = g._isam.calculateEstimate()
    assert [(p.x, p.y, p.theta) for p in g.poses] == [
        (est.atPose2(k).x(), est.atPose2(k).y(), est.atPose2(k).theta()) for k in range(len(g))
    ]


def test_the_estimates_read_alike_as_poses_one_pose_and_an_array() -> None:
    """Past the array's first capacity, after full and partial refreshes, every view of the estimates agrees with
    iSAM2's own per-key estimate."""
    g = PoseGraph()
    rng = np.random.default_rng(1)
    est = Pose2D(0.0, 0.0, 0.0)
    g.add_node(est)
    for k in range(1, 150):
        d = Pose2D(0.2 + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.05))
        est = est.compose(d)
        g.add_node(est)
        g.add_edge("odometry", k - 1, k, d, ODOM_COV)
        g.optimize(refresh_last=3 if k % 7 else None)
    g.add_edge("loop", 0, 149, g.pose(0).between(g.pose(149)), LOOP_COV)
    g.optimize(refresh_last=5)
    g.refresh()
    xyt = g.xyt()
    assert xyt.shape == (150, 3) and len(g) == 150
    for k in (0, 63, 64, 65, 149):
        p = g._isam.calculateEstimatePose2(k)
        assert (g.pose(k).x, g.pose(k).y, g.pose(k).theta) == (p.x(), p.y(), p.theta())
        assert tuple(xyt[k]) == (p.x(), p.y(), p.theta())
        assert g.poses[k] == g.pose(k)
    assert g.pose(-1) == g.pose(149)
    xyt[0] = 99.0  # a copy: the graph is not changed through it
    assert g.pose(0).x != 99.0
