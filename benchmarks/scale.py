"""Scale benchmark: the cost of a mission as the building grows, without camera.

Run: ``.venv/bin/python benchmarks/scale.py [--sizes 16 32 48 64] [--layout offices] [--seed 1] [--figure F.png]``.
Each size S writes the building ``sarbot make-scenario --size S S --layout L --seed N`` and runs the default mission
in it without camera, in its own process. Prints, per size: floor area, mission (sim) time, wall time, real-time
factor, CPU seconds per sim second of each component (sim, SLAM, nav, explore), peak RSS, coverage, SLAM error,
hazards. Targets: the 40 x 40 m class at >= 15x real time, 64 x 64 m at >= 10x; the CPU per sim second grows at
most 1.5x from 16 to 64 m sides; coverage >= 99 %, SLAM <= 2 cm at every size (hazards need the camera: the
acceptance runs, not this benchmark). ``--keep DIR`` keeps the missions and resumes; ``--config F.yaml``
overrides settings in every mission.

``--kernels``: instead of missions, one second of exploration's work on maps of each size (the building's truth,
its western half known, a robot at the frontier that then sees 3.5 m further): the frontier update
(``FrontierTracker``) against ``find_frontiers`` over the whole map, the gain at the frontier's cells
(``DiscGain``) against an FFT convolution of the whole map, and the gain strategy's whole choice (path-cost windows
included), best of 5, in ms. Work that follows what changed stays flat as the map grows.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from missions import mission  # benchmarks/ is on the path when this script runs
from sarbot.core.atomic import atomic_write_text
from sarbot.world.generate import random_building
from sarbot.world.scenario import scenario_yaml

COMPONENTS = ("sim", "slam", "nav", "explore")


def run_size(size: float, layout: str, seed: int, work: Path, config: Path | None = None) -> dict[str, Any]:
    f = work / f"{layout}{size:g}.yaml"
    done = work / f.stem / "report.json"
    if done.is_file():  # a kept folder: the mission ran already
        data: dict[str, Any] = json.loads(done.read_text())
        return data
    scn = random_building(np.random.default_rng(seed), f.stem, layout, (size, size))
    atomic_write_text(f, scenario_yaml(scn, f"sarbot make-scenario --size {size:g} {size:g} --layout {layout}"))
    max_time = min(20000.0, 900.0 * (size / 16.0) ** 2)
    extra = ["--no-camera"] + (["--config", str(config)] if config is not None else [])
    return mission(str(f), seed, work / f.stem, max_time, extra)


def row(size: float, r: dict[str, Any]) -> str:
    sim, wall = float(r["sim_time_s"]), float(r["wall_time_s"])
    cpu = r["resources"]["cpu_s"]
    per = " / ".join(f"{cpu[k] / sim:.3f}" for k in COMPONENTS)
    hs = r["hazard_summary"]
    found = hs["fire"]["found"] + hs["victim"]["found"]
    truth = hs["fire"]["truth"] + hs["victim"]["truth"]
    return (
        f"| {size:g} x {size:g} | {size * size:.0f} | {sim:.0f} | {wall:.0f} | {sim / wall:.1f}x | "
        f"{sum(cpu[k] for k in COMPONENTS) / sim:.3f} ({per}) | {r['resources']['peak_rss_mb']:.0f} | "
        f"{r['coverage']:.4f} | {100 * r['slam']['ate_mean_m']:.1f} | {found} / {truth} | "
        f"{r['termination']} |"
    )


def figure(path: Path, rows: list[tuple[float, dict[str, Any]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sarbot.viz.maps import save_figure

    area = [s * s for s, _ in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    bottom = np.zeros(len(rows))
    for k in COMPONENTS:
        v = np.array([r["resources"]["cpu_s"][k] / r["sim_time_s"] for _, r in rows])
        ax.bar([str(int(a)) for a in area], v, bottom=bottom, label=k)
        bottom += v
    ax.set_xlabel("floor area (m^2)")
    ax.set_ylabel("CPU s per sim s")
    ax.set_title("mission cost against building size (no camera)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def kernel_row(size: float, layout: str, seed: int) -> None:
    """One size's row of ``--kernels``."""
    import time

    from scipy import signal

    from sarbot.core.grid import FREE, UNKNOWN, OccupancyGrid
    from sarbot.core.transforms import Pose2D
    from sarbot.explore.frontier import FrontierTracker, find_frontiers
    from sarbot.explore.gain_map import DiscGain
    from sarbot.explore.strategies import Context, make_strategy
    from sarbot.nav.costmap import CostmapUpdater
    from sarbot.world.geometry import rasterize

    def best_ms(f: Any, repeats: int = 5) -> float:
        out = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f()
            out.append(time.perf_counter() - t0)
        return 1000.0 * min(out)

    scn = random_building(np.random.default_rng(seed), f"{layout}{size:g}", layout, (size, size))
    truth = rasterize(scn)
    res = truth.resolution_m
    h, w = truth.data.shape
    cut = w // 2
    before = truth.data.copy()
    before[:, cut:] = UNKNOWN
    free = np.argwhere(truth.data[:, cut - 20 : cut - 10] == FREE)
    j, i = free[len(free) // 2]
    i += cut - 20
    jj, ii = np.mgrid[0:h, 0:w]
    seen = (jj - j) ** 2 + (ii - i - 6) ** 2 <= (3.5 / res) ** 2  # a second later, 0.3 m on, it sees further
    after = before.copy()
    after[seen] = truth.data[seen]
    grids = [OccupancyGrid(d, res, truth.origin_x_m, truth.origin_y_m) for d in (before, after)]
    tracker = FrontierTracker(4, 5)

    def update() -> None:
        tracker.find(grids[0])
        tracker.find(grids[1])

    t_update = best_ms(update) - best_ms(lambda: tracker.find(grids[0]))  # the second map's update alone
    t_whole = best_ms(lambda: find_frontiers(grids[1], 4, 5))
    cells = np.concatenate([c.cells_ij for c in find_frontiers(grids[1], 4, 5)])
    unknown = (after == UNKNOWN).astype(np.float32)
    r = round(3.5 * 0.8 / res)
    disc = ((np.mgrid[-r : r + 1, -r : r + 1] ** 2).sum(axis=0) <= r * r).astype(np.float32)
    t_gain = best_ms(lambda: DiscGain.of(unknown, r, res * res).at(cells))
    t_fft = best_ms(lambda: signal.fftconvolve(unknown, disc, mode="same"), 2)
    costmaps = CostmapUpdater(0.23, 0.8, 4.0)
    cm = costmaps.build(grids[1])
    pose = Pose2D(*grids[1].cell_to_world(i + 6, j), 0.0)
    strategy = make_strategy("gain")
    strategy.choose(Context(grids[0], cm, pose, 0.0, np.random.default_rng(0), 3.5))

    def choose() -> None:
        strategy.choose(Context(grids[1], cm, pose, 0.0, np.random.default_rng(0), 3.5))

    t_choose = best_ms(choose)
    print(
        f"| {size:g} x {size:g} | {h * w:,} | {max(t_update, 0.0):.1f} / {t_whole:.1f} | {t_gain:.1f} / "
        f"{t_fft:.1f} | {t_choose:.1f} |",
        flush=True,
    )


def kernels(sizes: list[float], layout: str, seed: int) -> None:
    print(
        "| building (m) | map cells | frontier update / whole (ms) | gain at frontier cells / FFT of the map (ms) | "
        "gain strategy's choice (ms) |"
    )
    print("| --- | --- | --- | --- | --- |")
    for size in sizes:
        kernel_row(size, layout, seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[16.0, 32.0, 48.0, 64.0])
    ap.add_argument("--layout", default="offices", choices=["offices", "hall", "rubble"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--figure", type=Path, default=None, help="write the cost-against-area figure here")
    ap.add_argument("--keep", type=Path, default=None, help="keep the missions here (running again resumes)")
    ap.add_argument("--kernels", action="store_true", help="exploration's work per second on maps of each size")
    ap.add_argument("--config", type=Path, default=None, help="a sarbot run --config file for every mission")
    args = ap.parse_args()
    if args.kernels:
        kernels(args.sizes, args.layout, args.seed)
        return
    print(
        "| building (m) | area (m^2) | mission (s) | wall (s) | x real time | CPU per sim s (sim / SLAM / nav / "
        "explore) | peak RSS (MB) | coverage | SLAM (cm) | hazards found (no camera: none) | end |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        for size in args.sizes:
            r = run_size(size, args.layout, args.seed, work, args.config)
            rows.append((size, r))
            print(row(size, r), flush=True)
    if len(rows) >= 2:
        first, last = rows[0][1], rows[-1][1]

        def cost(r: dict[str, Any]) -> float:
            return sum(r["resources"]["cpu_s"][k] for k in COMPONENTS) / float(r["sim_time_s"])

        print(f"CPU per sim second grows {cost(last) / cost(first):.2f}x from {rows[0][0]:g} to {rows[-1][0]:g} m")
    if args.figure is not None:
        figure(args.figure, rows)


if __name__ == "__main__":
    main()
