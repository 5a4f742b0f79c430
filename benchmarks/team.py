"""Team missions against one robot: the same buildings and seeds with 1, 2 and 3 robots, and 2 robots with a
short radio; per team size the time to 99 % coverage as a share of one robot's (per seed, then mean and worst),
collisions with walls and with each other, hazards (found once each, false reports) and the SLAM error of the
merged map.

Run: ``.venv/bin/python benchmarks/team.py [--scenario warehouse|random] [--seeds 10] [--robots 1 2 3]
[--radio-m 5] [--strategy gain|tour] [--unknown-starts] [--camera] [--jobs 2] [--keep DIR]``. A sweep
(``sarbot.runners.sweep``) whose configs set ``team.robots`` (and ``team.comms.range_m``, ``team.known_starts``);
``--keep DIR`` keeps its folder and resumes.
Targets: 2 robots <= 0.6x one robot's time to 99 %, 3 robots <= 0.45x, no collision, every hazard reported once,
merged-map SLAM error <= 3 cm, and with the short radio the team still finishes.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path
from typing import Any

from sarbot.runners.sweep import SweepSpec, run_sweep


def _row(label: str, reports: dict[int, dict[str, Any]], alone: dict[int, dict[str, Any]]) -> list[str]:
    ratios = []
    for seed, r in reports.items():
        one = alone.get(seed)
        if one is not None and one["time_to_99_s"] and r["time_to_99_s"]:
            ratios.append(r["time_to_99_s"] / one["time_to_99_s"])
    t99 = [r["time_to_99_s"] for r in reports.values() if r["time_to_99_s"] is not None]
    reached = sum(r["time_to_99_s"] is not None for r in reports.values())
    walls = sum(r["navigation"]["collisions"] or 0 for r in reports.values())
    mates = sum(r["navigation"].get("robot_collisions") or 0 for r in reports.values())
    found = truth = false = 0
    for r in reports.values():
        hs = r["hazard_summary"]
        found += sum(hs[k]["found"] for k in ("fire", "victim", "smoke"))
        truth += sum(hs[k]["truth"] for k in ("fire", "victim", "smoke"))
        false += hs["false_reports"]
    slam = [r["slam"]["ate_mean_m"] for r in reports.values() if r["slam"]["ate_mean_m"] is not None]
    finished = sum(r["termination"] in ("no_frontiers", "all_blacklisted") for r in reports.values())
    return [
        label,
        f"{finished} / {len(reports)}",
        f"{reached} / {len(reports)}",
        f"{statistics.mean(t99):.0f}" if t99 else "-",
        f"{statistics.mean(ratios):.2f} / {max(ratios):.2f}" if ratios else "-",
        str(walls),
        str(mates),
        f"{found} / {truth}, {false} false",
        f"{100 * statistics.mean(slam):.1f} / {100 * max(slam):.1f}" if slam else "-",
        f"{statistics.mean(r['wall_time_s'] for r in reports.values()):.0f}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="warehouse", help="warehouse (or any built-in), or random")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--radio-m", type=float, default=5.0, help="2 robots with this radio range too (0: skip)")
    ap.add_argument("--camera", action="store_true", help="camera and detector on (hazards found)")
    ap.add_argument("--strategy", default="gain", help="exploration strategy of every mission")
    ap.add_argument("--unknown-starts", action="store_true", help="2 robots without known start poses too")
    ap.add_argument("--max-time", type=float, default=900.0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--keep", type=Path, default=None, help="keep the sweep's folder here (resumable)")
    args = ap.parse_args()
    configs: dict[str, dict[str, Any]] = {f"robots{n}": {"team": {"robots": n}} for n in args.robots}
    if args.radio_m > 0:
        configs[f"robots2-radio{args.radio_m:g}m"] = {"team": {"robots": 2, "comms": {"range_m": args.radio_m}}}
    if args.unknown_starts:
        configs["robots2-unknown-starts"] = {"team": {"robots": 2, "known_starts": False}}
    generated = args.scenario == "random"
    spec = SweepSpec(
        scenarios=[f"random:1-{args.seeds}" if generated else args.scenario],
        strategies=[args.strategy],
        seeds=list(range(1, args.seeds + 1)),
        configs=configs,
        camera=args.camera,
        max_time_s=args.max_time,
        seed_per_building=True,
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep if args.keep is not None else Path(tmp)
        outcomes = run_sweep(spec, Path.cwd() / "team.yaml", root, workers=args.jobs)
    by_config: dict[str, dict[int, dict[str, Any]]] = {c: {} for c in configs}
    for o in outcomes:
        if o.report is not None:
            by_config[o.job.config][o.job.seed] = o.report
        else:
            print(f"{o.job.config} seed {o.job.seed}: failed: {o.error}")
    alone = by_config.get("robots1", {})
    header = [
        "team", "finished", "reached 99 %", "time to 99 % (s)", "vs one robot: mean / worst", "wall collisions",
        "robot collisions", "hazards found / truth", "SLAM mean / worst (cm)", "wall (s)",
    ]  # fmt: skip
    rows = [_row(c, r, alone) for c, r in by_config.items()]
    camera = "camera on" if args.camera else "no camera"
    print(f"{args.scenario}, seeds 1-{args.seeds}, {args.strategy}, {camera}\n")
    print("| " + " | ".join(header) + " |\n|" + " --- |" * len(header))
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
