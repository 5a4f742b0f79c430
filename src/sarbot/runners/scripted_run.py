"""``sarbot run`` while the autonomous mission is being built: the scripted drive in the simulator, localised by
SLAM (the route is followed on the SLAM pose), with the mission outputs that need no explorer: SLAM map,
trajectories, coverage curve, camera frames and report.json."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.atomic import atomic_write_text
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.mission.metrics import CoverageMeter
from sarbot.mission.report import write_outputs
from sarbot.runners.scripted import ScriptedDrive, route_for
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import SimConfig
from sarbot.slam.config import SlamConfig
from sarbot.slam.node import SlamNode
from sarbot.viz.maps import save_png
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import Scenario

CONTROL_PERIOD_S = 0.1


def run_scripted(
    scenario: Scenario,
    seed: int,
    max_time_s: float,
    out_dir: Path,
    sim_config: SimConfig | None = None,
    slam_config: SlamConfig | None = None,
    camera: bool = True,
    on_tick: Callable[[float, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Drive the scenario's scripted route and write the run folder; returns the report."""
    out_dir.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    cpu: dict[str, float] = {"sim": 0.0, "slam": 0.0, "nav": 0.0, "explore": 0.0, "perception": 0.0}
    cfg = sim_config or SimConfig()
    robot = MujocoRobot(scenario, cfg, np.random.default_rng(seed))
    start = Pose2D(*scenario.robot.start)
    slam = SlamNode(slam_config, base_T_scan=pose2d_from_se3(robot.base_T_scan), start=start)
    drive = ScriptedDrive(route_for(scenario.name, start), start)
    truth_grid = rasterize(scenario)
    meter = CoverageMeter(truth_grid, start)
    coverage: list[tuple[float, float]] = []
    est_log: list[tuple[float, Pose2D]] = []
    truth_log: list[tuple[float, Pose2D]] = []
    last_scan = -1.0
    next_sample = 0.0

    if camera:
        save_png(out_dir / "camera_start.png", robot.capture()[0].rgb)
    termination = "time_limit"
    while robot.time_s < max_time_s - 1e-9:
        obs = robot.observe()
        if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last_scan:
            last_scan = obs.scan.stamp_s
            t0 = time.process_time()
            slam.process(obs.scan, obs.scan_odometry)
            cpu["slam"] += time.process_time() - t0
            est_log.append((obs.scan.stamp_s, slam.pose))
            truth_log.append((obs.scan.stamp_s, robot.ground_truth().pose))
        if robot.time_s >= next_sample - 1e-9:
            t0 = time.process_time()
            coverage.append((round(robot.time_s, 3), meter.measure(slam.map())))
            cpu["slam"] += time.process_time() - t0
            next_sample += 1.0
        # the odometry since the last scan, on top of the SLAM pose at that scan
        cmd = drive.step(
            slam.pose.compose(obs.scan_odometry.pose.between(obs.odometry.pose))
            if obs.scan_odometry is not None
            else slam.pose
        )
        robot.command(cmd)
        if drive.done:
            termination = "route_complete"
            break
        t0 = time.process_time()
        robot.advance(CONTROL_PERIOD_S)
        cpu["sim"] += time.process_time() - t0
        if on_tick is not None:
            gt = robot.ground_truth()
            on_tick(
                robot.time_s,
                {
                    "waypoint": drive.index,
                    "waypoints": len(drive.waypoints_world),
                    "collisions": gt.collisions,
                    "coverage": coverage[-1][1] if coverage else 0.0,
                },
            )
    coverage.append((round(robot.time_s, 3), meter.measure(slam.map())))
    if camera:
        save_png(out_dir / "camera_end.png", robot.capture()[0].rgb)
        save_png(out_dir / "topdown.png", robot.render_topdown())
    gt = robot.ground_truth()
    robot.close()

    report = write_outputs(
        out_dir,
        scenario,
        "scripted",
        seed,
        {"sim": cfg.model_dump(mode="json"), "slam": slam.config.model_dump(mode="json")},
        slam.map(fresh=True),
        slam,
        est_log,
        truth_log,
        coverage,
        termination,
        robot.time_s,
        time.perf_counter() - wall0,
        cpu,
        {"goals_sent": len(drive.waypoints_world), "goals_succeeded": drive.index, "collisions": gt.collisions},
    )
    atomic_write_text(out_dir / "model.xml", robot.mjcf_xml)
    return report
