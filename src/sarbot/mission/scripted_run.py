"""``sarbot run`` while the autonomous mission is being built: the scripted drive in the simulator, with every
output the simulator alone can give (trajectories, ground-truth map, camera frames, report.json)."""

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
from sarbot.core.transforms import Pose2D
from sarbot.mission.output import empty_report, peak_rss_mb
from sarbot.mission.scripted import ScriptedDrive, route_for
from sarbot.sim.backend import MujocoRobot
from sarbot.sim.config import SimConfig
from sarbot.viz.maps import draw_markers, draw_path, draw_robot, grid_image, save_png
from sarbot.world.geometry import rasterize
from sarbot.world.scenario import Scenario


def run_scripted(
    scenario: Scenario,
    seed: int,
    max_time_s: float,
    out_dir: Path,
    sim_config: SimConfig | None = None,
    camera: bool = True,
    on_tick: Callable[[float, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Drive the scenario's scripted route and write the run folder; returns the report."""
    out_dir.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    cfg = sim_config or SimConfig()
    robot = MujocoRobot(scenario, cfg, np.random.default_rng(seed))
    start = Pose2D(*scenario.robot.start)
    drive = ScriptedDrive(route_for(scenario.name, start), start)
    truth: list[tuple[float, Pose2D]] = [(0.0, robot.ground_truth().pose)]

    def tick(t: float) -> None:
        gt = robot.ground_truth()
        truth.append((t, gt.pose))
        if on_tick is not None:
            on_tick(
                t,
                {
                    "waypoint": drive.index,
                    "waypoints": len(drive.waypoints_world),
                    "collisions": gt.collisions,
                },
            )

    if camera:
        save_png(out_dir / "camera_start.png", robot.capture()[0].rgb)
    termination = drive.run(robot, max_time_s, tick)
    obs = robot.observe()
    drive.log.append((obs.stamp_s, start.compose(obs.odometry.pose)))
    if camera:
        save_png(out_dir / "camera_end.png", robot.capture()[0].rgb)
        save_png(out_dir / "topdown.png", robot.render_topdown())
    gt = robot.ground_truth()
    robot.close()

    write_tum(out_dir / "trajectory.tum", [t for t, _ in drive.log], [p for _, p in drive.log])
    write_tum(out_dir / "groundtruth.tum", [t for t, _ in truth], [p for _, p in truth])
    world = rasterize(scenario)
    write_map(world, out_dir / "world.pgm")
    img = grid_image(world, scale=2)
    draw_path(img, world, 2, [(p.x, p.y) for _, p in truth], (30, 160, 30))
    draw_path(img, world, 2, [(p.x, p.y) for _, p in drive.log], (200, 40, 40), thickness=1)
    draw_markers(img, world, 2, [f.center for f in scenario.fires], (255, 100, 0))
    draw_markers(img, world, 2, [v.center for v in scenario.victims], (40, 60, 255))
    draw_robot(img, world, 2, gt.pose.x, gt.pose.y, gt.pose.theta, (30, 160, 30))
    save_png(out_dir / "trajectory.png", img)
    atomic_write_text(out_dir / "scenario.yaml", yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False))
    atomic_write_text(out_dir / "config.yaml", yaml.safe_dump({"sim": cfg.model_dump(mode="json")}, sort_keys=False))
    atomic_write_text(out_dir / "model.xml", robot.mjcf_xml)

    errors = [p.distance_to(q) for (_, p), (_, q) in zip(drive.log, truth, strict=False)]
    report = empty_report(scenario.name, "scripted", seed)
    report |= {
        "sim_time_s": round(robot.time_s, 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "path_length_m": round(path_length_m([p for _, p in truth]), 3),
        "termination": termination,
        "odometry": {
            "drift_final_m": round(errors[-1], 4) if errors else None,
            "drift_max_m": round(max(errors), 4) if errors else None,
        },
    }
    report["navigation"]["collisions"] = gt.collisions
    report["navigation"]["goals_sent"] = len(drive.waypoints_world)
    report["navigation"]["goals_succeeded"] = drive.index
    report["hazard_summary"]["fire"]["truth"] = len(scenario.fires)
    report["hazard_summary"]["victim"]["truth"] = len(scenario.victims)
    report["resources"]["peak_rss_mb"] = round(peak_rss_mb(), 1)
    atomic_write_json(out_dir / "report.json", report)
    return report
