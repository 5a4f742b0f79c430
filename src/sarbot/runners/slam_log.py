"""SLAM on a recorded Carmen log: synthesize odometry (seeded), run :class:`SlamNode`, write the trajectory, the
map, the pose graph and ``metrics.json`` (relative pose error over consecutive keyframes, ATE after rigid
alignment, for SLAM and for the noisy odometry it started from)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.atomic import atomic_write_json
from sarbot.core.grid import write_map
from sarbot.core.messages import Odometry
from sarbot.core.trajectory import write_tum
from sarbot.slam.carmen import OdometryNoise, read_carmen, synthesize_odometry
from sarbot.slam.config import SlamConfig
from sarbot.slam.metrics import ate, rpe
from sarbot.slam.node import SlamNode
from sarbot.viz.maps import draw_path, grid_image, save_png

# Long-range SICK logs (50-80 m): match within 8 m, trust no-return beams for 5 m, and match the odometry model
# of the synthetic noise (carmen.OdometryNoise defaults).
CARMEN_CONFIG = SlamConfig(
    max_range_m=20.0,
    free_range_m=5.0,
    match_range_m=8.0,
    window_xy_m=0.3,
    window_theta_rad=0.25,
    keyframe_distance_m=0.25,
    keyframe_angle_rad=0.2,
    local_map_keyframes=20,
    match_points=180,
    min_match_points=40,  # 180-beam SICK scans at up to 8 m
    loop_min_points=40,
    odom_trans_frac=0.05,
    odom_rot_frac=0.05,
    odom_rot_per_m=0.01,
    odom_sigma_floor_xy_m=0.005,
    odom_sigma_floor_theta_rad=0.002,
    gyro_bias_memory_s=0.0,  # wheel odometry's heading (no gyro)
    loop_search_radius_m=3.0,
    loop_min_travel_m=10.0,
    loop_window_xy_m=1.5,
    loop_max_sigma_xy_m=0.3,  # SICK scans of large rooms at up to 8 m: looser closures still fix drift there
    loop_window_theta_rad=0.4,
    loop_every_keyframes=5,
    # wheel odometry: its heading errs with turning and distance, not at the constant rate of a gyro's bias
    heading_bias_estimation=False,
    manhattan_heading=False,  # kept as measured before the walls' heading (docs/slam.md)
)


def run_carmen(
    path: str | Path,
    out_dir: Path,
    seed: int = 1,
    config: SlamConfig | None = None,
    noise: OdometryNoise | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run SLAM on a Carmen log and write ``out_dir``; returns the metrics."""
    wall0 = time.perf_counter()
    log = read_carmen(path)
    noise = noise or OdometryNoise()
    odom = synthesize_odometry(log.poses, noise, np.random.default_rng(seed))
    slam = SlamNode(config or CARMEN_CONFIG, start=log.poses[0])
    index_of = {}
    for k, (scan, o) in enumerate(zip(log.scans, odom, strict=True)):
        slam.process(scan, Odometry(scan.stamp_s, o, 0.0, 0.0))
        index_of[scan.stamp_s] = k
        if on_progress is not None and (k % 50 == 0 or k == len(log.scans) - 1):
            on_progress(k + 1, len(log.scans))
    run_s = time.perf_counter() - wall0
    kf_idx = [index_of[kf.stamp_s] for kf in slam.keyframes]
    est = slam.keyframe_poses()
    ref = [log.poses[k] for k in kf_idx]
    odo = [odom[k] for k in kf_idx]
    t_slam, r_slam = rpe(est, ref)
    t_odo, r_odo = rpe(odo, ref)
    metrics: dict[str, Any] = {
        "log": Path(path).name,
        "seed": seed,
        "scans": len(log.scans),
        "malformed_lines": log.malformed_lines,
        "stamp_glitches": log.stamp_glitches,
        "keyframes": len(slam.keyframes),
        "loop_closures": slam.loop_closures,
        "rejected_closures": slam.rejected_closures,
        "mean_match_score": round(slam.mean_match_score, 4),
        "wall_time_s": round(run_s, 2),
        "odometry_noise": {"trans_frac": noise.trans_frac, "rot_frac": noise.rot_frac, "rot_per_m": noise.rot_per_m},
        "slam": {
            "rpe_trans_m": t_slam.as_dict(),
            "rpe_rot_deg": r_slam.as_dict(),
            "ate_aligned_m": ate(est, ref).as_dict(),
        },
        "odometry": {
            "rpe_trans_m": t_odo.as_dict(),
            "rpe_rot_deg": r_odo.as_dict(),
            "ate_aligned_m": ate(odo, ref).as_dict(),
        },
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    stamps = [kf.stamp_s for kf in slam.keyframes]
    write_tum(out_dir / "trajectory.tum", stamps, est)
    write_tum(out_dir / "reference.tum", stamps, ref)
    write_tum(out_dir / "odometry.tum", stamps, odo)
    grid = slam.map(fresh=True)
    write_map(grid, out_dir / "map.pgm")
    img = grid_image(grid, scale=1)
    draw_path(img, grid, 1, [(p.x, p.y) for p in ref], (40, 170, 40), 1)
    draw_path(img, grid, 1, [(p.x, p.y) for p in est], (220, 40, 40), 1)
    save_png(out_dir / "map.png", img)
    slam.graph.write_g2o(out_dir / "graph.g2o")
    atomic_write_json(out_dir / "metrics.json", metrics)
    return metrics
