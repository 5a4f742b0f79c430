"""DESIGN.md section 3's report.json contract: the keys every report has (shared by the mission and CLI tests),
and a plugin file for the tests that need one."""

from pathlib import Path

REPORT_KEYS = (
    "scenario",
    "strategy",
    "seed",
    "sim_time_s",
    "wall_time_s",
    "coverage",
    "time_to_75_s",
    "time_to_90_s",
    "path_length_m",
    "termination",
    "slam",
    "navigation",
    "hazards",
    "hazard_summary",
    "resources",
)


def strategy_plugin(path: Path, name: str, choose_body: str, imports: str = "") -> Path:
    """A plugin file registering strategy ``name`` whose ``choose`` runs ``choose_body`` (one line)."""
    path.write_text(
        f"{imports}from sarbot.explore.strategies import StrategyBase, register_strategy\n\n"
        f"@register_strategy({name!r})\nclass Plugin(StrategyBase):\n"
        f"    def choose(self, ctx):\n        {choose_body}\n"
    )
    return path
