"""DESIGN.md section 3's report.json contract: the keys every report has (shared by the mission and CLI tests)."""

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
