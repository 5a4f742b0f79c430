"""Mission acceptance: full default missions (camera and detector on) over seeds, one row per seed and
the criteria: coverage >= 99.5 % (>= 99 % outside the warehouse), every hazard found within 5 cm, no false
reports, zero collisions, goal success >= 98 %, SLAM mean error <= 2 cm.

Run: ``.venv/bin/python benchmarks/acceptance.py [--scenario warehouse] [--seeds 10] [--jobs 2] [--config F.yaml]
[--strategy tour]`` (``--config``: a ``sarbot run --config`` override for every mission, to compare settings).
``--scenario random`` (or one layout: offices, hall, rubble): seed N's mission runs in the building
``sarbot make-scenario --seed N [--layout L]`` writes (``sarbot.world.generate``), with the criteria of the office
and the hall.
The run is a sweep (``sarbot.runners.sweep``: the same as ``sarbot sweep`` with camera on and building N paired
with seed N), on a local pool of ``--jobs`` worker processes; ``--keep DIR`` keeps its folder, and running again
with the same ``--keep`` resumes. Wall-clock figures are only comparable with ``--jobs 1``.
The table is printed and written to ``--results`` (default ``results/``) as ``acceptance-<scenario>[-<strategy>].md``
and ``.csv``, the files the docs link.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from sarbot.core.atomic import atomic_write_text
from sarbot.core.documents import read_yaml
from sarbot.core.plugins import load_plugins
from sarbot.runners.sweep import SweepSpec, run_sweep
from sarbot.world.generate import LAYOUTS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--max-time", type=float, default=900.0)
    ap.add_argument("--config", type=Path, default=None, help="a sarbot run --config file for every mission")
    ap.add_argument("--strategy", default=None, help="exploration strategy (default: sarbot run's)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the sweep's folder here (resumable)")
    ap.add_argument("--results", default="results", help="folder of the table files ('' for none)")
    ap.add_argument("--plugin", action="append", default=[], help="a plugin for every mission (sarbot run --plugin)")
    args = ap.parse_args()
    min_cov = 0.995 if args.scenario == "warehouse" else 0.99
    last = args.first_seed + args.seeds - 1
    overrides = dict(read_yaml(args.config) or {}) if args.config is not None else {}
    plugins = [str(Path(p).resolve()) if p.endswith(".py") else p for p in args.plugin]
    if plugins:
        load_plugins(plugins)
        overrides["plugins"] = [*overrides.get("plugins", []), *plugins]
    generated = args.scenario in ("random", *LAYOUTS)
    scenario = f"{args.scenario}:{args.first_seed}-{last}" if generated else args.scenario
    # the acceptance run as a sweep: building N (random) runs with seed N; camera and detector on
    spec = SweepSpec(
        scenarios=[scenario],
        strategies=[args.strategy or "gain"],
        seeds=list(range(args.first_seed, last + 1)),
        configs={"default": overrides},
        camera=True,
        max_time_s=args.max_time,
        seed_per_building=True,
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep if args.keep is not None else Path(tmp)
        outcomes = run_sweep(spec, Path.cwd() / "acceptance.yaml", root, workers=args.jobs)
    failed = [o for o in outcomes if o.status == "failed"]
    for o in failed:
        print(f"seed {o.job.seed}: failed: {o.error}", file=sys.stderr)
    reports = [o.report for o in outcomes if o.report is not None]
    header = [
        "seed", "coverage", "hazards found / truth", "worst error (cm)", "false", "collisions", "goal success",
        "SLAM mean (cm)", "mission (s)", "end", "wall (s)", "pass",
    ]  # fmt: skip
    rows: list[list[str]] = []
    passed = 0
    for s, r in zip((o.job.seed for o in outcomes if o.report is not None), reports, strict=True):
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
    if args.results:  # a str: Path("") would be "." and write into the working directory
        results = Path(args.results)
        name = f"acceptance-{Path(args.scenario).stem}" + (f"-{args.strategy}" if args.strategy else "")
        command = "benchmarks/acceptance.py " + " ".join(sys.argv[1:])
        atomic_write_text(results / f"{name}.md", f"# {name}\n\n`{command}`\n\n{md}\n\n{verdict}\n")
        csv = "\n".join(",".join(x.replace(",", ";") for x in r) for r in [header, *rows]) + "\n"
        atomic_write_text(results / f"{name}.csv", csv)


if __name__ == "__main__":
    main()
