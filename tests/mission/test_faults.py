"""Sensor faults (sim.faults) and the speckle filter (scan_filter.speckle) in a whole mission: dust-like spurious
returns make the navigator recover from phantom obstacles; filtered out, the mission runs as without them."""

from pathlib import Path

from sarbot.mission.config import MissionConfig
from sarbot.mission.run import run_mission
from sarbot.world.scenario import parse_scenario
from tests.mission.test_mission import TINY

FAULTS = {"lidar_spurious_frac": 0.03, "lidar_dropout_frac": 0.2, "scan_drop_prob": 0.2}


def test_speckle_filter_keeps_a_faulty_lidar_mission_on_course(tmp_path: Path) -> None:
    scn = parse_scenario(TINY, "tiny.yaml")
    reports = {}
    for speckle in (False, True):
        cfg = MissionConfig.model_validate({"sim": {"faults": FAULTS}, "scan_filter": {"speckle": speckle}})
        reports[speckle] = run_mission(scn, "gain", 7, 300.0, tmp_path / str(speckle), config=cfg, camera=False)
    raw, filtered = reports[False], reports[True]
    # both survive: no collision, the room mapped
    assert raw["navigation"]["collisions"] == 0 and filtered["navigation"]["collisions"] == 0
    assert raw["coverage"] > 0.98 and filtered["coverage"] > 0.98
    # unfiltered, the phantoms cost recoveries and time; filtered, the mission ends by itself, soon, without them
    assert filtered["termination"] == "no_frontiers" and filtered["navigation"]["recovery_events"] <= 2
    assert raw["navigation"]["recovery_events"] >= 5 * max(1, filtered["navigation"]["recovery_events"])
    assert filtered["sim_time_s"] < raw["sim_time_s"] / 2
