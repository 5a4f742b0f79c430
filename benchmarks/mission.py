"""Mission benchmark: wall time against sim time for a full warehouse mission with the camera and the
YOLO detector on, and without the camera; peak RSS; CPU seconds of each component per mission second.

Run: ``.venv/bin/python benchmarks/mission.py [--seed 1] [--scenario warehouse] [--modes yolo hsv none]``.
Each mission runs in its own process, so each peak RSS is its own. Targets: >= 10x real time with camera and
YOLO, >= 50x without camera, peak RSS <= 500 MB (reference: 883 MB; CPU shares SLAM 18 %, Nav2 12 %, detector 8 %).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from missions import mission  # benchmarks/ is on the path when this script runs

MODES = ("yolo", "hsv", "none")  # camera with YOLO, camera with the HSV fire rule, no camera


def machine_index_s(repeats: int = 3) -> float:
    """Seconds for a fixed single-thread workload (a pure-Python loop and small numpy calls, the mix a mission's
    stack is made of), best of ``repeats``: the development machine's speed has varied 1.6x from day to day
    (and within one), so a table's real-time factors compare only beside the index they were measured with."""
    import time

    import numpy as np

    a = np.linspace(0.0, 1.0, 200)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        total = 0.0
        for i in range(200_000):
            total += (i % 7) * 0.5
        for _ in range(20_000):
            total += float(np.hypot(a, a).min())
        best = min(best, time.perf_counter() - t0)
    return best


def run(mode: str, scenario: str, seed: int, max_time: float, work: Path) -> dict[str, Any]:
    cfg = work / f"{mode}.yaml"
    cfg.write_text(f"perception:\n  fire_detector: {'yolo' if mode == 'yolo' else 'hsv'}\n")
    extra = ["--config", str(cfg), *(["--no-camera"] if mode == "none" else [])]
    return mission(scenario, seed, work / mode, max_time, extra)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-time", type=float, default=900.0)
    ap.add_argument("--modes", nargs="+", default=["yolo", "none"], choices=MODES)
    args = ap.parse_args()
    index_before = machine_index_s()
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for mode in args.modes:
            r = run(mode, args.scenario, args.seed, args.max_time, Path(tmp))
            rows.append((mode, r))
    index_after = machine_index_s()
    print(
        f"machine index (benchmarks/mission.py's fixed workload, lower is faster): {index_before:.3f} s before, "
        f"{index_after:.3f} s after the missions"
    )
    print(
        "| camera / detector | sim (s) | wall (s) | x real time | peak RSS (MB) | frames | "
        "CPU per mission s: sim, SLAM, nav, explore, perception |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for mode, r in rows:
        sim, wall = float(r["sim_time_s"]), float(r["wall_time_s"])  # type: ignore[arg-type]
        cpu = r["resources"]["cpu_s"]  # type: ignore[index]
        shares = ", ".join(f"{100 * cpu[k] / sim:.1f} %" for k in ("sim", "slam", "nav", "explore", "perception"))
        frames = r.get("perception", {}).get("frames", 0)  # type: ignore[union-attr]
        label = {"yolo": "RGB-D + YOLO", "hsv": "RGB-D + HSV", "none": "none"}[mode]
        print(
            f"| {label} | {sim:.0f} | {wall:.1f} | {sim / wall:.1f}x | "
            f"{r['resources']['peak_rss_mb']} | {frames} | {shares} |"
        )  # type: ignore[index]
        hs = r["hazard_summary"]
        print(
            f"|   hazards | fire {hs['fire']['found']}/{hs['fire']['truth']} ({hs['fire']['mean_error_m']} m), "  # type: ignore[index]
            f"victim {hs['victim']['found']}/{hs['victim']['truth']} ({hs['victim']['mean_error_m']} m), "  # type: ignore[index]
            f"false {hs['false_reports']}, coverage {r['coverage']} | | | | | |"
        )  # type: ignore[index]


if __name__ == "__main__":
    main()
