"""A whole mission in a tiny world: start-up, exploration to completion, the report contract, determinism."""

import json
from pathlib import Path

import pytest

from sarbot.mission.run import run_mission
from sarbot.world.scenario import parse_scenario
from tests.contract import REPORT_KEYS

TINY = {
    "name": "tiny",
    "size": [6, 5],
    "obstacles": [{"shape": "box", "center": [1.0, 0.5], "size": [0.8, 0.8]}],
    "fires": [{"center": [1.8, -1.1], "size": [0.4, 0.4], "height": 0.8}],
    "victims": [{"center": [-1.9, 1.2], "radius": 0.25}],
    "robot": {"start": [-1.5, -1.0, 0.0]},
}


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, object]]:
    scn = parse_scenario(TINY, "tiny.yaml")
    out = []
    for k in range(2):
        d = tmp_path_factory.mktemp(f"run{k}")
        # camera on: the detector's worker thread too. Exploration ends at 172 s, then the inspector looks at the
        # fire and at unseen surfaces for 12-17 s each (the fifth started at 221 s: 240 s left no margin)
        run_mission(scn, "gain", 7, 300.0, d, camera=True)
        out.append(json.loads((d / "report.json").read_text()) | {"_dir": str(d)})
    return out


def test_report_has_every_key_with_sane_values(reports: list[dict[str, object]]) -> None:
    r = reports[0]
    for key in REPORT_KEYS:
        assert key in r
    assert r["termination"] in ("no_frontiers", "all_blacklisted")  # finished by itself
    assert 0.97 <= r["coverage"] <= 1.0  # type: ignore[operator]
    assert 0 < r["time_to_75_s"] <= r["time_to_90_s"] < r["sim_time_s"] < 300.0  # type: ignore[operator]
    assert r["path_length_m"] > 2.0  # type: ignore[operator]
    slam = r["slam"]
    assert slam["ate_mean_m"] < 0.05 and slam["ate_max_m"] < 0.15  # type: ignore[index]
    nav = r["navigation"]
    assert nav["collisions"] == 0 and nav["goals_sent"] >= 1  # type: ignore[index]
    assert nav["keep_outs"] >= 0  # type: ignore[index]
    ex = r["exploration"]
    assert 0 < ex["done_s"] <= r["sim_time_s"] and ex["inspections"] >= 1  # type: ignore[index,operator]
    assert r["startup"]["order"] == ["simulator", "robot_state", "robot", "slam", "navigation", "explorer"]  # type: ignore[index]
    stages = r["startup"]["stages"]  # type: ignore[index]
    times = [stages[s]["sim_s"] for s in r["startup"]["order"]]  # type: ignore[index]
    assert times == sorted(times) and times[-1] < 1.0  # gated in order, ready within the first second
    assert set(r["resources"]["cpu_s"]) == {"sim", "slam", "nav", "explore", "perception"}  # type: ignore[index]
    d = Path(str(r["_dir"]))
    for name in (
        "map.pgm",
        "map.yaml",
        "map.png",
        "trajectory.tum",
        "groundtruth.tum",
        "coverage.csv",
        "config.yaml",
        "scenario.yaml",
    ):
        assert (d / name).stat().st_size > 0
    lines = (d / "coverage.csv").read_text().splitlines()
    assert lines[0] == "time_s,coverage" and len(lines) > 10


def test_hazards_found(reports: list[dict[str, object]]) -> None:
    hs = reports[0]["hazard_summary"]
    assert hs["victim"]["found"] == 1 and hs["fire"]["found"] == 1  # type: ignore[index]
    assert hs["false_reports"] == 0  # type: ignore[index]
    assert hs["victim"]["mean_error_m"] < 0.1 and hs["fire"]["mean_error_m"] < 0.1  # type: ignore[index]


def test_same_seed_same_report(reports: list[dict[str, object]]) -> None:
    a, b = ({k: v for k, v in r.items() if k not in ("wall_time_s", "resources", "_dir", "startup")} for r in reports)
    assert a == b
