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
    assert set(results["missions"]) == {
        "paper:largest", "paper:nearest", "paper:random", "sarbot_map:largest", "sarbot_map:nearest",
        "sarbot_map:random", "cell:largest", "sarbot:gain", "sarbot:tour",
    }  # fmt: skip
    assert "| reference's stack here (paper mode) |" in table and "| sarbot (tour) |" in table
    # paper mode: the first map is empty (nothing within 3.5 m of the start), so every rule stops at once
    for strategy in ("largest", "nearest", "random"):
        (paper,) = results["missions"][f"paper:{strategy}"]
        assert paper["coverage"] == 0.0 and paper["termination"] == "no_frontiers", strategy
    for name in (
        "coverage_vs_time.png", "path_efficiency.png", "error_vs_views.png", "detection_vs_angle.png", "first_maps.png",
    ):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 5000


def test_the_first_map_under_each_grid_semantics() -> None:
    from sarbot.runners.reproduce import first_maps

    info = first_maps(Path("/dev/null"))
    # SLAM Toolbox's grid skips beams without a return: nothing is within 3.5 m of the start, nothing is mapped
    assert info["ignore"] == {"free_cells": 0, "occupied_cells": 0, "frontier_clusters": 0}
    # sarbot's clears a disc whose largest frontier is the ring around the robot: its centroid is the robot
    assert info["clear"]["free_cells"] > 10_000 and info["clear"]["centroid_from_robot_m"] < 0.1
