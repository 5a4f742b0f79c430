"""Sweep benchmark: missions per hour on a local pool of 1 and of 2 worker processes, the same missions each time
(warehouse, no camera, seeds 1-4 of ``gain``, 120 s of sim time each), and the speed-up. Target: 2 workers on 2
cores give >= 1.8x the throughput of one.

Run: ``.venv/bin/python benchmarks/sweep.py [--missions 4] [--max-time 120]`` (on an otherwise idle machine).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from sarbot.runners.sweep import SweepSpec, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--missions", type=int, default=4)
    ap.add_argument("--max-time", type=float, default=120.0)
    args = ap.parse_args()
    spec = SweepSpec(scenarios=["warehouse"], seeds=list(range(1, args.missions + 1)), max_time_s=args.max_time)
    with tempfile.TemporaryDirectory() as tmp:  # warm-up: every module imported before either timing
        run_sweep(SweepSpec(scenarios=["warehouse"], max_time_s=1.0), Path(tmp) / "s.yaml", Path(tmp) / "o")
    rate = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcomes = run_sweep(spec, Path(tmp) / "spec.yaml", Path(tmp) / "out", workers=workers)
            wall = time.perf_counter() - t0
        assert all(o.status == "done" for o in outcomes)
        rate[workers] = len(outcomes) / wall * 3600
        print(f"{workers} worker(s): {len(outcomes)} missions in {wall:.1f} s = {rate[workers]:.0f} missions/hour")
    print(f"speed-up with 2 workers: {rate[2] / rate[1]:.2f}x (target >= 1.8x)")


if __name__ == "__main__":
    main()
