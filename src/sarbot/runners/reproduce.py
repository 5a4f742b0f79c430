"""``sarbot reproduce``: the reference's experiments, sarbot beside the paper.

1. Exploration over N seeds in the warehouse (coverage curve, times to 75 %, path, duration), in columns:
   - *paper mode*: the reference's stack as the paper describes it: SLAM Toolbox's grid (beams without a return
     skipped, ``slam.no_return: ignore``), the reference's rules as written (the largest cluster's centroid, no
     guard), the constant 2 m range for localization;
   - *its rules on sarbot's map*: the same rules on sarbot's grid, whose beams without a return clear space;
   - *the nearest cluster cell*: the smallest change that makes the largest-frontier rule work (the cluster's cell
     nearest its centroid as the goal), on sarbot's map;
   - sarbot's own strategies, ``gain`` and ``tour``.
   ``first_maps.png`` shows the first map under both grid semantics, with its frontier and the rule's goal.
2. Localization error against the number of views (1..6), for the fire and a victim, in the reference's
   "paper mode" (constant 2 m range, mean fusion) and in sarbot's default (depth range, robust fusion).
3. Detection rate and victim pixel area against the viewing angle (-30..30 degrees).
Writes ``results.json``, ``table.md`` (each reference figure beside ours) and four PNG figures.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.perception.detectors import detect_victims
from sarbot.perception.fusion import HazardTracker
from sarbot.perception.node import PerceptionNode, PerceptionParams
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import load_scenario

REFERENCE: dict[str, dict[str, float]] = {
    "coverage": {"largest": 0.973, "nearest": 0.846, "random": 0.761},
    "time_to_75_s": {"largest": 138, "nearest": 198, "random": 318},
    "path_length_m": {"largest": 67.4, "nearest": 78.8, "random": 96.2},
    "mission_s": {"largest": 498},
    "fire_error_m": {"1 view": 0.190, "6 views": 0.115},
    "victim_error_m": {"1 view": 0.219, "6 views": 0.139},
    "victim_area_px": {"0 deg": 61847, "30 deg": 15342},
}
# (column, strategy) -> config overrides; the columns of table.md in this order
PAPER = {"slam": {"no_return": "ignore"}}
AS_WRITTEN = {"explore": {"strategy_options": {"min_goal_distance_m": 0.0}}}
RUNS: dict[tuple[str, str], dict[str, Any]] = {
    ("paper", "largest"): PAPER | AS_WRITTEN,
    ("paper", "nearest"): PAPER,
    ("paper", "random"): PAPER,
    ("sarbot_map", "largest"): AS_WRITTEN,
    ("sarbot_map", "nearest"): {},
    ("sarbot_map", "random"): {},
    ("cell", "largest"): {"explore": {"strategy_options": {"min_goal_distance_m": 0.0, "goal_at_cell": True}}},
    ("sarbot", "gain"): {},
    ("sarbot", "tour"): {},
}
COLUMNS = {
    "paper": "reference's stack here (paper mode)",
    "sarbot_map": "its rules on sarbot's map",
    "cell": "+ nearest cluster cell",
    "sarbot:gain": "sarbot (gain)",
    "sarbot:tour": "sarbot (tour)",
}
VIEW_PLAN = ((1.6, 0.0), (1.8, 0.6), (2.4, -0.8), (3.0, 1.0), (2.0, -0.4), (2.6, -1.0))
TARGETS: dict[str, tuple[tuple[float, float], float, float]] = {
    "fire": ((5.0, 3.0), 0.0, 12.0),
    "victim": ((-5.0, 5.0), 135.0, 22.0),
}


def _views(target: tuple[float, float], approach_deg: float, max_off_deg: float) -> list[Pose2D]:
    a = math.radians(approach_deg)
    return [
        Pose2D(target[0] - d * math.cos(a), target[1] - d * math.sin(a), a + math.radians(f * max_off_deg))
        for d, f in VIEW_PLAN
    ]


def view_experiment(robot: MujocoRobot) -> dict[str, dict[str, list[float | None]]]:
    """Fused error after 1..6 views, per kind, per mode."""
    out: dict[str, dict[str, list[float | None]]] = {}
    for mode, params, robust in (
        ("paper", PerceptionParams(range_source="constant", min_views=1), False),
        ("sarbot", PerceptionParams(min_views=1), True),
    ):
        node = PerceptionNode(params, robot.base_T_camera, pose2d_from_se3(robot.base_T_scan))
        for kind, (target, approach, off) in TARGETS.items():
            tracker = HazardTracker(gate_m=5.0, min_views=1, robust=robust)
            errs: list[float | None] = []
            for pose in _views(target, approach, off):
                robot.reset(pose)
                image, depth = robot.capture()
                events = [e for e in node.process(image, depth, pose, robot.observe().scan) if e.detection.kind == kind]
                if events:
                    tracker.add(events[0].estimate)
                hz = [h for h in tracker.hazards() if h.kind == kind]
                errs.append(math.hypot(hz[0].x_m - target[0], hz[0].y_m - target[1]) if hz else None)
            out.setdefault(mode, {})[kind] = errs
    return out


def angle_experiment(robot: MujocoRobot) -> dict[str, list[float]]:
    """Detection rate (over three distances) and victim pixel area (at 2 m) per viewing angle."""
    angles = list(range(-30, 31, 5))
    target, approach = TARGETS["victim"][0], math.radians(TARGETS["victim"][1])
    rate, area = [], []
    for ang in angles:
        hits, a2 = 0, 0.0
        for dist in (1.5, 2.0, 2.5):
            pose = Pose2D(
                target[0] - dist * math.cos(approach),
                target[1] - dist * math.sin(approach),
                approach + math.radians(ang),
            )
            robot.reset(pose)
            image, _ = robot.capture()
            dets = detect_victims(image.rgb)
            hits += bool(dets)
            if dist == 2.0:
                a2 = float(dets[0].area_px) if dets else 0.0
        rate.append(hits / 3.0)
        area.append(a2)
    return {"angle_deg": [float(a) for a in angles], "detection_rate": rate, "victim_area_px": area}


def reproduce(
    out_dir: Path,
    seeds: int,
    max_time_s: float,
    on_progress: Callable[[str], None] | None = None,
    jobs: int = 1,
    keep_missions: bool = True,
) -> dict[str, Any]:
    """Run the experiments and write ``table.md``, ``results.json`` and the figures into ``out_dir`` (each
    mission's run folder under ``out_dir/missions`` with ``keep_missions``, else in a temporary folder)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        return _reproduce(out_dir, seeds, max_time_s, on_progress, jobs, out_dir if keep_missions else Path(tmp))


def _reproduce(
    out_dir: Path,
    seeds: int,
    max_time_s: float,
    on_progress: Callable[[str], None] | None,
    jobs: int,
    missions_root: Path,
) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    say = on_progress or (lambda _: None)
    scn = load_scenario("warehouse")
    missions: dict[str, list[dict[str, Any]]] = {}
    curves: dict[str, list[list[tuple[float, float]]]] = {}
    # each column of the exploration table is a sweep spec (the reference's rules and sarbot's strategies take
    # different settings, so a column is one strategy's spec); all run on one pool, resumable
    from sarbot.runners.sweep import SweepSpec, plan, run_jobs

    planned = []
    for (column, strategy), overrides in RUNS.items():
        spec = SweepSpec(
            scenarios=["warehouse"],
            strategies=[strategy],
            seeds=list(range(1, seeds + 1)),
            configs={column: overrides},
            max_time_s=max_time_s,
        )
        planned += plan(spec, missions_root / "spec.yaml", missions_root / "missions")
    for o in run_jobs(planned, jobs):
        if o.report is None:
            raise RuntimeError(f"{o.job.out_dir}: the mission failed: {o.error}")
        key = f"{o.job.config}:{o.job.strategy}"
        missions.setdefault(key, []).append(o.report)
        lines = (o.job.out_dir / "coverage.csv").read_text().splitlines()[1:]
        curves.setdefault(key, []).append([(float(t), float(c)) for t, c in (ln.split(",") for ln in lines)])
        r = o.report
        cov, path, end = r["coverage"], r["path_length_m"], r["termination"]
        say(f"{key} seed {o.job.seed}: coverage {cov:.3f}, path {path:.1f} m, {end}")
    robot = MujocoRobot(scn, rng=np.random.default_rng(1))
    views = view_experiment(robot)
    say("localization vs views done")
    angles = angle_experiment(robot)
    say("detection vs angle done")
    robot.close()

    def mean(run: str, key: str) -> float | None:
        vals = [r[key] for r in missions.get(run, []) if r.get(key) is not None]
        return statistics.fmean(vals) if vals else None

    rows: list[tuple[str, float | None, list[float | None]]] = []
    for key, label in (
        ("coverage", "final coverage"),
        ("time_to_75_s", "time to 75 % (s)"),
        ("path_length_m", "path length (m)"),
        ("sim_time_s", "mission duration (s)"),
    ):
        ref_key = "mission_s" if key == "sim_time_s" else key
        for strategy in ("largest", "nearest", "random"):
            ref = REFERENCE[ref_key].get(strategy)
            if ref is None:
                continue
            cells = [mean(f"{c}:{strategy}", key) for c in ("paper", "sarbot_map", "cell")]
            rows.append((f"{label}, {strategy}", ref, [*cells, mean("sarbot:gain", key), mean("sarbot:tour", key)]))
    for kind in ("fire", "victim"):
        for n, label in ((0, "1 view"), (5, "6 views")):
            ref = REFERENCE[f"{kind}_error_m"][label]
            rows.append(
                (
                    f"{kind} error, {label} (m)",
                    ref,
                    [views["paper"][kind][n], None, None, views["sarbot"][kind][n], None],
                )
            )
    zero = angles["angle_deg"].index(0.0)
    for label, ref_key, k in (("head-on", "0 deg", zero), ("at 30 deg", "30 deg", -1)):
        area = angles["victim_area_px"][k]
        rows.append((f"victim area {label} (px)", REFERENCE["victim_area_px"][ref_key], [None, None, None, area, None]))

    def f(v: float | None) -> str:
        return "n/a" if v is None else (f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}")

    table = [
        "| figure | reference (paper) | " + " | ".join(COLUMNS.values()) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    table += [f"| {a} | {f(b)} | " + " | ".join(f(v) for v in c) + " |" for a, b, c in rows]
    text = (
        f"Warehouse, {seeds} seed(s) per run, no camera. Paper mode is the reference's stack as its paper describes "
        "it: SLAM Toolbox's grid (beams without a return skipped), the reference's rules as written, the constant "
        "2 m range for localization. 'Its rules on sarbot's map': the same rules on sarbot's grid, whose beams "
        "without a return clear space. '+ nearest cluster cell': the largest-frontier rule with the cluster's cell "
        "nearest its centroid as the goal (the smallest change that makes it work). sarbot's columns are its own "
        "strategies and localization (depth range).\n\n" + "\n".join(table) + "\n"
    )
    atomic_write_text(out_dir / "table.md", text)
    results = {
        "missions": {
            s: [
                {
                    k: r.get(k)
                    for k in (
                        "seed",
                        "coverage",
                        "time_to_75_s",
                        "time_to_90_s",
                        "time_to_99_s",
                        "path_length_m",
                        "sim_time_s",
                        "termination",
                    )
                }
                for r in rs
            ]
            for s, rs in missions.items()
        },
        "views": views,
        "angles": angles,
        "table": [[a, b, *c] for a, b, c in rows],
    }
    atomic_write_json(out_dir / "results.json", results)
    _figures(out_dir, curves, missions, views, angles)
    first_maps(out_dir / "first_maps.png")
    return results


def _figures(
    out: Path,
    curves: dict[str, list[list[tuple[float, float]]]],
    missions: dict[str, list[dict[str, Any]]],
    views: dict[str, dict[str, list[float | None]]],
    angles: dict[str, list[float]],
) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for strategy, runs in curves.items():
        for k, run in enumerate(runs):
            t, c = zip(*run, strict=True) if run else ((), ())
            ax.plot(t, c, color=f"C{list(curves).index(strategy)}", alpha=0.8, label=strategy if k == 0 else None)
    ax.set(xlabel="sim time (s)", ylabel="coverage", title="Coverage vs time (warehouse)")
    ax.legend()
    fig.savefig(out / "coverage_vs_time.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    names = list(missions)
    eff = [statistics.fmean(r["coverage"] / max(r["path_length_m"], 1e-6) for r in missions[s]) for s in names]
    ax.bar(names, eff)
    ax.set(ylabel="coverage per metre", title="Path efficiency")
    fig.savefig(out / "path_efficiency.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for mode, style in (("paper", "--"), ("sarbot", "-")):
        for kind in ("fire", "victim"):
            e = [np.nan if v is None else v for v in views[mode][kind]]
            ax.plot(range(1, len(e) + 1), e, style, marker="o", label=f"{kind}, {mode}")
    ax.set(xlabel="views fused", ylabel="position error (m)", title="Localization error vs views")
    ax.legend()
    fig.savefig(out / "error_vs_views.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(angles["angle_deg"], angles["detection_rate"], marker="o", label="detection rate")
    ax2 = ax.twinx()
    ax2.plot(angles["angle_deg"], angles["victim_area_px"], color="C1", marker="s", label="victim area (px)")
    ax.set(xlabel="viewing angle (deg)", ylabel="detection rate", title="Detection vs viewing angle")
    ax2.set_ylabel("area at 2 m (px)")
    fig.savefig(out / "detection_vs_angle.png", dpi=120, bbox_inches="tight")
    plt.close(fig)


def first_maps(path: Path, seed: int = 1) -> dict[str, dict[str, Any]]:
    """The warehouse's first scan mapped with both grid semantics (``slam.no_return``), each with its frontier,
    the largest cluster's centroid (the reference's goal) and the cluster's cell nearest it; drawn to ``path``.
    Returns per semantics: free and occupied cells, frontier cells, the centroid's distance from the robot."""
    from sarbot.explore.frontier import find_frontiers, to_world
    from sarbot.slam.grid_map import LogOddsMap

    robot = MujocoRobot(load_scenario("warehouse"), rng=np.random.default_rng(seed))
    scan = robot.observe().scan
    assert scan is not None
    mount = pose2d_from_se3(robot.base_T_scan)
    start = robot.ground_truth().pose  # the figure's frame (the stack's map frame starts here too)
    robot.close()
    sensor = start.compose(Pose2D(mount.x, mount.y, 0.0))
    angles = np.asarray(scan.angle_min_rad + scan.angle_increment_rad * np.arange(len(scan.ranges_m)), np.float64)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    out: dict[str, dict[str, Any]] = {}
    for ax, mode in zip(axes, ("ignore", "clear"), strict=True):
        m = LogOddsMap(0.05)
        m.integrate(sensor, angles, scan.ranges_m.astype(np.float64), 3.5, 3.5, mode)
        grid = m.to_grid()
        shade = np.where(grid.data == 0, 1.0, np.where(grid.data == 100, 0.0, 0.6))
        x0, y0 = grid.origin_x_m, grid.origin_y_m
        extent = (x0, x0 + grid.data.shape[1] * 0.05, y0, y0 + grid.data.shape[0] * 0.05)
        ax.imshow(shade, origin="lower", cmap="gray", vmin=0, vmax=1, extent=extent)
        found = find_frontiers(grid, 10)
        info: dict[str, Any] = {
            "free_cells": int((grid.data == 0).sum()),
            "occupied_cells": int((grid.data == 100).sum()),
            "frontier_clusters": len(found),
        }
        if found:
            c = found[0]
            wx, wy = zip(*(to_world(grid, float(i), float(j)) for i, j in c.cells_ij), strict=True)
            ax.scatter(wx, wy, s=1, color="C1", label=f"largest frontier ({c.size} cells)")
            gx, gy = to_world(grid, *c.centroid_ij)
            k = int(np.argmin((c.cells_ij[:, 0] - c.centroid_ij[0]) ** 2 + (c.cells_ij[:, 1] - c.centroid_ij[1]) ** 2))
            nx, ny = to_world(grid, float(c.cells_ij[k, 0]), float(c.cells_ij[k, 1]))
            ax.plot(gx, gy, "x", color="C3", ms=10, mew=2, label="its centroid (the reference's goal)")
            ax.plot(nx, ny, "o", color="C2", ms=8, label="its nearest cell")
            info["centroid_from_robot_m"] = round(math.hypot(gx - start.x, gy - start.y), 3)
        ax.plot(start.x, start.y, "^", color="C0", ms=9, label="robot")
        note = "no frontier: nothing within 3.5 m, nothing mapped" if not found else ""
        who = "SLAM Toolbox" if mode == "ignore" else "sarbot"
        ax.set(title=f"no_return: {mode} ({who})\n{note}", xlabel="x (m)", ylabel="y (m)")
        ax.set(xlim=(start.x - 4.5, start.x + 4.5), ylim=(start.y - 4.5, start.y + 4.5))
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=7)
        out[mode] = info
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
