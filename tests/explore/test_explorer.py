"""The explorer node's bookkeeping of goal outcomes."""

import numpy as np

from sarbot.explore.explorer import Explorer, ExplorerParams
from sarbot.explore.strategies import Goal


def explorer_with_goal(xy: tuple[float, float]) -> Explorer:
    ex = Explorer(ExplorerParams(), np.random.default_rng(0))
    ex.current = Goal(xy, 1.0, "test")
    return ex


def test_failed_and_stalled_goals_are_blacklisted_reached_ones_not() -> None:
    failed = explorer_with_goal((1.0, 2.0))
    failed.goal_failed(10.0)
    assert failed.blacklist == {(1.0, 2.0): 70.0} and failed.current is None
    # stopped short of it, as near as the robot could get: its frontier is out of reach, like a failed goal's
    stalled = explorer_with_goal((1.0, 2.0))
    stalled.goal_reached(10.0, stalled=True)
    assert stalled.blacklist == {(1.0, 2.0): 70.0} and stalled.current is None
    reached = explorer_with_goal((1.0, 2.0))
    reached.goal_reached(10.0)
    assert reached.blacklist == {} and reached.current is None
