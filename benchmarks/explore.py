"""Exploration benchmark: every strategy over seeds in a scenario, as a table of mean and SD: final
coverage, time to 75 / 90 / 99 % coverage, path length, mission duration, goals sent and failed, with the
reference's figures and the limits of DESIGN.md section 4 for scale.

Run: ``.venv/bin/python benchmarks/explore.py [--seeds 10] [--strategies gain largest nearest random]
[--scenario warehouse] [--max-time 900] [--out runs/explore-bench] [--config F.yaml] [--jobs 2] [--plugin F.py]``
(one mission takes 20-60 s of wall time; ``--config`` overrides settings as ``sarbot run --config`` does, e.g. the
gain strategy's ``explore.gain_*``; ``--plugin`` adds a strategy of one's own to compare, docs/extending.md).
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from sarbot.mission.config import MissionConfig, load_config, load_plugin_specs, with_plugins
from sarbot.mission.run import run_mission
from sarbot.world.scenario import load_scenario

REFERENCE = {
    "largest": {"coverage": 0.973, "t75": 138, "path": 67.4, "duration": 498},
    "nearest": {"coverage": 0.846, "t75": 198, "path": 78.8},
    "random": {"coverage": 0.761, "t75": 318, "path": 96.2},
}
COLUMNS = [
    ("coverage", "coverage"),
    ("time_to_75_s", "t75 (s)"),
    ("time_to_90_s", "t90 (s)"),
    ("time_to_99_s", "t99 (s)"),
    ("path_length_m", "path (m)"),
    ("sim_time_s", "mission (s)"),
    ("goals_sent", "goals"),
    ("goals_failed", "failed"),
    ("collisions", "collisions"),
]


def value(r: dict[str, Any], key: str) -> float | None:
    if key in ("goals_sent", "goals_failed", "collisions"):
        return float(r["navigation"][key])
    v = r.get(key)
    return None if v is None else float(v)


def fmt(values: list[float | None]) -> str:
    got = [v for v in values if v is not None]
    if not got:
        return "never"
    m = statistics.fmean(got)
    sd = statistics.stdev(got) if len(got) > 1 else 0.0
    miss = f" ({len(values) - len(got)} never)" if len(got) < len(values) else ""
    return f"{m:.3f} +- {sd:.3f}{miss}" if m < 2 else f"{m:.1f} +- {sd:.1f}{miss}"


def one(scenario: str, strategy: str, seed: int, max_time: float, out: Path, cfg: MissionConfig) -> dict[str, Any]:
    return run_mission(load_scenario(scenario), strategy, seed, max_time, out, config=cfg, camera=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--strategies", nargs="*", default=["gain", "largest", "nearest", "random"])
    ap.add_argument("--scenario", default="warehouse")
    ap.add_argument("--max-time", type=float, default=900.0)
    ap.add_argument("--out", type=Path, default=Path("runs/explore-bench"))
    ap.add_argument("--config", type=Path, default=None, help="a mission config YAML (as sarbot run --config)")
    ap.add_argument("--jobs", type=int, default=1, help="missions at a time")
    ap.add_argument("--plugin", action="append", default=[], help="a plugin (as sarbot run --plugin); repeatable")
    args = ap.parse_args()
    specs = load_plugin_specs(args.plugin)  # before the config, which may name what they register
    cfg = with_plugins(load_config(args.config), specs)
    results: dict[str, list[dict[str, Any]]] = {}
    jobs = [(strategy, seed) for strategy in args.strategies for seed in range(1, args.seeds + 1)]
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        futures = [
            pool.submit(one, args.scenario, strategy, seed, args.max_time, args.out / f"{strategy}-{seed}", cfg)
            for strategy, seed in jobs
        ]
        for (strategy, seed), fut in zip(jobs, futures, strict=True):
            r = fut.result()
            results.setdefault(strategy, []).append(r)
            print(
                f"{strategy} seed {seed}: coverage {r['coverage']:.4f}, t75 {r['time_to_75_s']}, "
                f"t99 {r.get('time_to_99_s')}, path {r['path_length_m']:.1f} m, {r['sim_time_s']:.0f} s, "
                f"{r['termination']}, wall {r['wall_time_s']:.0f} s",
                flush=True,
            )
    header = "| strategy | " + " | ".join(c for _, c in COLUMNS) + " |"
    lines = [f"{args.scenario}, {args.seeds} seeds (mean +- SD)", "", header, "|" + "---|" * (len(COLUMNS) + 1)]
    for strategy, rs in results.items():
        lines.append(f"| {strategy} | " + " | ".join(fmt([value(r, k) for r in rs]) for k, _ in COLUMNS) + " |")
    for strategy, ref in REFERENCE.items():
        lines.append(
            f"| reference {strategy} | {ref['coverage']} | {ref['t75']} | | | {ref['path']} | "
            f"{ref.get('duration', '')} | | | |"
        )
    lines.append("| limit (greedy explorer knowing the map) | | 101 | 136 | 203 | 53 | | | | |")
    text = "\n".join(lines)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(text + "\n")
    (args.out / "results.json").write_text(
        json.dumps(
            {
                s: [
                    {
                        k: r[k]
                        for k in (
                            "seed",
                            "coverage",
                            "time_to_75_s",
                            "time_to_90_s",
                            "path_length_m",
                            "sim_time_s",
                            "termination",
                        )
                    }
                    | {"time_to_99_s": r.get("time_to_99_s")}
                    for r in rs
                ]
                for s, rs in results.items()
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
