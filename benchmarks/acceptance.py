"""Mission acceptance: full default missions (camera and detector on) over seeds, one row per seed and
the criteria: coverage >= 99.5 % (>= 99 % outside the warehouse), every hazard found within 5 cm, no false
reports, zero collisions, goal success >= 98 %, SLAM mean error <= 2 cm.

Run: ``.venv/bin/python benchmarks/acceptance.py [--scenario warehouse] [--seeds 10] [--jobs 2] [--config F.yaml]
[--strategy tour]`` (``--config``: a ``sarbot run --config`` override for every mission, to compare settings).
``--scenario random``: seed N's mission runs in the random building ``sarbot make-scenario --seed N`` writes
(``sarbot.world.generate``; offices or a hall with racks), with the criteria of the office and the hall.
Missions run as separate processes (``--jobs`` at a time); wall-clock figures are only comparable with ``--jobs 1``.
The table is printed and written to ``--results`` (default ``results/``) as ``acceptance-<scenario>[-<strategy>].md``
and ``.csv``, the files the docs link.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.atomic import atomic_write_text
from sarbot.world.generate import random_building
from sarbot.world.scenario import scenario_yaml


def mission(scenario: str, seed: int, out: Path, max_time: float, extra: Sequence[str] = ()) -> dict[str, Any]:
    """One ``sarbot run`` in its own process (so its peak RSS is its own); its report."""
    cmd = [sys.executable, "-m", "sarbot.cli", "run", "--scenario", scenario, "--seed", str(seed), "--quiet"]
    cmd += ["--max-time", str(max_time), "--out", str(out), *extra]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    return json.loads((out / "report.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--max-time", type=float, default=900.0)
    ap.add_argument("--config", type=Path, default=None, help="a sarbot run --config file for every mission")
    ap.add_argument("--strategy", default=None, help="exploration strategy (default: sarbot run's)")
    ap.add_argument("--keep", type=Path, default=None, help="keep each mission's output folder here (DIR/sN)")
    ap.add_argument("--results", type=Path, default=Path("results"), help="folder of the table files ('' for none)")
    ap.add_argument("--plugin", action="append", default=[], help="a plugin for every mission (sarbot run --plugin)")
    args = ap.parse_args()
    min_cov = 0.995 if args.scenario == "warehouse" else 0.99
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    extra = ["--config", str(args.config.resolve())] if args.config is not None else []
    extra += ["--strategy", args.strategy] if args.strategy is not None else []
    for spec in args.plugin:
        extra += ["--plugin", str(Path(spec).resolve()) if spec.endswith(".py") else spec]
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        root = args.keep if args.keep is not None else Path(tmp)
        scenarios = dict.fromkeys(seeds, args.scenario)
        if args.scenario == "random":
            root.mkdir(parents=True, exist_ok=True)
            for s in seeds:
                scenarios[s] = str(root / f"building{s}.yaml")
                building = random_building(np.random.default_rng(s), f"building{s}")
                atomic_write_text(scenarios[s], scenario_yaml(building, f"sarbot make-scenario --seed {s}"))
                print(
                    f"building {s}: {building.size[0]:g} x {building.size[1]:g} m, {len(building.walls)} walls, "
                    f"{len(building.obstacles)} obstacles, {len(building.fires)} fires, {len(building.smoke)} "
                    f"smoke, {len(building.victims)} victims",
                    flush=True,
                )
        futures = [pool.submit(mission, scenarios[s], s, root / f"s{s}", args.max_time, extra) for s in seeds]
        reports = [f.result() for f in futures]
    header = [
        "seed", "coverage", "hazards found / truth", "worst error (cm)", "false", "collisions", "goal success",
        "SLAM mean (cm)", "mission (s)", "end", "wall (s)", "pass",
    ]  # fmt: skip
    rows: list[list[str]] = []
    passed = 0
    for s, r in enumerate(reports, args.first_seed):
        hs = r["hazard_summary"]
        kinds = [k for k in ("fire", "smoke", "victim") if k in hs and hs[k]["truth"]]
        found = sum(hs[k]["found"] for k in kinds)
        truth = sum(hs[k]["truth"] for k in kinds)
        errs = [h["error_m"] for h in r["hazards"] if h["error_m"] is not None]
        worst = max(errs) if errs else None
        nav = r["navigation"]
        ok = (
            r["coverage"] >= min_cov
            and found == truth
            and worst is not None
            and worst <= 0.05
            and hs["false_reports"] == 0
            and nav["collisions"] == 0
            and nav["goal_success_rate"] >= 0.98
            and r["slam"]["ate_mean_m"] <= 0.02
        )
        passed += ok
        rows.append(
            [
                str(s), f"{r['coverage']:.4f}", f"{found} / {truth}", "-" if worst is None else f"{100 * worst:.1f}",
                str(hs["false_reports"]), str(nav["collisions"]), f"{100 * nav['goal_success_rate']:.0f} %",
                f"{100 * r['slam']['ate_mean_m']:.1f}", f"{r['sim_time_s']:.0f}", r["termination"],
                f"{r['wall_time_s']:.0f}", "yes" if ok else "no",
            ]
        )  # fmt: skip
    verdict = f"{passed} of {len(reports)} missions meet every criterion ({args.scenario})."
    md = "\n".join(
        ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]
    )
    print(md + "\n\n" + verdict)
    if str(args.results):
        name = f"acceptance-{args.scenario}" + (f"-{args.strategy}" if args.strategy else "")
        command = "benchmarks/acceptance.py " + " ".join(sys.argv[1:])
        atomic_write_text(args.results / f"{name}.md", f"# {name}\n\n`{command}`\n\n{md}\n\n{verdict}\n")
        csv = "\n".join(",".join(x.replace(",", ";") for x in r) for r in [header, *rows]) + "\n"
        atomic_write_text(args.results / f"{name}.csv", csv)


if __name__ == "__main__":
    main()
