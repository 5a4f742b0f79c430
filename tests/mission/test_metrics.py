"""Mission metrics: coverage against a slow reference, hazard matching."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.mission.metrics import CoverageMeter, match_hazards


def _reference_coverage(truth: OccupancyGrid, start: Pose2D, slam_map: OccupancyGrid, map_T_world: Pose2D) -> float:
    """Cell by cell: a flood fill of the truth's free cells from the start (4-connected), each cell's centre put
    into the map frame and looked up."""
    h, w = truth.data.shape
    i0, j0 = (int(v) for v in truth.world_to_cell(start.x, start.y))
    seen, stack = {(j0, i0)}, [(j0, i0)]
    while stack:
        j, i = stack.pop()
        for dj, di in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (j + dj, i + di)
            if 0 <= n[0] < h and 0 <= n[1] < w and n not in seen and truth.data[n] == FREE:
                seen.add(n)
                stack.append(n)
    known = 0
    for j, i in seen:
        x, y = truth.cell_to_world(i, j)
        p = map_T_world.transform_points(np.array([[float(x), float(y)]]))[0]
        mi, mj = (int(v) for v in slam_map.world_to_cell(p[0], p[1]))
        if 0 <= mi < slam_map.width and 0 <= mj < slam_map.height and slam_map.data[mj, mi] != UNKNOWN:
            known += 1
    return known / len(seen)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_coverage_equals_the_cell_by_cell_reference_as_the_map_grows(seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = np.where(rng.random((30, 40)) < 0.15, OCCUPIED, FREE).astype(np.int8)
    data[10, 10] = FREE
    truth = OccupancyGrid(data, 0.05, -0.5, -0.25)
    start = Pose2D(-0.5 + 10.5 * 0.05, -0.25 + 10.5 * 0.05, 0.0)
    map_T_world = Pose2D(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-1, 1)))
    meter = CoverageMeter(truth, start, map_T_world)
    for _ in range(4):  # the same meter over maps of changing size and origin, and changing content
        h, w = (int(v) for v in rng.integers(5, 50, 2))
        slam = OccupancyGrid(
            rng.choice([UNKNOWN, FREE, OCCUPIED], size=(h, w)).astype(np.int8),
            0.05,
            float(rng.uniform(-1.5, 0.5)),
            float(rng.uniform(-1.5, 0.5)),
        )
        for _ in range(2):
            assert meter.measure(slam) == _reference_coverage(truth, start, slam, map_T_world)
            slam.data[rng.random(slam.data.shape) < 0.3] = FREE


def test_hazards_match_one_to_one_by_distance() -> None:
    reports = [("fire", 0.0, 0.1), ("fire", 0.05, 0.0), ("victim", 5.0, 5.0), ("fire", 9.0, 9.0)]
    truth = [("fire", 0.0, 0.0), ("victim", 5.2, 5.0)]
    err, summary, false_reports = match_hazards(reports, truth)
    assert err[1] is not None and abs(err[1] - 0.05) < 1e-12  # the nearer report takes the fire
    assert err[0] is None and err[3] is None  # the second report of it and a far one are false
    assert err[2] is not None and abs(err[2] - 0.2) < 1e-12
    assert false_reports == 2
    assert summary["fire"]["found"] == 1 and summary["victim"]["found"] == 1
