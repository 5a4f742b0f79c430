"""Writing a mission's output folder (DESIGN.md section 3): report.json, map PGM/YAML/PNG with trajectory and
hazards, TUM trajectories, coverage.csv, the resolved config and scenario. Every file is written atomically."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.grid import OccupancyGrid, write_map
from sarbot.core.trajectory import path_length_m, write_tum
from sarbot.core.transforms import Pose2D
from sarbot.mission.metrics import pose_errors, time_to
from sarbot.mission.output import empty_report, peak_rss_mb
from sarbot.slam.node import SlamNode
from sarbot.viz.maps import draw_markers, draw_path, draw_robot, grid_image, save_png
from sarbot.world.scenario import Scenario, scenario_yaml


def keyframe_errors(slam: SlamNode, truth: list[tuple[float, Pose2D]]) -> np.ndarray:
    """Position error (m) of each optimised keyframe against the truth at its stamp (none without a truth)."""
    stamp_truth = dict(truth)
    kf = [
        (p, stamp_truth[k.stamp_s])
        for p, k in zip(slam.keyframe_poses(), slam.keyframes, strict=True)
        if k.stamp_s in stamp_truth
    ]
    return pose_errors([a for a, _ in kf], [b for _, b in kf])


def slam_figures(
    slam: SlamNode, estimate: list[tuple[float, Pose2D]], truth: list[tuple[float, Pose2D]]
) -> dict[str, Any]:
    """The report's SLAM figures: keyframe and online position errors against the truth (None without one)."""
    kf_err = keyframe_errors(slam, truth)
    online = pose_errors([p for _, p in estimate], [p for _, p in truth]) if truth else np.zeros(0)
    return {
        "ate_mean_m": round(float(kf_err.mean()), 4) if len(kf_err) else None,
        "ate_max_m": round(float(kf_err.max()), 4) if len(kf_err) else None,
        "loop_closures": slam.loop_closures,
        "online_ate_mean_m": round(float(online.mean()), 4) if len(online) else None,
        "online_ate_max_m": round(float(online.max()), 4) if len(online) else None,
        "keyframes": len(slam.keyframes),
        "scans_processed": slam.scans_processed,
        "mean_match_score": round(slam.mean_match_score, 4),
        "heading_bias_dps": round(math.degrees(slam.heading_bias.bias_radps), 5),
        "wall_heading_measurements": slam.walls.measurements,
    }


def write_outputs(
    out_dir: Path,
    scenario: Scenario,
    strategy: str,
    seed: int,
    config: dict[str, Any],
    grid: OccupancyGrid,
    slam: SlamNode,
    estimate: list[tuple[float, Pose2D]],
    truth: list[tuple[float, Pose2D]],
    coverage: list[tuple[float, float]],
    termination: str,
    sim_time_s: float,
    wall_time_s: float,
    cpu_s: dict[str, float],
    navigation: dict[str, Any],
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    write_map(grid, out_dir / "map.pgm")
    write_tum(out_dir / "trajectory.tum", [t for t, _ in estimate], [p for _, p in estimate])
    if truth:  # a backend without ground truth (a real robot) has none
        write_tum(out_dir / "groundtruth.tum", [t for t, _ in truth], [p for _, p in truth])
    atomic_write_text(
        out_dir / "coverage.csv", "time_s,coverage\n" + "".join(f"{t:.1f},{c:.5f}\n" for t, c in coverage)
    )
    img = grid_image(grid, scale=2)
    draw_path(img, grid, 2, [(p.x, p.y) for _, p in truth], (30, 160, 30))
    draw_path(img, grid, 2, [(p.x, p.y) for _, p in estimate], (200, 40, 40), thickness=1)
    draw_markers(img, grid, 2, [f.center for f in scenario.fires], (255, 100, 0))
    draw_markers(img, grid, 2, [v.center for v in scenario.victims], (40, 60, 255))
    draw_markers(img, grid, 2, [sm.center for sm in scenario.smoke], (140, 140, 140))
    if truth:
        last = truth[-1][1]
        draw_robot(img, grid, 2, last.x, last.y, last.theta, (30, 160, 30))
    hazards = (extra or {}).get("hazards", [])
    draw_markers(
        img,
        grid,
        2,
        [(h["x"], h["y"]) for h in hazards],
        (255, 0, 255),
        radius_px=4,
        labels=[h["kind"][0].upper() for h in hazards],
    )
    save_png(out_dir / "map.png", img)
    atomic_write_text(out_dir / "scenario.yaml", scenario_yaml(scenario))
    atomic_write_text(out_dir / "config.yaml", yaml.safe_dump(config, sort_keys=False))

    report = empty_report(scenario.name, strategy, seed)
    report |= {
        "sim_time_s": round(sim_time_s, 3),
        "wall_time_s": round(wall_time_s, 3),
        "coverage": round(coverage[-1][1], 5) if coverage else 0.0,
        "time_to_75_s": time_to(coverage, 0.75),
        "time_to_90_s": time_to(coverage, 0.90),
        "time_to_99_s": time_to(coverage, 0.99),
        "path_length_m": round(path_length_m([p for _, p in truth]), 3) if truth else None,
        "termination": termination,
    }
    report["slam"] = slam_figures(slam, estimate, truth)
    report["navigation"] |= navigation
    report["hazard_summary"]["fire"]["truth"] = len(scenario.fires)
    report["hazard_summary"]["victim"]["truth"] = len(scenario.victims)
    report["hazard_summary"]["smoke"]["truth"] = len(scenario.smoke)
    report["resources"] = {"peak_rss_mb": round(peak_rss_mb(), 1), "cpu_s": {k: round(v, 3) for k, v in cpu_s.items()}}
    report |= extra or {}
    atomic_write_json(out_dir / "report.json", report)
    return report
