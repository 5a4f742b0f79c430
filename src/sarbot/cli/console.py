"""What a mission prints while it runs: one line per new hazard, and one per hazard whose estimate moves by more
than its uncertainty (``--detections hazards``, the default), or the reference's DETECTION SUMMARY block per
detection event (``--detections paper``), or nothing (``--quiet``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from sarbot.cli.common import INTERRUPTED_EXIT, err_console
from sarbot.core.messages import Hazard

DETECTION_MODES = ("hazards", "paper", "none")
MATCH_GATE_M = 1.0  # a hazard this near one printed before, of its kind, is that one (DESIGN.md section 4's gate)
MIN_MOVE_M = 0.05  # below this a move is not worth a line, whatever the spread of the views


def uncertainty_m(h: Hazard) -> float:
    """The 1-sigma radius of a fused estimate: the largest standard deviation of its views over sqrt(views)
    (the mean's standard error), at least :data:`MIN_MOVE_M`; unknown (one view) counts as that floor."""
    cov = np.asarray(h.covariance, dtype=np.float64)
    if cov.shape != (2, 2) or not np.isfinite(cov).all() or h.views < 2:
        return MIN_MOVE_M
    sigma = math.sqrt(max(float(np.linalg.eigvalsh(cov).max()), 0.0) / h.views)
    return max(sigma, MIN_MOVE_M)


@dataclass
class _Printed:
    kind: str
    x_m: float
    y_m: float


class HazardLog:
    """Compares the hazard list with what was printed last and says what is new and what moved."""

    def __init__(self) -> None:
        self.printed: list[_Printed] = []

    def update(self, t_s: float, hazards: Sequence[Hazard]) -> list[str]:
        """Lines for the hazards that are new or moved since the last call (each hazard is matched to the
        nearest printed one of its kind within :data:`MATCH_GATE_M`, nearest pairs first)."""
        pairs = sorted(
            (math.hypot(h.x_m - p.x_m, h.y_m - p.y_m), i, j)
            for i, h in enumerate(hazards)
            for j, p in enumerate(self.printed)
            if p.kind == h.kind
        )
        match: dict[int, int] = {}
        used: set[int] = set()
        for d, a, b in pairs:
            if d <= MATCH_GATE_M and a not in match and b not in used:
                match[a] = b
                used.add(b)
        lines = []
        for i, h in enumerate(hazards):
            if i not in match:
                self.printed.append(_Printed(h.kind, h.x_m, h.y_m))
                lines.append(f"{t_s:6.1f} s  new {h.kind:6s} at ({h.x_m:6.2f}, {h.y_m:6.2f}) m, {h.views} views")
                continue
            p = self.printed[match[i]]
            moved = math.hypot(h.x_m - p.x_m, h.y_m - p.y_m)
            if moved > uncertainty_m(h):
                lines.append(
                    f"{t_s:6.1f} s  {h.kind:6s} moved to ({h.x_m:6.2f}, {h.y_m:6.2f}) m "
                    f"by {100 * moved:.0f} cm, {h.views} views"
                )
                p.x_m, p.y_m = h.x_m, h.y_m
        return lines


def mission_table(report: dict[str, Any], title: str) -> Table:
    """The final table of a mission's figures."""
    table = Table(title=title)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key in ("termination", "sim_time_s", "wall_time_s", "path_length_m"):
        table.add_row(key, str(report[key]))
    table.add_row("coverage", f"{report['coverage']:.4f}")
    table.add_row(
        "time to 75 % / 90 % / 99 % (s)",
        f"{report['time_to_75_s']} / {report['time_to_90_s']} / {report.get('time_to_99_s')}",
    )
    nav = report["navigation"]
    table.add_row("goals sent / succeeded", f"{nav['goals_sent']} / {nav['goals_succeeded']}")
    table.add_row("collisions / recoveries", f"{nav['collisions']} / {nav['recovery_events']}")
    slam = report["slam"]
    table.add_row("SLAM error mean / max (m)", f"{slam['ate_mean_m']} / {slam['ate_max_m']}")
    table.add_row("loop closures", str(slam["loop_closures"]))
    hs = report["hazard_summary"]
    for kind in ("fire", "victim", "smoke"):
        k = hs.get(kind)
        if k is None or (kind == "smoke" and not k["truth"] and not k["found"]):
            continue
        table.add_row(f"{kind}s found / truth (mean error m)", f"{k['found']} / {k['truth']} ({k['mean_error_m']})")
    table.add_row("false reports", str(hs["false_reports"]))
    table.add_row("real-time factor", f"{report['sim_time_s'] / max(report['wall_time_s'], 1e-9):.1f}x")
    return table


def end_of_mission(report: dict[str, Any], out_dir: Path) -> None:
    """Exit codes after the report is written: 130 for an interrupted mission (its report is partial), 1 for a
    mission ended by an error (naming the plugin whose code raised it), 0 otherwise."""
    if report["termination"] == "interrupted":
        t = report["sim_time_s"]
        err_console.print(f"interrupted at {t} s of sim time: the report is partial", highlight=False, soft_wrap=True)
        raise typer.Exit(INTERRUPTED_EXIT)
    if report["termination"] == "error":
        e = report.get("error") or {}
        who = f"plugin {e['plugin']}" if e.get("plugin") else "sarbot"
        err_console.print(
            f"[bold red]error:[/] the mission ended on an error in {who}: {e.get('type')}: {e.get('message')} "
            f"(traceback in {out_dir / 'error.txt'}; the report is partial)",
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(1)
