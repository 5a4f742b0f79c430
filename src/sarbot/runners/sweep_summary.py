"""A sweep's tables and figures: ``summary.csv`` (one row per mission: the report's key figures), ``summary.md``
(per scenario, strategy and config: mean, SD and a 95 % interval (Student's t) of each figure, and how many
missions meet each acceptance criterion) and, per scenario, ``coverage_<scenario>.png`` (coverage against time,
the mean over seeds with a band of one SD, per strategy and config) and ``seeds_<scenario>.png`` (per-seed time to
99 % against path length)."""

from __future__ import annotations

import io
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sarbot.core.atomic import atomic_write_text
from sarbot.viz.maps import save_figure

if TYPE_CHECKING:
    from sarbot.runners.sweep import Outcome

COLUMNS = (
    "scenario", "strategy", "config", "seed", "status", "termination", "coverage", "time_to_75_s", "time_to_90_s",
    "time_to_99_s", "path_length_m", "sim_time_s", "wall_time_s", "slam_ate_mean_m", "slam_ate_max_m",
    "hazards_found", "hazards_truth", "worst_hazard_error_m", "false_reports", "collisions", "goal_success_rate",
    "error",
)  # fmt: skip
FIGURES = (
    ("coverage", "coverage"),
    ("time_to_75_s", "t75 (s)"),
    ("time_to_90_s", "t90 (s)"),
    ("time_to_99_s", "t99 (s)"),
    ("path_length_m", "path (m)"),
    ("slam_ate_mean_m", "SLAM mean (m)"),
    ("worst_hazard_error_m", "worst hazard (m)"),
)


def row(o: Outcome) -> dict[str, Any]:
    """The key figures of one mission (None where the report has none)."""
    r = o.report or {}
    hs = r.get("hazard_summary") or {}
    kinds = [k for k in ("fire", "smoke", "victim") if isinstance(hs.get(k), dict) and hs[k].get("truth")]
    errors = [h["error_m"] for h in r.get("hazards", []) if h.get("error_m") is not None]
    nav = r.get("navigation") or {}
    slam = r.get("slam") or {}
    j = o.job
    return {
        "scenario": j.scenario, "strategy": j.strategy, "config": j.config, "seed": j.seed, "status": o.status,
        "termination": r.get("termination"), "coverage": r.get("coverage"), "time_to_75_s": r.get("time_to_75_s"),
        "time_to_90_s": r.get("time_to_90_s"), "time_to_99_s": r.get("time_to_99_s"),
        "path_length_m": r.get("path_length_m"), "sim_time_s": r.get("sim_time_s"),
        "wall_time_s": r.get("wall_time_s"), "slam_ate_mean_m": slam.get("ate_mean_m"),
        "slam_ate_max_m": slam.get("ate_max_m"),
        "hazards_found": sum(hs[k]["found"] for k in kinds) if r else None,
        "hazards_truth": sum(hs[k]["truth"] for k in kinds) if r else None,
        "worst_hazard_error_m": max(errors) if errors else None, "false_reports": hs.get("false_reports"),
        "collisions": nav.get("collisions"), "goal_success_rate": nav.get("goal_success_rate"), "error": o.error,
    }  # fmt: skip


def criteria(r: dict[str, Any]) -> dict[str, bool]:
    """The acceptance criteria of one mission (coverage 99.5 % in the warehouse, 99 % elsewhere)."""
    need = 0.995 if r["scenario"] == "warehouse" else 0.99
    ok = r["status"] in ("done", "skipped")
    c = {
        "coverage": ok and (r["coverage"] or 0) >= need,
        "all hazards": ok and r["hazards_found"] == r["hazards_truth"],
        "within 5 cm": ok and (r["hazards_truth"] == 0 or (r["worst_hazard_error_m"] or 1e9) <= 0.05),
        "no false report": ok and r["false_reports"] == 0,
        "no collision": ok and r["collisions"] in (0, None),
        "goals >= 98 %": ok and (r["goal_success_rate"] or 0) >= 0.98,
        "SLAM <= 2 cm": ok and (r["slam_ate_mean_m"] is None or r["slam_ate_mean_m"] <= 0.02),
    }
    c["all"] = all(c.values())
    return c


def interval(values: Sequence[float]) -> tuple[float, float, float, float]:
    """Mean, SD and the 95 % interval of the mean (Student's t) of ``values`` (SD and interval 0 for one)."""
    from scipy import stats

    m = statistics.fmean(values)
    if len(values) < 2:
        return m, 0.0, m, m
    sd = statistics.stdev(values)
    h = float(stats.t.ppf(0.975, len(values) - 1)) * sd / math.sqrt(len(values))
    return m, sd, m - h, m + h


def _fmt(v: float) -> str:
    return f"{v:.4f}" if abs(v) < 1 else f"{v:.1f}"


def summary_markdown(rows: Sequence[dict[str, Any]]) -> str:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["strategy"], r["config"]), []).append(r)
    lines = ["# Sweep summary", "", "Per scenario, strategy and config: mean +- SD [95 % interval] over the seeds."]
    head = "| scenario | strategy | config | missions | failed | " + " | ".join(f for _, f in FIGURES) + " |"
    lines += ["", head, "|" + " --- |" * (5 + len(FIGURES))]
    for (scn, strat, cfg), rs in groups.items():
        cells = []
        for key, _ in FIGURES:
            vals = [float(r[key]) for r in rs if r[key] is not None]
            if not vals:
                cells.append("never" if key.startswith("time_to") else "n/a")
                continue
            m, sd, lo, hi = interval(vals)
            never = len(rs) - len(vals) if key.startswith("time_to") else 0
            cells.append(f"{_fmt(m)} +- {_fmt(sd)} [{_fmt(lo)}, {_fmt(hi)}]" + (f" ({never} never)" if never else ""))
        failed = sum(r["status"] == "failed" for r in rs)
        lines.append(f"| {scn} | {strat} | {cfg} | {len(rs)} | {failed} | " + " | ".join(cells) + " |")
    names = list(criteria(rows[0])) if rows else []
    lines += [
        "",
        "Missions meeting each criterion:",
        "",
        "| scenario | strategy | config | " + " | ".join(names) + " |",
    ]
    lines.append("|" + " --- |" * (3 + len(names)))
    for (scn, strat, cfg), rs in groups.items():
        counts = [sum(criteria(r)[n] for r in rs) for n in names]
        lines.append(f"| {scn} | {strat} | {cfg} | " + " | ".join(f"{c} / {len(rs)}" for c in counts) + " |")
    return "\n".join(lines) + "\n"


def _coverage_curve(folder: Path) -> tuple[np.ndarray, np.ndarray] | None:
    f = folder / "coverage.csv"
    if not f.is_file():
        return None
    data = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
    return (data[:, 0], data[:, 1]) if data.size else None


def _figures(out: Path, outcomes: Sequence[Outcome], rows: Sequence[dict[str, Any]]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for scn in dict.fromkeys(r["scenario"] for r in rows):
        fig, ax = plt.subplots(figsize=(7, 4))
        by_group: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for o in outcomes:
            if o.job.scenario == scn and (curve := _coverage_curve(o.job.out_dir)) is not None:
                by_group.setdefault(f"{o.job.strategy} / {o.job.config}", []).append(curve)
        for k, (label, curves) in enumerate(by_group.items()):
            t_end = max(float(c[0][-1]) for c in curves)
            t = np.linspace(0, t_end, 200)
            ys = np.stack([np.interp(t, c[0], c[1], right=c[1][-1]) for c in curves])
            m, sd = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(t, m, color=f"C{k}", label=f"{label} ({len(curves)})")
            ax.fill_between(t, m - sd, np.minimum(m + sd, 1.0), color=f"C{k}", alpha=0.2)
        ax.set(xlabel="sim time (s)", ylabel="coverage", title=f"Coverage against time: {scn} (mean +- SD)")
        ax.legend(fontsize=8)
        written.append(save_figure(fig, out / f"coverage_{scn}.png", dpi=110))
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(6, 4))
        mine = [r for r in rows if r["scenario"] == scn and r["time_to_99_s"] is not None]
        for k, label in enumerate(dict.fromkeys(f"{r['strategy']} / {r['config']}" for r in rows)):
            pts = [r for r in mine if f"{r['strategy']} / {r['config']}" == label]
            if pts:
                path = [r["path_length_m"] for r in pts]
                t99 = [r["time_to_99_s"] for r in pts]
                ax.scatter(path, t99, color=f"C{k}", label=label, s=18)
        ax.set(xlabel="path length (m)", ylabel="time to 99 % (s)", title=f"Per seed: {scn}")
        if mine:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no mission reached 99 %", ha="center", transform=ax.transAxes)
        written.append(save_figure(fig, out / f"seeds_{scn}.png", dpi=110))
        plt.close(fig)
    return written


def write_summary(out: Path, outcomes: Sequence[Outcome]) -> list[Path]:
    """``summary.csv``, ``summary.md`` and the figures into ``out``; returns the files written."""
    import csv

    rows = [row(o) for o in outcomes]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r[k] is None else r[k] for k in COLUMNS})
    files = [
        atomic_write_text(out / "summary.csv", buf.getvalue()),
        atomic_write_text(out / "summary.md", summary_markdown(rows)),
    ]
    return files + _figures(out, outcomes, rows)
