import numpy as np
import pytest

from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import Scenario, load_scenario


@pytest.fixture(scope="session")
def warehouse() -> Scenario:
    return load_scenario("warehouse")


@pytest.fixture
def robot(warehouse: Scenario) -> MujocoRobot:
    r = MujocoRobot(warehouse, rng=np.random.default_rng(7))
    yield r
    r.close()
