"""A mission on a backend given from outside, through the Robot protocol alone: the stack never reads the
simulator's ground truth (a robot without it runs the very same mission); only the truth-based figures go."""

import json
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import DepthImage, Image, Twist
from sarbot.core.robot import Observation, Robot
from sarbot.mission.config import MissionConfig
from sarbot.mission.run import run_mission
from sarbot.sim.backend import MujocoRobot, TruthSource
from sarbot.world.scenario import parse_scenario
from tests.mission.test_mission import TINY


class BlindRobot:
    """The Robot protocol and nothing more, over a simulator: what a real robot's backend offers."""

    def __init__(self, inner: MujocoRobot) -> None:
        self._inner = inner

    @property
    def time_s(self) -> float:
        return self._inner.time_s

    @property
    def base_T_scan(self) -> npt.NDArray[np.float64]:
        return self._inner.base_T_scan

    @property
    def base_T_camera(self) -> npt.NDArray[np.float64]:
        return self._inner.base_T_camera

    def observe(self) -> Observation:
        return self._inner.observe()

    def capture(self) -> tuple[Image, DepthImage]:
        return self._inner.capture()

    def command(self, cmd: Twist) -> None:
        self._inner.command(cmd)

    def advance(self, duration_s: float) -> None:
        self._inner.advance(duration_s)


def test_a_robot_without_ground_truth_runs_the_same_mission(tmp_path: Path) -> None:
    scn = parse_scenario(TINY, "tiny.yaml")
    sim = MissionConfig().sim
    blind = BlindRobot(MujocoRobot(scn, sim, np.random.default_rng(5)))
    assert isinstance(blind, Robot) and not isinstance(blind, TruthSource)
    seeing = MujocoRobot(scn, sim, np.random.default_rng(5))
    reports = []
    for name, robot in (("seeing", seeing), ("blind", blind)):
        run_mission(scn, "gain", 7, 60.0, tmp_path / name, camera=True, robot=robot)
        reports.append(json.loads((tmp_path / name / "report.json").read_text()))
    with_truth, without = reports
    # the stack's own outputs are the same to the byte: nothing it decided came from the truth
    for f in ("trajectory.tum", "map.pgm", "coverage.csv"):
        assert (tmp_path / "seeing" / f).read_bytes() == (tmp_path / "blind" / f).read_bytes(), f
    assert with_truth["hazards"] == without["hazards"] and with_truth["coverage"] == without["coverage"]
    assert with_truth["navigation"]["goals_sent"] == without["navigation"]["goals_sent"] > 0
    # the truth-based figures: there with the simulator, None without it
    assert with_truth["path_length_m"] > 0.5 and with_truth["slam"]["ate_mean_m"] is not None
    assert with_truth["navigation"]["collisions"] == 0
    assert without["path_length_m"] is None and without["slam"]["ate_mean_m"] is None
    assert without["navigation"]["collisions"] is None
    assert (tmp_path / "seeing" / "groundtruth.tum").exists() and not (tmp_path / "blind" / "groundtruth.tum").exists()
