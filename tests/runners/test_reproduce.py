import json
from pathlib import Path

import numpy as np

from sarbot.runners.reproduce import angle_experiment, reproduce, view_experiment
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import load_scenario


def test_view_and_angle_experiments() -> None:
    robot = MujocoRobot(load_scenario("warehouse"), rng=np.random.default_rng(1))
    v = view_experiment(robot)
    for kind in ("fire", "victim"):
        sarbot, paper = v["sarbot"][kind], v["paper"][kind]
        assert len(sarbot) == 6 and all(e is not None for e in sarbot)
        assert sarbot[-1] <= 0.05  # fused over six views
        assert paper[-1] is not None and sarbot[-1] < paper[-1]  # depth beats the constant 2 m
    a = angle_experiment(robot)
    assert a["angle_deg"][0] == -30.0 and a["angle_deg"][-1] == 30.0
    mid = a["angle_deg"].index(0.0)
    assert a["detection_rate"][mid] == 1.0 and a["victim_area_px"][mid] > 10000
    robot.close()


def test_reproduce_writes_table_and_figures(tmp_path: Path) -> None:
    reproduce(tmp_path, seeds=1, max_time_s=30.0)
    table = (tmp_path / "table.md").read_text()
    assert "time to 75 % (s), largest" in table and "victim error, 6 views (m)" in table
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["missions"]) == {"gain", "tour", "largest", "nearest", "random"}
    assert "| sarbot (tour) |" in table
    for name in ("coverage_vs_time.png", "path_efficiency.png", "error_vs_views.png", "detection_vs_angle.png"):
        assert (tmp_path / name).stat().st_size > 5000
