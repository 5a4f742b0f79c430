"""``sarbot run`` while the autonomous mission is being built: the scripted drive in the simulator, localised by
SLAM (the route is followed on the SLAM pose), with the mission outputs that need no explorer: SLAM map,
trajectories, coverage curve, camera frames and report.json."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.grid import write_map
from sarbot.core.trajectory import path_length_m, write_tum
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.mission.metrics import CoverageMeter, pose_errors, time_to
from sarbot.mission.output import empty_report, peak_rss_mb
from sarbot.mission.scripted import ScriptedDrive, route_for
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import SimConfig
from sarbot.slam.config import SlamConfig
from sarbot.slam.node import SlamNode
from sarbot.viz.maps import draw_markers, draw_path, draw_robot, grid_image, save_png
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

    # outputs
    grid = slam.map()
    write_map(grid, out_dir / "map.pgm")
    write_tum(out_dir / "trajectory.tum", [t for t, _ in est_log], [p for _, p in est_log])
    write_tum(out_dir / "groundtruth.tum", [t for t, _ in truth_log], [p for _, p in truth_log])
    atomic_write_text(
        out_dir / "coverage.csv", "time_s,coverage\n" + "".join(f"{t:.1f},{c:.5f}\n" for t, c in coverage)
    )
    img = grid_image(grid, scale=2)
    draw_path(img, grid, 2, [(p.x, p.y) for _, p in truth_log], (30, 160, 30))
    draw_path(img, grid, 2, [(p.x, p.y) for _, p in est_log], (200, 40, 40), thickness=1)
    draw_markers(img, grid, 2, [f.center for f in scenario.fires], (255, 100, 0))
    draw_markers(img, grid, 2, [v.center for v in scenario.victims], (40, 60, 255))
    draw_robot(img, grid, 2, gt.pose.x, gt.pose.y, gt.pose.theta, (30, 160, 30))
    save_png(out_dir / "map.png", img)
    atomic_write_text(out_dir / "scenario.yaml", yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False))
    resolved = {"sim": cfg.model_dump(mode="json"), "slam": slam.config.model_dump(mode="json")}
    atomic_write_text(out_dir / "config.yaml", yaml.safe_dump(resolved, sort_keys=False))
    atomic_write_text(out_dir / "model.xml", robot.mjcf_xml)

    # report
    stamp_truth = dict(truth_log)
    kf_err = pose_errors(slam.keyframe_poses(), [stamp_truth[kf.stamp_s] for kf in slam.keyframes])
    online_err = pose_errors([p for _, p in est_log], [p for _, p in truth_log])
    report = empty_report(scenario.name, "scripted", seed)
    report |= {
        "sim_time_s": round(robot.time_s, 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "coverage": round(coverage[-1][1], 5),
        "time_to_75_s": time_to(coverage, 0.75),
        "time_to_90_s": time_to(coverage, 0.90),
        "time_to_99_s": time_to(coverage, 0.99),
        "path_length_m": round(path_length_m([p for _, p in truth_log]), 3),
        "termination": termination,
    }
    report["slam"] = {
        "ate_mean_m": round(float(kf_err.mean()), 4),
        "ate_max_m": round(float(kf_err.max()), 4),
        "loop_closures": slam.loop_closures,
        "online_ate_mean_m": round(float(online_err.mean()), 4),
        "online_ate_max_m": round(float(online_err.max()), 4),
        "keyframes": len(slam.keyframes),
        "scans_processed": slam.scans_processed,
        "mean_match_score": round(slam.mean_match_score, 4),
    }
    report["navigation"] |= {
        "goals_sent": len(drive.waypoints_world),
        "goals_succeeded": drive.index,
        "collisions": gt.collisions,
    }
    report["hazard_summary"]["fire"]["truth"] = len(scenario.fires)
    report["hazard_summary"]["victim"]["truth"] = len(scenario.victims)
    report["resources"] = {"peak_rss_mb": round(peak_rss_mb(), 1), "cpu_s": {k: round(v, 3) for k, v in cpu.items()}}
    atomic_write_json(out_dir / "report.json", report)
    return report
