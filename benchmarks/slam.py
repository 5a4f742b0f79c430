"""SLAM benchmark: per-keyframe cost of scan matching, graph update and map update; wall time of whole
Carmen logs; accuracy on the real logs (synthetic odometry noise, seeded) and on the simulated warehouse loop.

Run: ``.venv/bin/python benchmarks/slam.py [--logs intel freiburg-079] [--no-sim] [--seed 1]``.
Targets: Freiburg 079 (4,791 scans) under 60 s on 2 cores; RPE <= 0.03 m and <= 1 degree; sim loop ATE
<= 2 cm mean, <= 5 cm max.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.messages import Odometry
from sarbot.core.trajectory import path_length_m
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.runners.scripted import ScriptedDrive
from sarbot.runners.slam_log import CARMEN_CONFIG
from sarbot.sim.backend import MujocoRobot
from sarbot.slam import node as node_module
from sarbot.slam.carmen import OdometryNoise, read_carmen, synthesize_odometry
from sarbot.slam.metrics import ate, rpe
from sarbot.slam.node import SlamNode
from sarbot.world.scenario import load_scenario

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "carmen"
WAREHOUSE_LOOP = [(6.3, 0.0), (6.3, 6.0), (-6.0, 6.0), (-6.0, -6.3), (6.3, -6.3), (6.3, 0.0), (6.3, 6.0)]


class Timers:
    """Wraps callables to accumulate their wall time by name."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[name] += time.perf_counter() - t0
                self.calls[name] += 1

        return timed


def instrument(slam: SlamNode, timers: Timers) -> None:
    node_module.match = timers.wrap("scan matching (local + loop)", node_module.match)  # type: ignore[assignment]
    node_module.likelihood_field = timers.wrap("likelihood field", node_module.likelihood_field)  # type: ignore
    slam.graph.optimize = timers.wrap("graph update (iSAM2)", slam.graph.optimize)  # type: ignore[method-assign]
    slam._integrate = timers.wrap("map update", slam._integrate)  # type: ignore[method-assign]


def report_timers(timers: Timers, keyframes: int) -> None:
    for name, total in timers.total.items():
        print(f"    {name:32s} {1e3 * total / max(keyframes, 1):7.2f} ms per keyframe  ({timers.calls[name]} calls)")


def run_log(name: str, seed: int) -> None:
    path = DATA / f"{name}-corrected.log.gz"
    if not path.exists():
        print(f"{name}: skipped, {path} not found (../shared/data/carmen)")
        return
    log = read_carmen(path)
    odom = synthesize_odometry(log.poses, OdometryNoise(), np.random.default_rng(seed))
    slam = SlamNode(CARMEN_CONFIG, start=log.poses[0])
    timers = Timers()
    saved = (node_module.match, node_module.likelihood_field)
    instrument(slam, timers)
    index = {}
    t0 = time.perf_counter()
    for k, (scan, o) in enumerate(zip(log.scans, odom, strict=True)):
        slam.process(scan, Odometry(scan.stamp_s, o, 0.0, 0.0))
        index[scan.stamp_s] = k
    grid = slam.map()
    wall = time.perf_counter() - t0
    node_module.match, node_module.likelihood_field = saved
    idx = [index[kf.stamp_s] for kf in slam.keyframes]
    est, ref, odo = slam.keyframe_poses(), [log.poses[k] for k in idx], [odom[k] for k in idx]
    (ts, rs), (to, ro) = rpe(est, ref), rpe(odo, ref)
    print(
        f"{name}: {len(log.scans)} scans, {len(slam.keyframes)} keyframes, {slam.loop_closures} loop closures, "
        f"wall {wall:.1f} s ({1e3 * wall / len(log.scans):.1f} ms per scan), map {grid.width}x{grid.height}"
    )
    print(
        f"    SLAM      RPE {ts.mean:.4f} +- {ts.std:.4f} m, {rs.mean:.3f} +- {rs.std:.3f} deg; "
        f"ATE aligned {ate(est, ref).mean:.3f} m (max {ate(est, ref).max:.3f})"
    )
    print(
        f"    odometry  RPE {to.mean:.4f} +- {to.std:.4f} m, {ro.mean:.3f} +- {ro.std:.3f} deg; "
        f"ATE aligned {ate(odo, ref).mean:.3f} m (max {ate(odo, ref).max:.3f})"
    )
    report_timers(timers, len(slam.keyframes))


def run_sim(seed: int) -> None:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(seed))
    slam = SlamNode(base_T_scan=pose2d_from_se3(robot.base_T_scan))
    drive = ScriptedDrive(WAREHOUSE_LOOP, Pose2D(*scn.robot.start))
    truth: dict[float, Pose2D] = {}
    online: list[float] = []
    odo_err: list[float] = []
    last = [-1.0]
    slam_s = [0.0]

    def tick(_: float) -> None:
        obs = robot.observe()
        if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last[0]:
            last[0] = obs.scan.stamp_s
            t0 = time.perf_counter()
            pose = slam.process(obs.scan, obs.scan_odometry)
            slam_s[0] += time.perf_counter() - t0
            gt = robot.ground_truth().pose
            truth[obs.scan.stamp_s] = gt
            online.append(pose.distance_to(gt))
            odo_err.append(obs.scan_odometry.pose.distance_to(gt))

    termination = drive.run(robot, 900.0, tick)
    final = [p.distance_to(truth[kf.stamp_s]) for p, kf in zip(slam.keyframe_poses(), slam.keyframes, strict=True)]
    path = path_length_m(list(truth.values()))
    print(
        f"sim warehouse loop (seed {seed}, {termination}, {robot.time_s:.0f} s sim, {path:.1f} m): "
        f"{slam.scans_processed} scans, {len(slam.keyframes)} keyframes, {slam.loop_closures} loop closures, "
        f"SLAM {1e3 * slam_s[0] / slam.scans_processed:.2f} ms per scan"
    )
    print(f"    final trajectory error  mean {np.mean(final):.4f} m, max {np.max(final):.4f} m  (target 0.02 / 0.05)")
    print(f"    online pose error       mean {np.mean(online):.4f} m, max {np.max(online):.4f} m")
    print(f"    wheel odometry error    mean {np.mean(odo_err):.4f} m, max {np.max(odo_err):.4f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", nargs="*", default=["intel", "freiburg-079"])
    ap.add_argument("--no-sim", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    if not args.no_sim:
        run_sim(args.seed)
    for name in args.logs:
        run_log(name, args.seed)


if __name__ == "__main__":
    main()
