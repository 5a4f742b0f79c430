"""Navigation benchmark: planning time on a 16 m and a 64 m map at 0.05 m (targets <= 50 ms and
<= 500 ms), DWA step time (target <= 5 ms), costmap update time; and, with ``--goals N``, N random reachable
goal pairs per scenario on the known map: success rate (target >= 98 %), collisions (target 0) and driven path
length against the shortest collision-free path (target within 10 %).

Run: ``.venv/bin/python benchmarks/nav.py [--goals 50] [--scenarios warehouse office hall] [--seed 1]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.trajectory import path_length_m
from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import CostmapUpdater, build_costmap
from sarbot.nav.dwa import DwaParams, dwa_step
from sarbot.nav.navigator import GoalStatus, NavParams
from sarbot.nav.planner import PlanningError, plan
from sarbot.runners.navigate import navigate_goals
from sarbot.sim.backend import MujocoRobot
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import load_scenario


def ms(fn: object, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        out.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(out)


def cluttered(size_m: float, boxes: int, seed: int) -> OccupancyGrid:
    """A walled square of ``size_m`` at 0.05 m, centred at the origin, with random 0.5-3 m boxes (seeded)."""
    n = round(size_m / 0.05)
    data = np.zeros((n, n), dtype=np.int8)
    data[:4, :] = data[-4:, :] = data[:, :4] = data[:, -4:] = 100
    rng = np.random.default_rng(seed)
    for _ in range(boxes):
        w, h = rng.integers(10, 60, 2)
        j, i = rng.integers(20, n - 80, 2)
        data[j : j + h, i : i + w] = 100
    return OccupancyGrid(data, 0.05, -size_m / 2, -size_m / 2)


def local_update_ms(grid: OccupancyGrid, at_xy: tuple[float, float], p: NavParams, repeats: int = 10) -> float:
    """One costmap update after what a second of driving changes: the map within 3.5 m of the robot and the scan's
    end points there (``CostmapUpdater``: recomputed in the tiles that changed)."""
    rng = np.random.default_rng(0)
    up = CostmapUpdater(p.inscribed_radius_m, p.inflation_radius_m, p.cost_scaling)
    up.build(grid)
    i, j = (int(v) for v in grid.world_to_cell(*at_xy))
    total = 0.0
    for k in range(repeats):
        data = grid.data.copy()
        data[max(0, j - 40) : j + 40 : 9, max(0, i - 40) : i + 40] = 100 if k % 2 else 0
        a, r = rng.uniform(0, 2 * np.pi, 360), rng.uniform(0.3, 3.5, 360)
        scan = np.stack([at_xy[0] + r * np.cos(a), at_xy[1] + r * np.sin(a)], axis=1)
        changed = OccupancyGrid(data, grid.resolution_m, grid.origin_x_m, grid.origin_y_m)
        t0 = time.perf_counter()
        up.build(changed, scan)
        total += time.perf_counter() - t0
    return 1000.0 * total / repeats


def timing() -> None:
    p = NavParams()
    small = rasterize(load_scenario("warehouse"))  # 17 m x 17 m with margins
    big = cluttered(64.0, 300, 1)
    big.data[:60, :60] = 0  # keep the corners used below free
    big.data[-60:, -60:] = 0
    big.data[:4, :] = big.data[-4:, :] = big.data[:, :4] = big.data[:, -4:] = 100
    for name, grid, start, goal in (
        ("16 m", small, (-6.5, -6.5), (6.5, 6.5)),
        ("64 m", big, (-30.5, -30.5), (30.5, 30.5)),
    ):
        cm_ms = ms(lambda g=grid: build_costmap(g, p.inscribed_radius_m, p.inflation_radius_m, p.cost_scaling), 5)
        cm = build_costmap(grid, p.inscribed_radius_m, p.inflation_radius_m, p.cost_scaling)
        for planner in ("dijkstra", "astar"):
            t = ms(lambda c=cm, pl=planner, s0=start, gl=goal: plan(c, s0, gl, pl, max_cost=p.plan_max_cost), 3)
            print(f"plan {name} map ({grid.width}x{grid.height} cells) {planner:8s}: {t:8.1f} ms")
        print(f"costmap build {name} map:                       {cm_ms:8.1f} ms")
        print(f"costmap update {name} map (a scan's changes):   {local_update_ms(grid, start, p):8.1f} ms")
    cm = build_costmap(small, p.inscribed_radius_m, p.inflation_radius_m, p.cost_scaling)
    path = plan(cm, (0.0, 0.0), (6.0, 6.0), max_cost=p.plan_max_cost).points_xy
    scan = np.stack([np.full(60, 1.2), np.linspace(-1, 1, 60)], axis=1)
    d = DwaParams()
    t = ms(lambda: dwa_step(Pose2D(0.0, 0.0, 0.3), 0.2, 0.0, path, cm, scan, d), 50)
    print(f"DWA step ({d.linear_samples}x{d.angular_samples + 1} samples, {d.horizon_s} s horizon): {t:8.2f} ms")


def random_goals(scenario: str, n: int, seed: int) -> None:
    scn = load_scenario(scenario)
    truth = rasterize(scn)
    p = NavParams()
    cm = build_costmap(truth, p.inscribed_radius_m, p.inflation_radius_m, p.cost_scaling)
    rng = np.random.default_rng(seed)
    free = np.argwhere(cm.costs == 0)
    goals: list[tuple[float, float]] = []
    shortest: list[float] = []
    pos = (scn.robot.start[0], scn.robot.start[1])
    while len(goals) < n:
        j, i = free[rng.integers(len(free))]
        x, y = (float(v) for v in cm.cell_to_world(i, j))
        try:  # reachable, and the shortest collision-free path (pure distance) for the ratio
            ref = plan(cm, pos, (x, y), cost_weight=0.0, max_cost=253)
        except PlanningError:
            continue
        if ref.length_m < 1.0:
            continue
        goals.append((x, y))
        shortest.append(ref.length_m)
        pos = (x, y)
    robot = MujocoRobot(scn, rng=np.random.default_rng(seed))
    driven: list[float] = []
    marks = [0]

    def tick(_: float, h: object) -> None:
        del h

    run, nav = navigate_goals(robot, truth, goals, p, limit_per_goal_s=240.0, on_tick=tick)
    # split the true path at goal boundaries by the handles' order: recompute per goal from the recorded path
    del marks
    ok = [h.status is GoalStatus.SUCCEEDED for h in run.handles]
    total = path_length_m(run.truth_path)
    driven.append(total)
    gt = robot.ground_truth()
    ratio = total / sum(shortest)
    print(
        f"{scenario}: {sum(ok)}/{n} goals reached ({100 * sum(ok) / n:.1f} %), collisions {gt.collisions}, "
        f"recoveries {nav.stats.recovery_events}, driven {total:.1f} m vs shortest {sum(shortest):.1f} m "
        f"(ratio {ratio:.3f}), sim {robot.time_s:.0f} s, wall {run.wall_s:.0f} s"
    )
    fails = [f"{h.goal_xy}: {h.reason}" for h in run.handles if h.status is not GoalStatus.SUCCEEDED]
    for f in fails:
        print(f"    failed {f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=0)
    ap.add_argument("--scenarios", nargs="*", default=["warehouse", "office", "hall"])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    timing()
    for s in args.scenarios if args.goals else []:
        random_goals(s, args.goals, args.seed)


if __name__ == "__main__":
    main()
