"""The mission output folder (DESIGN.md section 3): report.json skeleton, run folder naming, resource figures."""

from __future__ import annotations

import datetime as _dt
import resource
import sys
from pathlib import Path
from typing import Any


def default_run_dir(root: str | Path = "runs") -> Path:
    """``runs/<UTC timestamp>/`` (suffixed when it exists already, so no earlier run is overwritten)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S")
    base = Path(root) / stamp
    path, k = base, 1
    while path.exists():
        path = base.with_name(f"{stamp}-{k}")
        k += 1
    return path


def peak_rss_mb() -> float:
    """Peak resident set size of this process (MB)."""
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 1024.0 / 1024.0


def empty_report(scenario: str, strategy: str, seed: int) -> dict[str, Any]:
    """Every key of the report contract; figures a run cannot measure stay null."""
    return {
        "scenario": scenario,
        "strategy": strategy,
        "seed": seed,
        "sim_time_s": 0.0,
        "wall_time_s": 0.0,
        "coverage": None,
        "time_to_75_s": None,
        "time_to_90_s": None,
        "path_length_m": 0.0,
        "termination": None,
        "slam": {"ate_mean_m": None, "ate_max_m": None, "loop_closures": None},
        "navigation": {"goals_sent": 0, "goals_succeeded": 0, "recovery_events": 0, "collisions": 0},
        "hazards": [],
        "hazard_summary": {
            "fire": {"truth": 0, "found": 0, "mean_error_m": None},
            "victim": {"truth": 0, "found": 0, "mean_error_m": None},
            "smoke": {"truth": 0, "found": 0, "mean_error_m": None},
            "false_reports": 0,
        },
        "resources": {
            "peak_rss_mb": 0.0,
            "cpu_s": {"sim": 0.0, "slam": 0.0, "nav": 0.0, "explore": 0.0, "perception": 0.0},
        },
    }
