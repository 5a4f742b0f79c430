"""One ``sarbot run`` mission in its own process (so that its peak RSS is its own); returns its report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

SARBOT = [str(Path(sys.executable).with_name("sarbot"))]  # the console script beside this interpreter


def mission(scenario: str, seed: int, out: Path, max_time: float, extra: list[str] | None = None) -> dict[str, Any]:
    """Run one mission (``sarbot run``) into ``out`` and return its ``report.json``."""
    cmd = [*SARBOT, "run", "--scenario", scenario, "--seed", str(seed), "--out", str(out), "--max-time", str(max_time)]
    res = subprocess.run([*cmd, "--quiet", *(extra or [])], capture_output=True, text=True, check=False)
    report = out / "report.json"
    if res.returncode != 0 or not report.is_file():
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}): {res.stderr[-2000:]}")
    data: dict[str, Any] = json.loads(report.read_text())
    return data
