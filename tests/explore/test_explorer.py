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


def test_a_goal_reached_where_it_was_sent_is_blacklisted() -> None:
    """The navigator snaps a goal inside an obstacle's inflation to the reachable cell nearest the robot and
    reports it reached at once: nothing new was seen, and the same frontier would choose it again (a 4 m room's
    mission re-sent one goal 939 times). A goal reached after driving is not blacklisted."""
    from sarbot.core.transforms import Pose2D

    here = explorer_with_goal((1.5, 1.2))
    here._sent_xy = (1.45, 0.66)
    here.goal_reached(10.0, pose=Pose2D(1.47, 0.67, 0.0))
    assert here.blacklist == {(1.5, 1.2): 70.0}
    driven = explorer_with_goal((1.5, 1.2))
    driven._sent_xy = (0.0, 0.0)
    driven.goal_reached(10.0, pose=Pose2D(1.47, 1.1, 0.0))
    assert driven.blacklist == {}


def test_a_goal_dropped_as_seen_and_chosen_again_is_not_sent_again() -> None:
    """The running goal's surroundings are known (dropped), but the strategy, which counts unknown space farther
    out, picks the same cell again: the explorer keeps the running goal instead of resending it each period,
    which restarted the navigator every second (hall seed 4 stood still for 650 s). A different choice is sent."""
    from sarbot.core.grid import OccupancyGrid
    from sarbot.core.transforms import Pose2D
    from sarbot.explore.strategies import StrategyBase
    from sarbot.nav.costmap import build_costmap

    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 0.05, 0.0, 0.0)  # all known: every goal is "seen"
    costmap = build_costmap(grid, 0.2, 0.8, 4.0)

    class Same(StrategyBase):
        xy = (1.0, 1.0)
        reconsiders = True

        def choose(self, ctx: object) -> Goal:
            return Goal(self.xy, 1.0, "same")

    ex = Explorer(ExplorerParams(), np.random.default_rng(0))
    ex.strategy = Same()
    pose = Pose2D(0.2, 0.2, 0.0)
    first = ex.step(0.0, pose, grid, costmap, idle=True)
    assert first is not None and first.xy == (1.0, 1.0)
    for t in (1.0, 2.0, 3.0):
        assert ex.step(t, pose, grid, costmap, idle=False) is None
        assert ex.current is not None and ex.current.xy == (1.0, 1.0)
    assert len(ex.state.goals) == 1
    ex.strategy.xy = (1.5, 0.5)  # type: ignore[attr-defined]
    other = ex.step(4.0, pose, grid, costmap, idle=False)
    assert other is not None and other.xy == (1.5, 0.5)


def test_a_strategy_that_returns_no_goal_is_named() -> None:
    import pytest

    from sarbot.core.grid import OccupancyGrid
    from sarbot.core.transforms import Pose2D
    from sarbot.explore.strategies import StrategyBase
    from sarbot.nav.costmap import build_costmap

    grid = OccupancyGrid(np.zeros((40, 40), np.int8), 0.05, 0.0, 0.0)
    costmap = build_costmap(grid, 0.2, 0.8, 4.0)

    class Wrong(StrategyBase):
        answer: object = "north"

        def choose(self, ctx: object) -> object:  # type: ignore[override]
            return self.answer

    ex = Explorer(ExplorerParams(), np.random.default_rng(0))
    ex.strategy = Wrong()
    for answer in ("north", Goal((float("nan"), 1.0)), (1.0, 2.0)):
        ex.strategy.answer = answer  # type: ignore[attr-defined]
        with pytest.raises(TypeError, match=r"Wrong\.choose returned"):
            ex.step(0.0, Pose2D(0.2, 0.2, 0.0), grid, costmap, idle=True)
