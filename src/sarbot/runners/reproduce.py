"""``sarbot reproduce``: the reference's experiments, sarbot beside the paper.

1. Exploration: every strategy over N seeds in the warehouse (coverage curve, times to 75 %, path, duration).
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
from sarbot.mission.run import run_mission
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
    out_dir: Path, seeds: int, max_time_s: float, on_progress: Callable[[str], None] | None = None
) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    say = on_progress or (lambda _: None)
    scn = load_scenario("warehouse")
    missions: dict[str, list[dict[str, Any]]] = {}
    curves: dict[str, list[list[tuple[float, float]]]] = {}
    for strategy in ("gain", "tour", "largest", "nearest", "random"):
        for seed in range(1, seeds + 1):
            d = out_dir / "missions" / f"{strategy}-{seed}"
            r = run_mission(scn, strategy, seed, max_time_s, d, camera=False)
            missions.setdefault(strategy, []).append(r)
            cov = [
                (float(t), float(c))
                for t, c in (line.split(",") for line in (d / "coverage.csv").read_text().splitlines()[1:])
            ]
            curves.setdefault(strategy, []).append(cov)
            say(f"{strategy} seed {seed}: coverage {r['coverage']:.3f}, path {r['path_length_m']:.1f} m")
    robot = MujocoRobot(scn, rng=np.random.default_rng(1))
    views = view_experiment(robot)
    say("localization vs views done")
    angles = angle_experiment(robot)
    say("detection vs angle done")
    robot.close()

    def mean(strategy: str, key: str) -> float | None:
        vals = [r[key] for r in missions[strategy] if r.get(key) is not None]
        return statistics.fmean(vals) if vals else None

    rows = []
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
            rows.append((f"{label}, {strategy}", ref, mean(strategy, key), mean("gain", key), mean("tour", key)))
    for kind in ("fire", "victim"):
        for n, label in ((0, "1 view"), (5, "6 views")):
            ref = REFERENCE[f"{kind}_error_m"][label]
            rows.append((f"{kind} error, {label} (m)", ref, views["paper"][kind][n], views["sarbot"][kind][n], None))
    zero = angles["angle_deg"].index(0.0)
    rows.append(
        ("victim area head-on (px)", REFERENCE["victim_area_px"]["0 deg"], None, angles["victim_area_px"][zero], None)
    )
    rows.append(
        ("victim area at 30 deg (px)", REFERENCE["victim_area_px"]["30 deg"], None, angles["victim_area_px"][-1], None)
    )

    def f(v: float | None) -> str:
        return "n/a" if v is None else (f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}")

    table = [
        "| figure | reference (paper) | reference algorithm here | sarbot (gain, depth) | sarbot (tour) |",
        "|---|---|---|---|---|",
    ]
    table += [f"| {a} | {f(b)} | {f(c)} | {f(d)} | {f(e)} |" for a, b, c, d, e in rows]
    text = (
        f"Warehouse, {seeds} seed(s) per strategy; 'reference algorithm here' is the reference's strategy or "
        f"paper-mode localization run in sarbot.\n\n" + "\n".join(table) + "\n"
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
        "table": [list(r) for r in rows],
    }
    atomic_write_json(out_dir / "results.json", results)
    _figures(out_dir, curves, missions, views, angles)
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
